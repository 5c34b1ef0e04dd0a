"""The GECCO 2022 paper reproduced: its experiments as run folders, and the page that sets them beside it.

`run(out, presets)` runs, for each preset (the paper's model `gecco2022`, then `physical`), these parts,
each a run folder `out/<preset>/<part>` that resumes where it stopped, is skipped once finished, and
refuses other settings (`run_folder.hold`):

- `nsga2`: the paper's NSGA-II, 5 runs x 50 x 250 generations, one trajectory per new material, every
  final front confirmed with 16 fresh replicas (`experiment`);
- `random`: 5000 uniform random materials, one trajectory each (the paper's protocol): AND-ness at w1,
  XOR-ness at w2 and the authors' XOR-ness at w1 (their random search drove it at w = 7), the front and
  the best and worst of each histogram confirmed with 16 fresh replicas (`random_search`);
- `design`: the chosen material (`choose`) as Fig. 5 (AND at w1, XOR at w2, each tone alone) and Fig. 6
  (the half adder, under the superposed drive the paper describes and the sequential one the authors
  plotted), measured with 16 (gains) and 32 (contrasts) fresh replicas;
- `half_adder`: NSGA-II on the half adder's two contrasts under the superposed drive (`--functions AND
  XOR --measure contrast`), same budget, its front confirmed with 32 fresh replicas.

The design part records once the signals its figures draw (`SIGNALS`, `plot.signals`), and draws them
with its confirmed values (`design_figures`: read from the folder, nothing simulated again).
`export(out, docs)` copies what the page needs into `docs` (configs with provenance, summaries, fronts,
signals, figures, the objectives of every generation as float32, the random samples' objectives), and
`page(docs)` (`paper_page`: the text) writes the markdown from those files alone, so a test regenerates
it from the repository. `TIMING` holds each part's wall time summed over every session that ran it.
"""

from __future__ import annotations

import pathlib
import time

import numpy as np

import jaxgran
from jaxgran.search import confirm
from jaxgran.search.runs import experiment, random_search, run_folder

PRESETS = ("gecco2022", "physical")
PARTS = ("nsga2", "random", "design", "half_adder")
DESIGN_REPLICAS, HALF_ADDER_REPLICAS = 16, 32
SEED = 0
TIMING = "timing.json"  # in `out`: each part's wall seconds, the date and commit it ended at
RULE = ("of run 0's final front (the run of Fig. 3b) less its two extremes (the largest AND-ness and the "
        "largest XOR-ness as the search measured them, the paper's green and red stars), the material valid "
        "when confirmed whose smaller normalised confirmed objective (each divided by the largest of the "
        "front's confirmed values) is largest: a middle solution, high in both")


TINY = dict(population=6, generations=2, runs=2, samples=24, confirm=2)  # `tiny=True`: a smoke test's sizes


def configs(preset: str, tiny: bool = False) -> dict:
    """The settings of each part for `preset`: the paper's sizes, or with `tiny` those of `TINY`."""
    search = dict(population=TINY["population"], generations=TINY["generations"], runs=TINY["runs"]) if tiny else {}
    few = lambda n: TINY["confirm"] if tiny else n
    return {
        "nsga2": experiment.default_config(preset=preset, seed=SEED, confirm=few(confirm.REPLICAS), **search),
        "random": random_search.default_config(preset=preset, seed=SEED, replicas=1, confirm=few(confirm.REPLICAS),
                                               **({"samples": TINY["samples"], "chunk": 12} if tiny else {})),
        "design": {"preset": preset, "rule": RULE, "replicas": few(DESIGN_REPLICAS),
                   "half_adder_replicas": few(HALF_ADDER_REPLICAS), "seed": SEED + confirm.SEED_OFFSET},
        "half_adder": experiment.default_config(preset=preset, seed=SEED, functions=["AND", "XOR"],
                                                measure="contrast", confirm=few(HALF_ADDER_REPLICAS), **search),
    }


def run0_extremes(front: list) -> dict:
    """`{"andness": genome, "xorness": genome}`: the materials of run 0's final front (`front.json`) with the
    largest AND-ness and XOR-ness as the search measured them (the paper's green and red stars; `RULE`
    leaves them out); empty where run 0 has no member valid in the search (null values)."""
    run0 = [p for p in front if p["run"] == 0 and p["andness"] is not None and p["xorness"] is not None]
    return {n: max(run0, key=lambda p: p[n])["genome"] for n in ("andness", "xorness")} if run0 else {}


def choose(front: list) -> dict:
    """The chosen material of a gain front (`RULE`); an extreme only where the front has nothing else."""
    extremes = set(run0_extremes(front).values())
    valid = [p for p in front if p["run"] == 0 and p["confirmed"]["valid"]]
    if not valid:
        raise ValueError("run 0's final front has no material valid when confirmed: nothing to choose")
    top = {n: max(p["confirmed"][n] for p in valid) for n in ("andness", "xorness")}
    middle = [p for p in valid if p["genome"] not in extremes] or valid
    return max(middle, key=lambda p: min(p["confirmed"][n] / top[n] for n in top))


