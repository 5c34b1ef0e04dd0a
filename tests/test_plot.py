"""Figures: what their axes say."""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pytest  # noqa: E402

from jaxgran import plot  # noqa: E402


def _labels(axis):
    """The non-empty tick labels of `axis` inside its view, major and minor, in order."""
    low, high = sorted(axis.get_view_interval())
    ticks = [(t.get_loc(), t.label1.get_text()) for t in axis.get_major_ticks() + axis.get_minor_ticks()]
    return [text for loc, text in sorted(ticks) if low <= loc <= high and text]


@pytest.mark.parametrize("limits, expected", [
    ((0.27, 5.5), ["0.5", "1", "2", "5"]),  # under two decades: 2 and 5 labelled too, plainly
    ((0.08, 6.0), ["0.1", "0.2", "0.5", "1", "2", "5"]),
    ((0.5, 300.0), ["1", "10", "100"]),  # wider: the decades only
])
def test_log_axes_label_plainly_and_sparsely(limits, expected):
    fig, ax = plt.subplots()
    plot.log_axes(ax, y=False)
    ax.plot(limits, [0, 1])
    ax.set_xlim(*limits)
    fig.canvas.draw()
    assert ax.get_xscale() == "log" and ax.get_yscale() == "linear"
    assert _labels(ax.xaxis) == expected
    plt.close(fig)
