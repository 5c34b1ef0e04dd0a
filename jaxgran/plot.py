"""Figures in the paper's layout (PNG files): search progress, fronts, and materials drawn as disks."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from matplotlib import ticker

from jaxgran import contacts, measurement
from jaxgran.scene import Scene
from jaxgran.search.runs import run_folder


def save(fig, path, dpi: int = 120) -> None:
    """Write `fig` as PNG to `path` and close it: a file name replaced atomically (`run_folder.save_figure`:
    a kill leaves the old figure or the new one), or a binary file; nothing cut at the edges. With no
    `path` the figure is left open (a notebook shows it inline)."""
    if path is None:
        return
    options = dict(dpi=dpi, bbox_inches="tight", pad_inches=0.1)
    if hasattr(path, "write"):
        fig.savefig(path, format="png", **options)
    else:
        run_folder.save_figure(fig, path, **options)
    plt.close(fig)


def plus_minus(value, sem, digits: int = 3) -> str:
    """`value ± sem` as the page and the figures write a confirmed value: `digits` significant digits, the
    error to 2 (none where `sem` is None or not finite); "invalid" for a None value."""
    if value is None:
        return "invalid"
    return f"{value:.{digits}g}" + ("" if sem is None or not np.isfinite(sem) else f" ± {sem:.2g}")


def log_axes(ax, x: bool = True, y: bool = True) -> None:
    """Log scales on `ax` (its x and/or y axis) with plain labels, 0.5, 1, 20: at every decade, and at 2
    and 5 between them where the axis spans at most two decades (matplotlib's own labels, 3x10^-1 ...,
    overlap on narrow ranges)."""
    def minor(value, axis):
        low, high = sorted(axis.get_view_interval())
        digit = round(value / 10 ** np.floor(np.log10(value)), 6)
        return f"{value:g}" if digit in (2, 5) and high <= 100 * low else ""

    for on, axis, scale in ((x, ax.xaxis, ax.set_xscale), (y, ax.yaxis, ax.set_yscale)):
        if on:
            scale("log")
            axis.set_major_formatter(ticker.FuncFormatter(lambda v, _: f"{v:g}"))
            axis.set_minor_formatter(ticker.FuncFormatter(lambda v, _, axis=axis: minor(v, axis)))


def progress(objectives: np.ndarray, labels, path) -> None:
    """Fig. 3a: the best value of each objective per generation, mean and std over runs.

    objectives: `[generations + 1, runs, population, M]` (`-inf` for invalid individuals); `labels [M]`.
    """
    best = np.max(objectives, axis=2)  # [G, runs, M]
    gens = np.arange(len(best))
    m = best.shape[-1]
    fig, axes = plt.subplots(1, m, figsize=(4.5 * m, 3.5), constrained_layout=True, squeeze=False)
    for i, (ax, label) in enumerate(zip(axes[0], labels)):
        mean, std = best[..., i].mean(1), best[..., i].std(1)
        ax.plot(gens, mean, color="C%d" % i)
        ax.fill_between(gens, mean - std, mean + std, color="C%d" % i, alpha=0.3)
        ax.set_xlabel("generation")
        ax.set_ylabel(f"best {label}")
        ax.set_title(f"mean ± std over {best.shape[1]} runs", fontsize=9)
    save(fig, path)


def population_progress(objectives: np.ndarray, labels, path) -> None:
    """Fig. 3a as the paper draws it: each run's population mean (over its valid members) of each
    objective per generation, then the mean and std of those over the runs, one panel per objective.

    objectives: `[generations + 1, runs, population, M]` (`-inf` for invalid individuals); `labels [M]`.
    """
    ok = np.isfinite(objectives).all(-1, keepdims=True)
    mean = np.where(ok, objectives, 0).sum(2) / np.maximum(ok.sum(2), 1)  # [G, runs, M]
    gens = np.arange(len(mean))
    m = mean.shape[-1]
    fig, axes = plt.subplots(m, 1, figsize=(6, 2.6 * m), constrained_layout=True, squeeze=False)
    for i, (ax, label) in enumerate(zip(axes[:, 0], labels)):
        mu, sd = mean[..., i].mean(1), mean[..., i].std(1, ddof=1) if mean.shape[1] > 1 else 0 * mean[:, 0, i]
        ax.plot(gens, mu, color="C0")
        ax.fill_between(gens, mu - sd, mu + sd, color="C0", alpha=0.25)
        ax.set_xlabel("generation")
        ax.set_ylabel(f"population mean\n{label}")
    axes[0, 0].set_title(f"mean ± std over {mean.shape[1]} runs", fontsize=9)
    save(fig, path, dpi=110)


def fronts(objectives: np.ndarray, labels, path, chosen=None) -> None:
    """Fig. 3b: one run's population at the first, middle and last generation, in its first two
    objectives. `objectives [G+1, mu, M]`, `labels [M]`; `chosen`: a point `(x, y)` marked as the
    paper's magenta square."""
    fig, ax = plt.subplots(figsize=(5, 4.2), constrained_layout=True)
    last = len(objectives) - 1
    for g, marker in ((0, "o"), (last // 2, "s"), (last, "^")):
        f = objectives[g][np.isfinite(objectives[g]).all(-1)]
        ax.scatter(f[:, 0], f[:, 1], marker=marker, alpha=0.7, label=f"generation {g}")
    if chosen is not None:
        ax.scatter(*chosen, marker="s", s=90, facecolors="none", edgecolors="magenta", linewidths=2, label="chosen")
    ax.set_xlabel(labels[0])
    ax.set_ylabel(labels[1])
    log_axes(ax)
    ax.legend()
    ax.set_title("population of run 0")
    save(fig, path)


def searched(front: list, names) -> list:
    """The members of a `front.json` valid in the search: none of the objectives `names` null (`front.json`
    writes null for a member invalid in the search; it has no point to draw)."""
    return [p for p in front if all(p[n] is not None for n in names)]


def confirmed_front(front: list, names, labels, path) -> None:
    """Each run's final front in its first two objectives: the search's own value of each material
    (open marker) joined to its confirmed value (`confirm`: fresh replicas), a mean with its standard
    error, or for contrasts the worst replica's. A member invalid in the search (null) is left out, and
    counted in the title."""
    unsearched = len(front)
    front = searched(front, names[:2])
    unsearched -= len(front)
    fig, ax = plt.subplots(figsize=(5.4, 4.4), constrained_layout=True)
    runs = sorted({p["run"] for p in front})
    invalid = 0
    for r, color in zip(runs, plt.cm.tab10(np.linspace(0, 1, 10))[np.arange(len(runs)) % 10]):
        points = [p for p in front if p["run"] == r]
        ok = [p for p in points if p["confirmed"]["valid"]]
        invalid += len(points) - len(ok)
        ax.scatter([p[names[0]] for p in points], [p[names[1]] for p in points], facecolors="none",
                   edgecolors=[color], s=22)
        for p in ok:
            c = p["confirmed"]
            ax.plot([p[names[0]], c[names[0]]], [p[names[1]], c[names[1]]], color=color, lw=0.5, alpha=0.6)
        ax.errorbar([p["confirmed"][names[0]] for p in ok], [p["confirmed"][names[1]] for p in ok],
                    xerr=[p["confirmed"][f"{names[0]}_sem"] or 0 for p in ok],
                    yerr=[p["confirmed"][f"{names[1]}_sem"] or 0 for p in ok],
                    fmt="o", ms=3, color=color, capsize=2, label=f"run {r}")
    replicas = front[0]["confirmed"]["replicas"] if front else 0
    ax.set_xlabel(labels[0])
    ax.set_ylabel(labels[1])
    log_axes(ax)
    spread = any(p["confirmed"][f"{names[0]}_sem"] is not None for p in front)  # none for a worst-replica contrast
    ax.set_title(f"final fronts: search value (open) and confirmed {'mean ± sem' if spread else 'worst replica'} "
                 f"({replicas} fresh replicas)"
                 + (f"; {invalid} invalid when confirmed" if invalid else "")
                 + (f"; {unsearched} invalid in the search, not drawn" if unsearched else ""), fontsize=8)
    if runs:
        ax.legend(fontsize=7)
    save(fig, path)


def draw_material(ax, genome: str, scene: Scene, title: str = "") -> None:
    """A material as disks: stiff dark, soft light; inputs and output outlined and labelled."""
    r = contacts.lattice(scene)
    for i, (x, y) in enumerate(r):
        stiff = genome[i] == "1"
        edge = "red" if i in scene.input_disks else "blue" if i == scene.output_disk else "black"
        ax.add_patch(plt.Circle((x, y), scene.diameter / 2 * 0.95, facecolor="0.25" if stiff else "0.85",
                                edgecolor=edge, linewidth=2.0 if edge != "black" else 0.5))
        if i in scene.input_disks or i == scene.output_disk:
            ax.text(x, y, "in" if i in scene.input_disks else "out", ha="center", va="center",
                    color="white" if stiff else "black", fontsize=7)
    ax.set_xlim(-scene.diameter / 2, scene.box[0])
    ax.set_ylim(0, scene.box[1])
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_title(title, fontsize=8)


def pareto_configs(front: list, names, scene: Scene, path, limit: int = 12, marks: dict | None = None) -> None:
    """Fig. 4: the final front's materials (records with `run`, `genome` and the objectives `names`,
    and their `confirmed` record where there is one, whose values are shown), at most `limit` of them,
    evenly spread along the first objective; `marks` `{genome: colour}` (always drawn) get a star of that
    colour, as the paper marks its chosen solution and the two extremes. A member invalid in the search
    (a null value, `searched`) is left out."""
    marks = marks or {}
    front = sorted(searched(front, names), key=lambda d: d[names[0]])
    keep = set(np.linspace(0, len(front) - 1, min(limit, len(front))).round().astype(int).tolist())
    keep |= {i for i, d in enumerate(front) if d["genome"] in marks}
    front = [front[i] for i in sorted(keep)]
    cols = min(4, max(1, len(front)))
    rows = max(1, -(-len(front) // cols))
    fig, axes = plt.subplots(rows, cols, figsize=(2.6 * cols, 2.3 * rows), squeeze=False, constrained_layout=True)
    for ax in axes.ravel():
        ax.axis("off")
    for ax, item in zip(axes.ravel(), front):
        ax.axis("on")
        shown = item.get("confirmed", item)  # the confirmed values where a search confirmed its front
        values = ", ".join(f"{n.split('@')[0].replace('ness', '').replace('_contrast', '').upper()} "
                           + (f"{shown[n]:.2f}" if shown.get(n) is not None else "invalid") for n in names)
        draw_material(ax, item["genome"], scene, f"run {item['run']}: {values}")
        if item["genome"] in marks:
            ax.plot([0.05], [0.9], marker="*", ms=14, color=marks[item["genome"]], transform=ax.transAxes)
    fig.suptitle("final Pareto front (dark = stiff, red = inputs, blue = output)", fontsize=9)
    save(fig, path)


def histograms(result: dict, path) -> None:
    """Fig. 3c: histograms of random materials' AND-ness and XOR-ness (`result`: `random_search.sample`'s
    arrays `[S]`), best and worst marked, of the valid ones; without a valid one each panel is empty
    and says so."""
    keys = [("andness", "AND-ness (w1)"), ("xorness", "XOR-ness (w2)"), ("xorness_w1", "XOR-ness (w1, authors')")]
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.5), constrained_layout=True)
    valid = result["valid"]
    for ax, (key, label) in zip(axes, keys):
        v = result[key][valid]
        ax.set_xlabel(label)
        ax.set_ylabel("materials")
        if not len(v):
            ax.text(0.5, 0.5, "no valid sample", transform=ax.transAxes, ha="center", va="center")
            continue
        ax.hist(v, bins=np.geomspace(v.min(), v.max(), 40), color="0.6")
        log_axes(ax, y=False)
        for value, name, color in ((v.min(), "worst", "C3"), (v.max(), "best", "C2")):
            ax.axvline(value, color=color, label=f"{name} {value:.3g}")
        ax.legend(fontsize=8)
    fig.suptitle(f"{valid.sum()} valid of {len(valid)} random materials", fontsize=10)
    save(fig, path)


def signals(genome, scene: Scene) -> dict:
    """What Figs. 5 and 6 draw of one material, simulated once (`multifunction.traces`: every case, all
    pairs, no jitter): the output's displacement from rest over the recorded window, `sequential [2, 2^n,
    window]` (each tone alone, w1 then w2) and `superposed [1, 2^n, window]`, and `eigenfrequencies
    [modes]` at the relaxed state. A run records it once (`np.savez`, beside its confirmed values);
    `design` and `adder` draw it and simulate nothing."""
    from jaxgran import evaluation, multifunction

    _, spectrum = evaluation.relax(genome, scene.replace(spectrum="full"))  # drawn, so computed at any size
    return {"sequential": multifunction.traces(genome, scene, drive="sequential"),
            "superposed": multifunction.traces(genome, scene, drive="superposed"),
            "eigenfrequencies": spectrum.frequencies[0]}


def _undriven(case: str, scene: Scene) -> bool:
    """Whether `case` drives nothing: no input active and no source disk (the material rests, its output
    is 0; a trace of it holds only rounding noise)."""
    return "1" not in case and not scene.source_disks


def _response_axes(ax_time, ax_freq, trace: np.ndarray, scene: Scene, tones, color: str, label: str,
                   shift: float = 0.0, at_rest: bool = False) -> None:
    """The output's displacement along the drive axis over the recorded window (its time axis moved by
    `shift`) and its spectrum, tones marked; `at_rest`: an undriven case, a flat line at zero so labelled."""
    n = np.arange(scene.record_start, scene.steps)
    trace = np.zeros(len(n)) if at_rest else trace
    ax_time.plot(n * scene.time_step + shift, trace, color=color, lw=0.6)
    ax_time.set_xlabel("time (simulation units)")
    ax_time.set_ylabel(f"{label}\noutput x - rest")
    spectrum = np.abs(np.fft.rfft(trace)) / scene.window
    w = 2 * np.pi * np.arange(len(spectrum)) / (scene.window * scene.time_step)
    keep = w <= 2.5 * max(tones)
    ax_freq.plot(w[keep], spectrum[keep], color=color, lw=0.8)
    for t in tones:
        ax_freq.axvline(t, color="0.5", ls=":", lw=0.8)
    ax_freq.set_xlabel("angular frequency ω (rad / time unit)")
    ax_freq.set_ylabel("|DFT| / window")
    if at_rest:
        for ax in (ax_time, ax_freq):
            ax.text(0.5, 0.6, "undriven: at rest", transform=ax.transAxes, ha="center", va="bottom", fontsize=9)


def design(genome: str, scene: Scene, signals: dict, confirmed: dict, path=None):
    """Fig. 5: a material as an AND gate at w1 and an XOR gate at w2 (of n inputs `measurement.paper_gates`:
    AND3 and XOR3 of three), each tone driven alone, drawn from
    what the run recorded: `signals` (`signals`) and `confirmed`, its confirmed record (`andness`,
    `xorness`, their `_sem`, `replicas`), whose values the title gives with their errors.

    Top: the material, and its eigenfrequency spectrum with the drive frequencies marked. Below, for
    each input case: the output's time series and spectrum at w1 (left) and w2 (right), one run without
    jitter; an undriven case at rest. Written to `path` (`save`); returns the figure.
    """
    w1, w2 = scene.frequencies[0], scene.frequencies[-1]
    tones = (w1, w2)
    tr = np.asarray(signals["sequential"])  # [2, 2^n, window]
    gates, every = measurement.paper_gates(len(scene.input_disks)), measurement.cases(len(scene.input_disks))
    fig = plt.figure(figsize=(13, 2.4 * (1 + len(every))), constrained_layout=True)
    grid = fig.add_gridspec(1 + len(every), 4)
    draw_material(fig.add_subplot(grid[0, :2]), genome, scene,
                  f"{genome}\nconfirmed {gates[0]}-ness (w={w1:g}) "
                  f"{plus_minus(confirmed['andness'], confirmed['andness_sem'], 4)}, "
                  f"{gates[1]}-ness (w={w2:g}) {plus_minus(confirmed['xorness'], confirmed['xorness_sem'], 4)} "
                  f"({confirmed['replicas']} replicas)\nsignals: one run, no jitter")
    ax = fig.add_subplot(grid[0, 2:])
    ax.plot(signals["eigenfrequencies"], ".", ms=3, color="k")
    for t, c in zip(tones, ("C0", "C1")):
        ax.axhline(t, color=c, lw=1, label=f"drive w={t:g}")
    ax.set_xlabel("mode index")
    ax.set_ylabel("eigenfrequency ω")
    ax.legend(fontsize=8)
    ax.set_title("vibrational spectrum at the relaxed state", fontsize=9)
    for c, case in enumerate(every):
        for f, (gate, color) in enumerate(zip(gates, ("C0", "C1"))):
            _response_axes(fig.add_subplot(grid[c + 1, 2 * f]), fig.add_subplot(grid[c + 1, 2 * f + 1]),
                           tr[f, c], scene, (tones[f],), color, f"{gate} at w={tones[f]:g}, case {case}",
                           at_rest=_undriven(case, scene))
    save(fig, path, dpi=110)
    return fig


def adder(genome: str, scene: Scene, signals: dict, report: dict, path=None, drive: str = "superposed"):
    """Fig. 6: the half adder, carry (AND) at w1 and sum (XOR) at w2; of a scene of three inputs, the
    full adder (carry MAJ3, sum XOR3), drawn from what the run recorded: `signals` (`signals`) and
    `report`, the adder's confirmed record (`multifunction.adder` of the confirmation's replicas), whose
    contrasts and outputs the titles give. `drive="superposed"` (the paper's description): each active
    input carries w1 + w2 in one run. `"sequential"` (the authors' plots): w1 alone, then w2 alone, each
    from the relaxed state, drawn one after the other.

    Top: the material and the input signal. Below, for each input case: the output's time series and its
    spectrum (one run without jitter; an undriven case at rest), with the confirmed carry and sum
    readings. Written to `path` (`save`), or with no `path` left open; returns the figure.
    """
    from jaxgran.multifunction import ADDERS

    w1, w2 = scene.frequencies
    tr = np.asarray(signals[drive])  # [1 or 2 tones, 2^n, window]
    every = measurement.cases(len(scene.input_disks))
    names = ADDERS[len(scene.input_disks)]
    carry, total = (measurement.truth_table(g) for g in names)
    fig = plt.figure(figsize=(11, 2.2 * (1 + len(every))), constrained_layout=True)
    grid = fig.add_gridspec(1 + len(every), 2)
    draw_material(fig.add_subplot(grid[0, 0]), genome, scene,
                  f"{genome}, {drive} drive\nconfirmed carry contrast {report['carry_contrast']:.3g} ({names[0]} at "
                  f"w={w1:g}), sum contrast {report['sum_contrast']:.3g} ({names[1]} at w={w2:g}): of the means of "
                  f"{report['replicas']} replicas; worst replica {report['carry_contrast_worst']:.3g}, "
                  f"{report['sum_contrast_worst']:.3g}")
    ax = fig.add_subplot(grid[0, 1])
    t = np.arange(0, 400) * scene.time_step
    if drive == "superposed":
        ax.plot(t, scene.amplitude * (np.sin(w1 * t) + np.sin(w2 * t)), color="k", lw=0.8)
        ax.set_title(f"input: A (sin {w1:g}t + sin {w2:g}t), A = {scene.amplitude:g}", fontsize=9)
    else:
        ax.plot(t, scene.amplitude * np.sin(w1 * t), color="C0", lw=0.8)
        ax.plot(t + t[-1], scene.amplitude * np.sin(w2 * t), color="C1", lw=0.8)
        ax.set_title(f"input: A sin {w1:g}t, then (a run of its own) A sin {w2:g}t, A = {scene.amplitude:g}",
                     fontsize=9)
    ax.set_xlabel("time (simulation units)")
    ax.set_ylabel("active input x - rest")
    for c, case in enumerate(every):
        ax_t, ax_f = fig.add_subplot(grid[c + 1, 0]), fig.add_subplot(grid[c + 1, 1])
        for f, color in zip(range(len(tr)), ("C2",) if len(tr) == 1 else ("C0", "C1")):
            _response_axes(ax_t, ax_f, tr[f, c], scene, (w1, w2), color, f"case {case}",
                           shift=f * scene.window * scene.time_step, at_rest=_undriven(case, scene))
        truth = f"C={carry[case]} S={total[case]}"
        ax_f.set_title(f"case {case} (should read {truth}): carry {1e3 * report['carry'][case]:.3f}e-3, "
                       f"sum {1e3 * report['sum'][case]:.3f}e-3 (confirmed)", fontsize=9)
    save(fig, path, dpi=110)
    return fig


def polycomputer(stiffness: np.ndarray, inputs, gains: np.ndarray, gains_sem: np.ndarray, scene: Scene, gate: str,
                 path, title: str = "") -> None:
    """A continuous-stiffness material (the GECCO 2023 authors' Fig. 9/10): each disk coloured by its
    stiffness `[N]`, its input ports, source and output labelled; beside it the gains `[F, 4]` (with
    standard errors) of every case at every frequency against the gate's truth table."""
    from jaxgran.measurement import CASES, truth_table

    fig, (ax, bars) = plt.subplots(1, 2, figsize=(10, 3.6), gridspec_kw={"width_ratios": [1.2, 1]})
    colours = plt.get_cmap("viridis")
    norm = plt.Normalize(scene.k_soft, scene.k_stiff)
    labels = {int(inputs[0]): "a", int(inputs[1]): "b", scene.output_disk: "out",
              **{s: "src" for s in scene.source_disks}}
    for i, (x, y) in enumerate(contacts.lattice(scene)):
        ax.add_patch(plt.Circle((x, y), scene.diameter / 2 * 0.95, facecolor=colours(norm(stiffness[i])),
                                edgecolor="red" if i in labels else "black", linewidth=2.0 if i in labels else 0.5))
        ax.text(x, y, labels.get(i, f"{stiffness[i]:.1f}"), ha="center", va="center", fontsize=7,
                color="white" if norm(stiffness[i]) < 0.6 else "black")
    ax.set_xlim(-scene.diameter / 2, scene.box[0])
    ax.set_ylim(0, scene.box[1])
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    fig.colorbar(plt.cm.ScalarMappable(norm=norm, cmap=colours), ax=ax, label="stiffness", shrink=0.8)
    ax.set_title(title, fontsize=8)
    width = 0.8 / len(scene.frequencies)
    for f, w in enumerate(scene.frequencies):
        x = np.arange(len(CASES)) + (f - (len(scene.frequencies) - 1) / 2) * width
        bars.bar(x, gains[f], width, yerr=np.nan_to_num(gains_sem[f]), label=f"w = {w:g}")
    bars.scatter(np.arange(len(CASES)), [truth_table(gate)[c] for c in CASES], marker="_", s=400, color="black",
                 label=f"{gate} truth table", zorder=3)
    bars.set_xticks(np.arange(len(CASES)), CASES)
    bars.set_xlabel("inputs (a b)")
    bars.set_ylabel("gain out / (source + inputs)")
    bars.legend(fontsize=7)
    fig.tight_layout()
    save(fig, path)