SIGNALS = "signals.npz"  # in the design part: what Figs. 5 and 6 draw (`plot.signals`), recorded once
FIGURES = ("design.png", "half_adder_superposed.png", "half_adder_sequential.png")


def measure(genome: str, scene, replicas: int, adder_replicas: int, seed: int, drives=("superposed", "sequential")) -> dict:
    """What Figs. 5 and 6 report of `genome`, confirmed with fresh replicas (from replica 1, `seed`): of two
    inputs `confirmed`, its AND-ness and XOR-ness of `replicas` replicas (`evaluation.evaluate`: gains,
    their std and chaos flags), and for each drive of `drives` `<adder>_<drive>`, the half (two inputs) or
    full (three) adder of `adder_replicas` replicas (`multifunction.adder`)."""
    from jaxgran import evaluation, multifunction

    measured = {}
    if len(scene.input_disks) == 2:
        result = evaluation.evaluate(genome, scene, replicas=replicas, seed=seed, first_replica=1)
        measured["confirmed"] = {
            "andness": float(result.andness[0]), "andness_sem": float(result.andness_sem[0]),
            "xorness": float(result.xorness[0]), "xorness_sem": float(result.xorness_sem[0]),
            "gains": result.gains[0].tolist(), "gains_std": result.gains_std[0].tolist(),
            "chaotic": result.chaotic[0].tolist(), "replicas": replicas, "seed": seed}
    adder = "half_adder" if len(scene.input_disks) == 2 else "full_adder"
    for drive in drives:
        response = multifunction.respond(genome, scene, drive=drive, replicas=adder_replicas, seed=seed,
                                         first_replica=1)
        measured[f"{adder}_{drive}"] = multifunction.adder(response)[0]
    return measured


def _design(out: pathlib.Path, config: dict, front_path: pathlib.Path) -> dict:
    from jaxgran import plot

    with run_folder.hold(out, config) as folder:
        if (out / "summary.json").exists():
            return run_folder.read_json(out / "summary.json")
        scene = jaxgran.preset(config["preset"])
        chosen = choose(run_folder.read_json(front_path))
        genome = chosen["genome"]
        summary = {"genome": genome, "rule": config["rule"], "search": {n: chosen[n] for n in ("andness", "xorness")},
                   **measure(genome, scene, config["replicas"], config["half_adder_replicas"], config["seed"])}
        signals = plot.signals(genome, scene)
        folder.write(SIGNALS, lambda file: np.savez_compressed(file, **signals))
        design_figures(out, summary=summary)
        run_folder.write_json(out / "summary.json", summary)
        return summary


def design_figures(part: pathlib.Path, target: pathlib.Path | None = None, summary: dict | None = None) -> dict:
    """Draw Figs. 5 and 6 (`FIGURES`) of a design part's folder `part` (a run's, or its copy under docs/)
    into `target` (default `part`) from what it recorded alone: its `config.json` (the preset), its
    summary (`summary`, default its `summary.json`: the confirmed values the titles give) and `SIGNALS`
    (the traces drawn). Simulates nothing; returns `{name: figure}`."""
    from jaxgran import plot

    target = part if target is None else target
    summary = run_folder.read_json(part / "summary.json") if summary is None else summary
    scene = jaxgran.preset(run_folder.read_json(part / run_folder.CONFIG)["preset"])
    with np.load(part / SIGNALS) as f:
        signals = {k: f[k] for k in f.files}
    genome = summary["genome"]
    figures = {FIGURES[0]: plot.design(genome, scene, signals, summary["confirmed"], target / FIGURES[0])}
    for drive, name in zip(("superposed", "sequential"), FIGURES[1:]):
        figures[name] = plot.adder(genome, scene, signals, summary[f"half_adder_{drive}"], target / name, drive=drive)
    return figures


def run(out: pathlib.Path, presets=PRESETS, docs: pathlib.Path | None = None, tiny: bool = False) -> dict:
    """Run every part of every preset in `out` (module docstring), in order, skipping finished ones;
    then, with `docs`, export and write the page (`export`, `write_page`). Returns the timing record."""
    for preset in presets:
        if preset not in PRESETS:
            raise ValueError(f"preset must be one of {PRESETS}, got {preset!r}")
    plans = {p: configs(p, tiny) for p in presets}  # every setting validated before any work starts
    out.mkdir(parents=True, exist_ok=True)
    timing = run_folder.read_json(out / TIMING) if (out / TIMING).exists() else {}
    for preset in presets:
        for part in PARTS:
            folder, config = out / preset / part, plans[preset][part]
            done = (folder / "summary.json").exists()
            print(f"== {preset} / {part}: " + ("finished, checked" if done else "running"), flush=True)
            start = time.perf_counter()
            try:
                if part == "design":
                    _design(folder, config, out / preset / "nsga2" / "front.json")
                elif part == "random":
                    random_search.run(folder, config)
                else:
                    experiment.run(folder, config)
            except ValueError:  # refused (`run_folder.hold`: other settings, or in use): nothing ran
                raise
            except BaseException:  # stopped in the middle: the segment counts, the resumed part adds to it
                if not done:
                    _segment(out, timing, f"{preset}/{part}", time.perf_counter() - start)
                raise
            if not done:
                _segment(out, timing, f"{preset}/{part}", time.perf_counter() - start)
    if docs is not None:
        export(out, docs, presets)
        write_page(docs)
    return timing


