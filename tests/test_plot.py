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


# ---- Figs. 5 and 6 drawn from the records, never simulated again ------------------------------------
import pathlib  # noqa: E402

import numpy as np  # noqa: E402

import jaxgran  # noqa: E402
from jaxgran import evaluation, multifunction  # noqa: E402
from jaxgran.search.runs import paper, run_folder  # noqa: E402

DOCS = pathlib.Path(__file__).resolve().parents[1] / "docs" / "paper"


def _never_simulate(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("a figure simulated again")
    for module, name in ((evaluation, "evaluate"), (evaluation, "relax"), (multifunction, "respond"),
                         (multifunction, "traces")):
        monkeypatch.setattr(module, name, refuse)


def _texts(fig) -> str:
    return "\n".join([t.get_text() for t in fig.texts] + [a.get_title() for a in fig.axes]
                     + [t.get_text() for a in fig.axes for t in a.texts])


@pytest.mark.parametrize("preset, design, superposed", [
    # docs/paper.md, Figs. 5 and 6: confirmed AND-ness and XOR-ness (16 replicas), Fig. 6's superposed row
    pytest.param("gecco2022", "AND-ness (w=7) 21.17 ± 0.057, XOR-ness (w=10) 10.67 ± 0.72 (16 replicas)",
                 "carry contrast 2.58 (AND at w=7), sum contrast 2.14 (XOR at w=10): of the means of 32 replicas",
                 marks=pytest.mark.slow),
    pytest.param("physical", "AND-ness (w=7) 2.081 ± 1e-11, XOR-ness (w=10) 138.5 ± 0.0047 (16 replicas)", "32 replicas",
                 marks=pytest.mark.slow),
])
def test_the_committed_figures_show_the_pages_confirmed_values(preset, design, superposed, tmp_path,
                                                               monkeypatch):
    _never_simulate(monkeypatch)
    figures = paper.design_figures(DOCS / preset / "design", tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["design.png", "half_adder_sequential.png",
                                                         "half_adder_superposed.png"]
    assert "confirmed " + design in _texts(figures["design.png"])
    assert superposed in _texts(figures["half_adder_superposed.png"])
    page = (DOCS.parent / "paper.md").read_text()
    assert design.split(" (16")[0].split("(w=10) ")[1] in page  # the same number beside it on the page


def test_an_undriven_case_is_drawn_at_rest(tmp_path):
    scene = jaxgran.gecco2022()
    window = scene.window
    noise = np.random.default_rng(0).normal(0, 1e-15, (4, window))  # case 00: rounding noise, not a signal
    signals = {"sequential": np.stack([noise, noise]) + 1e-3 * np.r_[0, 1, 1, 1][:, None],
               "superposed": (noise + 1e-3 * np.r_[0, 1, 1, 1][:, None])[None],
               "eigenfrequencies": np.linspace(1, 30, 50)}
    record = run_folder.read_json(DOCS / "gecco2022" / "design" / "summary.json")
    fig = plot.adder(record["genome"], scene, signals, record["half_adder_superposed"], tmp_path / "a.png")
    panels = [a for a in fig.axes if "case 00" in a.get_ylabel()]
    assert panels and all(np.array_equal(line.get_ydata(), np.zeros(window)) for a in panels for line in a.lines
                          if len(line.get_ydata()) == window)
    assert all("undriven: at rest" in [t.get_text() for t in a.texts] for a in panels)
    fig = plot.design(record["genome"], scene, signals, record["confirmed"], tmp_path / "d.png")
    panels = [a for a in fig.axes if "case 00" in a.get_ylabel()]
    assert len(panels) == 2 and all("undriven: at rest" in [t.get_text() for t in a.texts] for a in panels)


def _front_with_a_null_search_value():
    """A front.json of two members, the second invalid in the search (null values) though valid when
    confirmed: a figure leaves it out."""
    member = lambda genome, searched, confirmed: {
        "run": 0, "genome": genome, "andness": searched[0], "xorness": searched[1], "andness_sem": None,
        "xorness_sem": None, "replicas": 1,
        "confirmed": {"andness": confirmed[0], "xorness": confirmed[1], "andness_sem": 0.1, "xorness_sem": 0.1,
                      "valid": True, "replicas": 4}}
    return [member("1" * 30, (2.0, 3.0), (2.5, 3.5)), member("0" * 30, (None, None), (9.0, 9.0))]


def test_a_front_point_invalid_in_the_search_is_left_out(tmp_path):
    front = _front_with_a_null_search_value()
    names = ("andness", "xorness")
    plot.confirmed_front(front, names, ["AND-ness", "XOR-ness"], tmp_path / "f.png")
    plot.confirmed_front(front, names, ["AND-ness", "XOR-ness"], None)  # left open, to read it
    ax = plt.gcf().axes[0]
    from matplotlib.collections import PathCollection
    opened = [x for c in ax.collections if isinstance(c, PathCollection) for x in np.asarray(c.get_offsets())[:, 0]]
    drawn = [x for line in ax.lines for x in line.get_xdata()]  # the joining line, the confirmed mean, its error
    assert opened == [2.0] and sorted(drawn) == [2.0, 2.4, 2.5, 2.5, 2.5, 2.5, 2.6]  # nothing of 9.0
    assert "1 invalid in the search, not drawn" in ax.get_title()
    plt.close("all")
    plot.pareto_configs(front, names, jaxgran.physical(), None)  # sorted by the search's values: crashed on null
    titles = [a.get_title() for a in plt.gcf().axes if a.get_title()]
    assert titles == ["run 0: AND 2.50, XOR 3.50"]
    plt.close("all")


def test_histograms_of_no_valid_sample_say_so(tmp_path):
    """Zero valid samples: each panel empty and saying so (v.min() of an empty array crashed)."""
    result = {k: np.full(3, -np.inf) for k in ("andness", "xorness", "xorness_w1")} | {"valid": np.zeros(3, bool)}
    plot.histograms(result, tmp_path / "h.png")
    assert (tmp_path / "h.png").stat().st_size > 0
    plot.histograms(result, None)
    fig = plt.gcf()
    assert [t.get_text() for a in fig.axes for t in a.texts] == ["no valid sample"] * 3
    assert "0 valid of 3 random materials" in _texts(fig)
    plt.close("all")


def test_fig5_names_the_gates_of_a_three_input_scene():
    """Of three inputs Fig. 5 measures AND3 and XOR3 (measurement.paper_gates) over 8 cases."""
    scene = jaxgran.physical().replace(input_disks=(0, 1, 2))
    window = scene.window
    signals = {"sequential": np.ones((2, 8, window)) * 1e-3, "superposed": np.ones((1, 8, window)) * 1e-3,
               "eigenfrequencies": np.linspace(1, 30, 50)}
    confirmed = {"andness": 2.0, "andness_sem": 0.1, "xorness": 3.0, "xorness_sem": 0.2, "replicas": 4}
    fig = plot.design("1" * 30, scene, signals, confirmed, None)
    text = _texts(fig) + "\n".join(a.get_ylabel() for a in fig.axes)
    assert "confirmed AND3-ness (w=7) 2 ± 0.1, XOR3-ness (w=10) 3 ± 0.2 (4 replicas)" in text
    assert "AND" + "-ness" not in text.replace("AND3-ness", "")
    labels = [a.get_ylabel().split("\n")[0] for a in fig.axes if "case" in a.get_ylabel()]
    assert labels == [f"{g} at w={w}, case {c}" for c in ("000", "001", "010", "011", "100", "101", "110", "111")
                      for g, w in (("AND3", 7), ("XOR3", 10))]
    plt.close("all")
