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

`export(out, docs)` copies what the page needs into `docs` (configs with provenance, summaries, fronts,
figures, the objectives of every generation as float32, the random samples' objectives), and `page(docs)`
writes the markdown from those files alone, so a test regenerates it from the repository.
"""

from __future__ import annotations

import pathlib
import shutil
import time

import numpy as np

import jaxgran
from jaxgran import measurement
from jaxgran.search import confirm
from jaxgran.search.algorithms import nsga2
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


def choose(front: list) -> dict:
    """The chosen material of a gain front (`RULE`); an extreme only where the front has nothing else."""
    run0 = [p for p in front if p["run"] == 0]
    extremes = {max(run0, key=lambda p: p[n])["genome"] for n in ("andness", "xorness")} if run0 else set()
    valid = [p for p in run0 if p["confirmed"]["valid"]]
    if not valid:
        raise ValueError("run 0's final front has no material valid when confirmed: nothing to choose")
    top = {n: max(p["confirmed"][n] for p in valid) for n in ("andness", "xorness")}
    middle = [p for p in valid if p["genome"] not in extremes] or valid
    return max(middle, key=lambda p: min(p["confirmed"][n] / top[n] for n in top))


def _design(out: pathlib.Path, config: dict, front_path: pathlib.Path) -> dict:
    from jaxgran import evaluation, multifunction, plot

    with run_folder.hold(out, config) as folder:
        if (out / "summary.json").exists():
            return run_folder.read_json(out / "summary.json")
        scene = jaxgran.preset(config["preset"])
        chosen = choose(run_folder.read_json(front_path))
        genome = chosen["genome"]
        result = evaluation.evaluate(genome, scene, replicas=config["replicas"], seed=config["seed"], first_replica=1)
        summary = {"genome": genome, "rule": config["rule"],
                   "search": {n: chosen[n] for n in ("andness", "xorness")},
                   "confirmed": {"andness": float(result.andness[0]), "andness_sem": float(result.andness_sem[0]),
                                 "xorness": float(result.xorness[0]), "xorness_sem": float(result.xorness_sem[0]),
                                 "gains": result.gains[0].tolist(), "gains_std": result.gains_std[0].tolist(),
                                 "chaotic": result.chaotic[0].tolist(), "replicas": config["replicas"],
                                 "seed": config["seed"]}}
        folder.write("design.png", lambda file: plot.design(genome, scene, file))
        for drive in ("superposed", "sequential"):
            response = multifunction.respond(genome, scene, drive=drive, replicas=config["half_adder_replicas"],
                                             seed=config["seed"], first_replica=1)
            summary[f"half_adder_{drive}"] = multifunction.adder(response)[0]
            folder.write(f"half_adder_{drive}.png", lambda file: plot.adder(genome, scene, file, drive=drive))
        run_folder.write_json(out / "summary.json", summary)
        return summary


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
            if part == "design":
                _design(folder, config, out / preset / "nsga2" / "front.json")
            elif part == "random":
                random_search.run(folder, config)
            else:
                experiment.run(folder, config)
            if not done:
                record = timing.setdefault(f"{preset}/{part}", {"wall_seconds": 0.0})
                record["wall_seconds"] += time.perf_counter() - start
                record.update(ended=time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                              commit=run_folder.provenance()["commit"])
                run_folder.write_json(out / TIMING, timing)
    if docs is not None:
        export(out, docs, presets)
        write_page(docs)
    return timing


# ---- export: what the page needs, small ----------------------------------------------------------
KEEP = ("config.json", "summary.json", "front.json", "progress.png", "fronts.png", "confirmed_front.png",
        "pareto_configs.png", "histograms.png", "design.png", "half_adder_superposed.png",
        "half_adder_sequential.png")


def export(out: pathlib.Path, docs: pathlib.Path, presets=PRESETS) -> None:
    """Copy into `docs` what regenerates the page: each part's `KEEP` files, the objectives of every
    generation of the searches (`objectives.npz`, float32), the random samples' objectives
    (`samples.npz`), the timing, and the authors' judgement where it was made (`authors.json`); and draw
    the page's own figures (Figs. 3a, 3b, 4 with the chosen material marked)."""
    from jaxgran import plot

    docs.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(out / TIMING, docs / TIMING)
    for preset in presets:
        for part in PARTS + ("authors",):
            source, target = out / preset / part, docs / preset / part
            if not source.exists():
                continue
            target.mkdir(parents=True, exist_ok=True)
            for name in KEEP + ("authors.json",):
                if (source / name).exists():
                    shutil.copyfile(source / name, target / name)
            if (source / "history.npz").exists():
                with np.load(source / "history.npz") as history:
                    np.savez_compressed(target / "objectives.npz", objectives=history["objectives"].astype(np.float32))
            if (source / "samples.npz").exists():
                with np.load(source / "samples.npz") as samples:
                    np.savez_compressed(target / "samples.npz", valid=samples["valid"],
                                        **{k: samples[k].astype(np.float32) for k in random_search.KEYS})
        nsga2_docs = docs / preset / "nsga2"
        if not all((docs / preset / part / "summary.json").exists() for part in ("nsga2", "design")):
            continue  # the figures below need the search and the chosen material
        scene = jaxgran.preset(preset)
        front = run_folder.read_json(nsga2_docs / "front.json")
        design = run_folder.read_json(docs / preset / "design" / "summary.json")
        with np.load(nsga2_docs / "objectives.npz") as f:
            objectives = f["objectives"].astype(float)
        plot.population_progress(objectives, ["AND-ness (w=7)", "XOR-ness (w=10)"], nsga2_docs / "fig3a.png")
        chosen = next(p for p in front if p["run"] == 0 and p["genome"] == design["genome"])
        plot.fronts(objectives[:, 0], ["AND-ness (w=7)", "XOR-ness (w=10)"], nsga2_docs / "fig3b.png",
                    chosen=(chosen["andness"], chosen["xorness"]))
        run0 = [p for p in front if p["run"] == 0]
        marks = {design["genome"]: "magenta"}
        for name, color in (("andness", "green"), ("xorness", "red")):
            marks.setdefault(max(run0, key=lambda p: p[name])["genome"], color)
        plot.pareto_configs(run0, ["andness", "xorness"], scene, nsga2_docs / "fig4.png", limit=16, marks=marks)


# ---- the page -----------------------------------------------------------------------------------
def _pm(value, sem, digits=3) -> str:
    if value is None:
        return "invalid"
    return f"{value:.{digits}g}" + ("" if sem is None or not np.isfinite(sem) else f" ± {sem:.2g}")


def _chaotic(record) -> str:
    flags = np.asarray(record["chaotic"], bool)
    if not flags.any():
        return "none"
    return ", ".join(f"{c}@{w:g}" for f, w in enumerate((7, 10)) for i, c in enumerate(measurement.DRIVEN)
                     if flags[f, i])


def _fig3a(d: pathlib.Path) -> list[str]:
    with np.load(d / "nsga2" / "objectives.npz") as f:
        objectives = f["objectives"].astype(float)
    mean = _population_mean(objectives)  # [G, runs, M]
    lines = ["| objective | generation 0 | generation 125 | generation 250 | generations whose run-mean fell |",
             "|---|---|---|---|---|"]
    rises = []
    for i, name in enumerate(("AND-ness (w=7)", "XOR-ness (w=10)")):
        m = mean[..., i]
        cells = [f"{m[g].mean():.3g} ± {m[g].std(ddof=1):.2g}" for g in (0, len(m) // 2, len(m) - 1)]
        fell = int((np.diff(m.mean(1)) < 0).sum())
        rises.append(m[-1].mean() > m[0].mean() and fell > 0)
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {fell} of {len(m) - 1} |")
    verdict = ("reproduced: both population means rise over the run and, as in the paper, fall at some "
               "generations" if all(rises) else "differs: a population mean does not rise, or never falls")
    return lines + ["", f"Verdict: {verdict}. Values: population mean (valid members) of each run, then "
                        "mean ± std (ddof=1) over the 5 runs, single trajectories."]


def _population_mean(objectives: np.ndarray) -> np.ndarray:
    """`[G, runs, M]`: the mean over each population's valid members (finite objectives)."""
    ok = np.isfinite(objectives).all(-1, keepdims=True)
    return np.where(ok, objectives, 0).sum(2) / np.maximum(ok.sum(2), 1)


def _fig3b(d: pathlib.Path, random_summary: dict) -> list[str]:
    with np.load(d / "nsga2" / "objectives.npz") as f:
        run0 = f["objectives"][:, 0].astype(float)
    ok0 = np.isfinite(run0[0]).all(-1)
    median0 = np.median(run0[0][ok0], 0)
    last = run0[-1][np.isfinite(run0[-1]).all(-1)]
    rand = [random_summary["andness"]["median"], random_summary["xorness"]["median"]]
    near = all(0.5 <= m / r <= 2 for m, r in zip(median0, rand))
    spread = last.max(0) / median0
    verdict = ("reproduced: generation 0 sits near a random material, and generation 250 reaches far out along "
               "both axes" if near and (spread > 2).all() else "differs: see the numbers")
    return [f"Run 0, generation 0: median AND-ness {median0[0]:.3g}, XOR-ness {median0[1]:.3g} (random "
            f"materials' medians: {rand[0]:.3g}, {rand[1]:.3g}). Generation 250: largest AND-ness "
            f"{last[:, 0].max():.3g}, largest XOR-ness {last[:, 1].max():.3g} (single draws).", "",
            f"Verdict: {verdict}."]


def _fig3c(d: pathlib.Path) -> list[str]:
    s = run_folder.read_json(d / "random" / "summary.json")
    paper = s["paper"]
    lines = ["| histogram | min | max | mean ± sem (over materials) | paper: min / max / mean | verdict on the mean |",
             "|---|---|---|---|---|---|"]
    for key, label in (("andness", "AND-ness, w = 7"), ("xorness_w1", "XOR-ness, w = 7 (the authors')"),
                       ("xorness", "XOR-ness, w = 10 (the paper's text)")):
        st = s[key]
        p = paper.get(key) or paper["xorness_w1"]
        # two independent means of 5000 draws from one distribution differ by sqrt(2) sem in std
        z = (st["mean"] - p["mean"]) / (np.sqrt(2) * st["mean_sem"])
        verdict = (f"reproduced ({z:+.1f} sd)" if abs(z) <= 2 else f"differs ({z:+.1f} sd)")
        if key == "xorness":
            verdict = "not comparable: the paper's 1.622 was driven at w = 7 (row above); " + verdict
        lines.append(f"| {label} | {st['min']:.3g} | {st['max']:.3g} | {st['mean']:.4g} ± {st['mean_sem']:.2g} | "
                     f"{p['min']} / {p['max']} / {p['mean']} | {verdict} |")
    lines += ["", "The extremes are single draws from the tails of 5000 samples. Confirmed with "
              f"{s['confirmation']['replicas']} fresh replicas:", "",
              "| marked | sample | single draw | confirmed mean ± sem | chaotic cases |", "|---|---|---|---|---|"]
    for name, point in s["marked"].items():
        key = name.split("_", 1)[1]
        c = point["confirmed"]
        lines.append(f"| {name.replace('_', ' of ', 1)} | {point['sample']} | {point[key]:.4g} | "
                     f"{_pm(c.get(key), c.get(key + '_sem'), 4)} | {_chaotic(c)} |")
    lines += ["", f"{s['samples']} materials, {s['invalid']} invalid, one trajectory each (the paper's protocol); "
              "a mean's error is the standard error over the materials, and a verdict compares two independent "
              "means of 5000 draws (difference in units of sqrt(2) sem; reproduced within 2)."]
    return lines


def _fig4(d: pathlib.Path) -> list[str]:
    front = run_folder.read_json(d / "nsga2" / "front.json")
    with np.load(d / "nsga2" / "objectives.npz") as f:
        last = f["objectives"][-1].astype(float)  # [runs, mu, M]
    on_front = [np.isin(np.arange(len(o)), nsga2.first_front(o)).mean() for o in last]
    run0 = [p for p in front if p["run"] == 0]
    verdict = ("reproduced: every member of every final population is on its run's front" if min(on_front) == 1
               else f"differs: {100 * (1 - min(on_front)):.0f} % of a final population is dominated")
    lines = [f"Run 0's final front has {len(run0)} distinct materials; the share of each final population on its "
             f"run's first front: {', '.join(f'{100 * s:.0f} %' for s in on_front)}.", "",
             f"Verdict: {verdict} (the paper: \"All the solutions of the last generation ... are Pareto-optimal\").",
             "", "Run 0's front, search value (single draw) and confirmed mean ± sem:", "",
             "| genome | AND-ness: search | confirmed | XOR-ness: search | confirmed | chaotic cases |",
             "|---|---|---|---|---|---|"]
    for p in sorted(run0, key=lambda p: p["andness"]):
        c = p["confirmed"]
        lines.append(f"| `{p['genome']}` | {p['andness']:.4g} | {_pm(c['andness'], c['andness_sem'], 4)} | "
                     f"{p['xorness']:.4g} | {_pm(c['xorness'], c['xorness_sem'], 4)} | {_chaotic(c)} |")
    return lines


def _fig56(d: pathlib.Path) -> list[str]:
    s = run_folder.read_json(d / "design" / "summary.json")
    c = s["confirmed"]
    g = np.asarray(c["gains"])
    gate = c["andness"] > 1 and c["xorness"] > 1
    lines = [f"Chosen material `{s['genome']}`: {s['rule']}.", "",
             f"Search value (single draw): AND-ness {s['search']['andness']:.4g}, XOR-ness "
             f"{s['search']['xorness']:.4g}. Confirmed ({c['replicas']} fresh replicas): AND-ness "
             f"{_pm(c['andness'], c['andness_sem'], 4)}, XOR-ness {_pm(c['xorness'], c['xorness_sem'], 4)}; "
             f"gains G01 / G10 / G11 at w = 7: {g[0, 0]:.4g} / {g[0, 1]:.4g} / {g[0, 2]:.4g}, at w = 10: "
             f"{g[1, 0]:.4g} / {g[1, 1]:.4g} / {g[1, 2]:.4g}; chaotic cases: {_chaotic(c)}.", "",
             "Fig. 5 verdict: " + ("reproduced: an AND gate at w = 7 (G11 above both single inputs) and an XOR gate at "
                                   "w = 10 (G11 below both)." if gate else "differs: not both gates."), "",
             "| Fig. 6: drive | carry contrast (AND, w = 7): of means | worst replica | sum contrast (XOR, w = 10): "
             "of means | worst replica | replicas |", "|---|---|---|---|---|---|"]
    for drive in ("superposed", "sequential"):
        h = s[f"half_adder_{drive}"]
        lines.append(f"| {drive} | {h['carry_contrast']:.3g} | {h['carry_contrast_worst']:.3g} | "
                     f"{h['sum_contrast']:.3g} | {h['sum_contrast_worst']:.3g} | {h['replicas']} |")
    sup = s["half_adder_superposed"]
    works = sup["carry_contrast_worst"] > 1 and sup["sum_contrast_worst"] > 1
    lines += ["", "A contrast is the smallest 1-output over the largest 0-output (above 1: every case reads right; "
              "worst replica: over every replica). Fig. 6 verdict: " +
              ("reproduced: under the superposed drive the chosen material is a half adder in every replica"
               if works else "differs: under the superposed drive the chosen material is not a half adder in every "
               "replica (the paper shows one such material, with one weak case, 10)") + "."]
    return lines


def _winners_curse(d: pathlib.Path, random_summary: dict) -> list[str]:
    front = run_folder.read_json(d / "nsga2" / "front.json")
    summary = run_folder.read_json(d / "nsga2" / "summary.json")
    lines = ["| objective | search's best single draws (top 3 of all fronts) | their confirmed means ± sem |",
             "|---|---|---|"]
    for n in ("andness", "xorness"):
        top = sorted(front, key=lambda p: -p[n])[:3]
        lines.append(f"| {n} | " + ", ".join(f"{p[n]:.4g}" for p in top) + " | "
                     + ", ".join(_pm(p["confirmed"][n], p["confirmed"][f"{n}_sem"], 4) for p in top) + " |")
    shv, chv = summary["search_hypervolume"], summary["confirmed_hypervolume"]
    lines += ["", f"Hypervolume (reference 0, mean ± std over 5 runs): {shv['mean']:.4g} ± {shv['std']:.3g} as "
                  f"the search measured it, {chv['mean']:.4g} ± {chv['std']:.3g} confirmed.", "",
              "The paper's single-draw bests that its text states are the random search's largest values (its "
              "Fig. 4 labels are in the figure only). Beside ours, each a single draw of 5000 and then confirmed:",
              "", "| random search's largest | the paper (single draw) | ours: single draw | ours: confirmed mean ± sem |",
              "|---|---|---|---|"]
    for key, label in (("andness", "AND-ness, w = 7"), ("xorness_w1", "XOR-ness, w = 7 (the authors')")):
        marked = random_summary["marked"].get(f"max_{key}")
        if marked is None:
            continue
        c = marked["confirmed"]
        lines.append(f"| {label} | {random_summary['paper'][key]['max']} | {marked[key]:.4g} | "
                     f"{_pm(c.get(key), c.get(key + '_sem'), 4)} |")
    return lines


def _half_adder_search(d: pathlib.Path) -> list[str]:
    front = run_folder.read_json(d / "half_adder" / "front.json")
    distinct = {p["genome"]: p for p in front}.values()
    best = lambda p: min(p["confirmed"]["and_contrast"] or 0, p["confirmed"]["xor_contrast"] or 0)
    top = sorted(distinct, key=lambda p: -best(p))[:5]
    lines = ["| genome | run | carry: search | carry: confirmed worst replica | sum: search | sum: confirmed worst "
             "replica | chaotic cases |", "|---|---|---|---|---|---|---|"]
    for p in top:
        c = p["confirmed"]
        lines.append(f"| `{p['genome']}` | {p['run']} | {p['and_contrast']:.3g} | {_pm(c['and_contrast'], None)} | "
                     f"{p['xor_contrast']:.3g} | {_pm(c['xor_contrast'], None)} | {_chaotic(c)} |")
    n = top[0]["confirmed"]["replicas"] if top else 0
    return lines + ["", f"The 5 distinct front materials with the largest confirmed min(carry, sum) contrast ({n} "
                        "fresh replicas; the search measured one trajectory per material)."]


def _authors(d: pathlib.Path) -> list[str]:
    path = d / "authors" / "authors.json"
    if not path.exists():
        return ["Not run in this reproduction (`python experiments/judge_with_authors.py --authors PATH` runs it)."]
    a = run_folder.read_json(path)
    lines = [a["protocol"], "", "| genome | role | case | theirs (draws) | ours: mean ± std (16 replicas) | "
             "regular? | verdict |", "|---|---|---|---|---|---|---|"]
    for m in a["materials"]:
        for case in m["cases"]:
            lines.append(f"| `{m['genome']}` | {m['role']} | {case['case']} | "
                         + ", ".join(f"{v:.6g}" for v in case["theirs"])
                         + f" | {case['ours_mean']:.6g} ± {case['ours_std']:.2g} | "
                           f"{'yes' if case['regular'] else 'no'} | {case['verdict']} |")
    return lines + ["", f"Verdict: {a['verdict']}."]


def _machine(docs: pathlib.Path) -> str:
    """The first part's machine, from its provenance: devices and host."""
    record = run_folder.read_json(docs / PRESETS[0] / PARTS[0] / "config.json")["provenance"][0]
    return f"{record['devices']} {record['platform'].upper()} devices, host {record['host']}"


def page(docs: pathlib.Path) -> str:
    """docs/paper.md, from the files `export` wrote into `docs` alone."""
    rel = docs.name
    timing = run_folder.read_json(docs / TIMING)
    total = sum(t["wall_seconds"] for t in timing.values())
    commits = sorted({t["commit"] for t in timing.values()})
    ended = max(t["ended"] for t in timing.values())
    lines = ["# The paper, reproduced", "",
             "*Evolving Programmable Computational Metamaterials* (GECCO 2022), every figure and stated number beside "
             "ours. This page is written by `python experiments/reproduce_paper.py` from the files under "
             f"[{rel}/]({rel}/) (`tests/test_paper.py` regenerates it from them and compares); do not edit it by hand.",
             "",
             "Two models: `gecco2022` is the authors' simulator (their missed contacts emulated), `physical` never "
             "misses a contact. The search measures each new material once (one trajectory), as the paper did; "
             "many driven cases are chaotic (docs/chaos.md), so a search value is one draw, and every front is "
             "confirmed with fresh replicas (`confirmed`). Errors: sem over replicas unless said otherwise.", "",
             f"Whole reproduction: {total / 60:.1f} min of wall time, summed over its parts, on the machine it ran "
             f"on ({_machine(docs)}; the wall time includes whatever else ran there), ended {ended[:10]}, "
             f"commit(s) {', '.join(c[:7] for c in commits)}. Per part:", "",
             "| part | wall time (min) | ended | commit | note |", "|---|---|---|---|---|"]
    for name in [f"{p}/{part}" for p in PRESETS for part in PARTS if f"{p}/{part}" in timing]:
        t = timing[name]
        lines.append(f"| {name} | {t['wall_seconds'] / 60:.1f} | {t['ended'][:16]} | {t['commit'][:7]} |"
                     + (f" {t['note']} |" if "note" in t else " |"))
    for preset in PRESETS:
        d = docs / preset
        missing = [part for part in PARTS if not (d / part / "summary.json").exists()]
        if missing:
            lines += ["", f"## The `{preset}` model", "", f"Not finished yet: {', '.join(missing)} (the command "
                      "resumes there)."]
            continue
        random_summary = run_folder.read_json(d / "random" / "summary.json")
        img = lambda part, name: f"![{name}]({rel}/{preset}/{part}/{name})"
        lines += ["", f"## The `{preset}` model", "",
                  "### Fig. 3a: population means per generation", "", img("nsga2", "fig3a.png"), "", *_fig3a(d),
                  "", "### Fig. 3b: one run's population at generations 0, 125 and 250", "", img("nsga2", "fig3b.png"),
                  "", *_fig3b(d, random_summary),
                  "", "### Fig. 3c: random search", "", img("random", "histograms.png"), "", *_fig3c(d),
                  "", "### Fig. 4: the final front's materials", "", img("nsga2", "fig4.png"), "", *_fig4(d),
                  "", "### Figs. 5 and 6: the chosen material", "", img("design", "design.png"), "",
                  img("design", "half_adder_superposed.png"), "", img("design", "half_adder_sequential.png"), "",
                  *_fig56(d),
                  "", "### The winner's curse", "",
                  "The paper reports single draws (its Fig. 4 labels, its random-search extremes); so does our search. "
                  "Here they are beside their confirmed means.", "", *_winners_curse(d, random_summary),
                  "", "### The half-adder search (beyond the paper)", "", *_half_adder_search(d)]
        if preset == "gecco2022":
            lines += ["", "### The authors' simulator as the judge", "", *_authors(d)]
    return "\n".join(lines) + "\n"


def write_page(docs: pathlib.Path) -> pathlib.Path:
    """Write `page(docs)` beside `docs` (docs/paper/ gives docs/paper.md); returns its path."""
    path = docs.parent / f"{docs.name}.md"
    run_folder.write_atomic(path, lambda file: file.write(page(docs).encode()))
    return path