def _segment(out: pathlib.Path, timing: dict, name: str, seconds: float) -> None:
    """Add one session's `seconds` on part `name` to `timing` (every segment of a resumed part counts),
    with the date and commit it ended at, and write it to `out/TIMING`."""
    record = timing.setdefault(name, {"wall_seconds": 0.0})
    record["wall_seconds"] += seconds
    record.update(ended=time.strftime("%Y-%m-%dT%H:%M:%S%z"), commit=run_folder.provenance()["commit"])
    run_folder.write_json(out / TIMING, timing)


# ---- export: what the page needs, small ----------------------------------------------------------
KEEP = ("config.json", "summary.json", "front.json", "progress.png", "fronts.png", "confirmed_front.png",
        "pareto_configs.png", "histograms.png", SIGNALS, *FIGURES)


def export(out: pathlib.Path, docs: pathlib.Path, presets=PRESETS) -> None:
    """Copy into `docs` what regenerates the page: each part's `KEEP` files, the objectives of every
    generation of the searches (`objectives.npz`, float32), the random samples' objectives
    (`samples.npz`), the timing, and the authors' judgement where it was made (`authors.json`); and draw
    the page's own figures (Figs. 3a, 3b, 4 with the chosen material marked)."""
    from jaxgran import plot

    docs.mkdir(parents=True, exist_ok=True)
    copy = lambda source, target: run_folder.write_atomic(target, lambda file: file.write(source.read_bytes()))
    copy(out / TIMING, docs / TIMING)
    for preset in presets:
        for part in PARTS + ("authors",):
            source, target = out / preset / part, docs / preset / part
            if not source.exists():
                continue
            target.mkdir(parents=True, exist_ok=True)
            for name in KEEP + ("authors.json",):
                if (source / name).exists():
                    copy(source / name, target / name)
            if (source / "history.npz").exists():
                with np.load(source / "history.npz") as history:
                    objectives = history["objectives"].astype(np.float32)
                run_folder.write_atomic(target / "objectives.npz",
                                        lambda file: np.savez_compressed(file, objectives=objectives))
            if (source / "samples.npz").exists():
                with np.load(source / "samples.npz") as samples:
                    kept = {"valid": samples["valid"], **{k: samples[k].astype(np.float32) for k in random_search.KEYS}}
                run_folder.write_atomic(target / "samples.npz", lambda file: np.savez_compressed(file, **kept))
        nsga2_docs = docs / preset / "nsga2"
        if not all((docs / preset / part / "summary.json").exists() for part in ("nsga2", "design")):
            continue  # the figures below need the search and the chosen material
        config = run_folder.read_json(nsga2_docs / run_folder.CONFIG)
        scene = experiment.scene(config)
        labels = experiment.objective(config).labels(scene)
        front = run_folder.read_json(nsga2_docs / "front.json")
        design = run_folder.read_json(docs / preset / "design" / "summary.json")
        with np.load(nsga2_docs / "objectives.npz") as f:
            objectives = f["objectives"].astype(float)
        plot.population_progress(objectives, labels, nsga2_docs / "fig3a.png")
        chosen = next(p for p in front if p["run"] == 0 and p["genome"] == design["genome"])
        plot.fronts(objectives[:, 0], labels, nsga2_docs / "fig3b.png", chosen=(chosen["andness"], chosen["xorness"]))
        marks = {design["genome"]: "magenta"}
        for name, color in (("andness", "green"), ("xorness", "red")):
            marks.setdefault(run0_extremes(front)[name], color)
        plot.pareto_configs([p for p in front if p["run"] == 0], ["andness", "xorness"], scene, nsga2_docs / "fig4.png",
                            limit=16, marks=marks)


# ---- the page: `paper_page`, kept here by name (the command's and the tests' entry points) -------------
def page(docs: pathlib.Path) -> str:
    """docs/paper.md, from the files `export` wrote into `docs` alone (`paper_page.page`)."""
    from jaxgran.search.runs import paper_page

    return paper_page.page(docs)


def write_page(docs: pathlib.Path) -> pathlib.Path:
    """Write `page(docs)` beside `docs` (docs/paper/ gives docs/paper.md); returns its path
    (`paper_page.write_page`)."""
    from jaxgran.search.runs import paper_page

    return paper_page.write_page(docs)
