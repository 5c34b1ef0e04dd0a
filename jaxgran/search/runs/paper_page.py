"""The page of the GECCO 2022 reproduction (docs/paper.md): the markdown that sets every figure and stated
number of the paper beside ours, written from the files `paper.export` copied into `docs` alone (so a
test regenerates it from the repository). Its sizes (population, generations, runs, samples, replicas)
and drive frequencies are those the run folders recorded (`config.json`, `summary.json`), never numbers
of its own; the run itself is `paper`.
"""

from __future__ import annotations

import pathlib

import numpy as np

from jaxgran import measurement
from jaxgran.plot import plus_minus
from jaxgran.search import confirm
from jaxgran.search.algorithms import nsga2
from jaxgran.search.runs import experiment, paper, run_folder

TOP = 5  # the half-adder search's table: this many distinct front materials


def _search(d: pathlib.Path) -> dict:
    """The NSGA-II part's recorded settings (`config.json`), with its scene's drive frequencies `w`."""
    config = run_folder.read_json(d / "nsga2" / run_folder.CONFIG)
    return {**config, "w": experiment.scene(config).frequencies}


def _chaotic(record: dict, frequencies) -> str:
    return ", ".join(measurement.chaotic_cases(record["chaotic"], frequencies)) or "none"


def _drawn(point: dict, key: str) -> str:
    """Two table cells: a point's single draw of `key` (the search's) and its confirmed mean ± sem."""
    c = point["confirmed"]
    return f"{point[key]:.4g} | {plus_minus(c.get(key), c.get(key + '_sem'), 4)}"


def _fig3a(d: pathlib.Path, search: dict) -> list[str]:
    with np.load(d / "nsga2" / "objectives.npz") as f:
        objectives = f["objectives"].astype(float)
    mean = _population_mean(objectives)  # [G, runs, M]
    last = len(mean) - 1
    shown = (0, len(mean) // 2, last)
    lines = ["| objective | " + " | ".join(f"generation {g}" for g in shown) + " | generations whose run-mean fell |",
             "|---|---|---|---|---|"]
    rises = []
    for i, name in enumerate(experiment.objective(search).labels(experiment.scene(search))):
        m = mean[..., i]
        cells = [f"{m[g].mean():.3g} ± {m[g].std(ddof=1):.2g}" for g in shown]
        fell = int((np.diff(m.mean(1)) < 0).sum())
        rises.append(m[-1].mean() > m[0].mean() and fell > 0)
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {fell} of {last} |")
    verdict = ("reproduced: both population means rise over the run and, as in the paper, fall at some "
               "generations" if all(rises) else "differs: a population mean does not rise, or never falls")
    return lines + ["", f"Verdict: {verdict}. Values: population mean (valid members) of each run, then "
                        f"mean ± std (ddof=1) over the {search['runs']} runs, single trajectories."]


def _population_mean(objectives: np.ndarray) -> np.ndarray:
    """`[G, runs, M]`: the mean over each population's valid members (finite objectives)."""
    ok = np.isfinite(objectives).all(-1, keepdims=True)
    return np.where(ok, objectives, 0).sum(2) / np.maximum(ok.sum(2), 1)


def _fig3b(d: pathlib.Path, random_summary: dict, search: dict) -> list[str]:
    with np.load(d / "nsga2" / "objectives.npz") as f:
        run0 = f["objectives"][:, 0].astype(float)
    ok0 = np.isfinite(run0[0]).all(-1)
    median0 = np.median(run0[0][ok0], 0)
    last = run0[-1][np.isfinite(run0[-1]).all(-1)]
    rand = [random_summary["andness"]["median"], random_summary["xorness"]["median"]]
    near = all(0.5 <= m / r <= 2 for m, r in zip(median0, rand))
    spread = last.max(0) / median0
    g = len(run0) - 1
    verdict = (f"reproduced: generation 0 sits near a random material, and generation {g} reaches far out along "
               "both axes" if near and (spread > 2).all() else "differs: see the numbers")
    return [f"Run 0, generation 0: median AND-ness {median0[0]:.3g}, XOR-ness {median0[1]:.3g} (random "
            f"materials' medians: {rand[0]:.3g}, {rand[1]:.3g}). Generation {g}: largest AND-ness "
            f"{last[:, 0].max():.3g}, largest XOR-ness {last[:, 1].max():.3g} (single draws).", "",
            f"Verdict: {verdict}."]


def _fig3c(s: dict, w) -> list[str]:
    paper_values = s["paper"]
    lines = ["| histogram | min | max | mean ± sem (over materials) | paper: min / max / mean | verdict on the mean |",
             "|---|---|---|---|---|---|"]
    cell = lambda value, spec: "-" if value is None else f"{value:{spec}}"  # null: no valid sample to take it over
    for key, label in (("andness", f"AND-ness, w = {w[0]:g}"), ("xorness_w1", f"XOR-ness, w = {w[0]:g} (the authors')"),
                       ("xorness", f"XOR-ness, w = {w[-1]:g} (the paper's text)")):
        st = s[key]
        p = paper_values.get(key) or paper_values["xorness_w1"]
        verdict = "-"  # no mean, or one material's (no standard error): nothing to compare
        if st["mean_sem"] is not None:
            # two independent means of as many draws from one distribution differ by sqrt(2) sem in std
            z = (st["mean"] - p["mean"]) / (np.sqrt(2) * st["mean_sem"])
            verdict = (f"reproduced ({z:+.1f} sd)" if abs(z) <= 2 else f"differs ({z:+.1f} sd)")
        if key == "xorness":
            verdict = (f"not comparable: the paper's {p['mean']} was driven at w = {w[0]:g} (row above); "
                       + verdict)
        mean = cell(st["mean"], ".4g") + ("" if st["mean_sem"] is None else f" ± {st['mean_sem']:.2g}")
        lines.append(f"| {label} | {cell(st['min'], '.3g')} | {cell(st['max'], '.3g')} | {mean} | "
                     f"{p['min']} / {p['max']} / {p['mean']} | {verdict} |")
    lines += ["", f"The extremes are single draws from the tails of {s['samples']} samples. Confirmed with "
              f"{s['confirmation']['replicas']} fresh replicas:", "",
              "| marked | sample | single draw | confirmed mean ± sem | chaotic cases |", "|---|---|---|---|---|"]
    for name, point in s["marked"].items():
        lines.append(f"| {name.replace('_', ' of ', 1)} | {point['sample']} | {_drawn(point, name.split('_', 1)[1])} | "
                     f"{_chaotic(point['confirmed'], w)} |")
    lines += ["", f"{s['samples']} materials, {s['invalid']} invalid, one trajectory each (the paper's protocol); "
              "a mean's error is the standard error over the materials, and a verdict compares two independent "
              f"means of {s['samples']} draws (difference in units of sqrt(2) sem; reproduced within 2)."]
    return lines


def _fig4(d: pathlib.Path, search: dict) -> list[str]:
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
        lines.append(f"| `{p['genome']}` | {_drawn(p, 'andness')} | {_drawn(p, 'xorness')} | "
                     f"{_chaotic(p['confirmed'], search['w'])} |")
    return lines


def _fig56(d: pathlib.Path, w) -> list[str]:
    s = run_folder.read_json(d / "design" / "summary.json")
    c = s["confirmed"]
    g = np.asarray(c["gains"])
    gate = c["andness"] > 1 and c["xorness"] > 1
    lines = [f"Chosen material `{s['genome']}`: {s['rule']}.", "",
             f"Search value (single draw): AND-ness {s['search']['andness']:.4g}, XOR-ness "
             f"{s['search']['xorness']:.4g}. Confirmed ({c['replicas']} fresh replicas): AND-ness "
             f"{plus_minus(c['andness'], c['andness_sem'], 4)}, XOR-ness {plus_minus(c['xorness'], c['xorness_sem'], 4)}; "
             f"gains G01 / G10 / G11 at w = {w[0]:g}: {g[0, 0]:.4g} / {g[0, 1]:.4g} / {g[0, 2]:.4g}, at w = {w[-1]:g}: "
             f"{g[1, 0]:.4g} / {g[1, 1]:.4g} / {g[1, 2]:.4g}; chaotic cases: {_chaotic(c, w)}.", "",
             "Fig. 5 verdict: " + (f"reproduced: an AND gate at w = {w[0]:g} (G11 above both single inputs) and an XOR "
                                   f"gate at w = {w[-1]:g} (G11 below both)." if gate else "differs: not both gates."),
             "", f"| Fig. 6: drive | carry contrast (AND, w = {w[0]:g}): of means | worst replica | sum contrast (XOR, "
             f"w = {w[-1]:g}): of means | worst replica | replicas |", "|---|---|---|---|---|---|"]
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
               "replica (the paper shows one such material, with one weak case, 10)") + ".", "",
              "The figures are drawn from the run's records: the titles give the confirmed values above, the "
              "signals one run of the material without jitter, an undriven case at rest."]
    return lines


def _winners_curse(d: pathlib.Path, random_summary: dict, search: dict) -> list[str]:
    front = run_folder.read_json(d / "nsga2" / "front.json")
    summary = run_folder.read_json(d / "nsga2" / "summary.json")
    w = search["w"]
    lines = ["| objective | search's best single draws (top 3 of all fronts) | their confirmed means ± sem |",
             "|---|---|---|"]
    for n in ("andness", "xorness"):
        top = sorted(front, key=lambda p: -p[n])[:3]
        lines.append(f"| {n} | " + ", ".join(f"{p[n]:.4g}" for p in top) + " | "
                     + ", ".join(plus_minus(p["confirmed"][n], p["confirmed"][f"{n}_sem"], 4) for p in top) + " |")
    shv, chv = summary["search_hypervolume"], summary["confirmed_hypervolume"]
    lines += ["", f"Hypervolume (reference 0, mean ± std over {search['runs']} runs): {shv['mean']:.4g} ± "
                  f"{shv['std']:.3g} as the search measured it, {chv['mean']:.4g} ± {chv['std']:.3g} confirmed.", "",
              "The paper's single-draw bests that its text states are the random search's largest values (its "
              f"Fig. 4 labels are in the figure only). Beside ours, each a single draw of {random_summary['samples']} "
              "and then confirmed:",
              "", "| random search's largest | the paper (single draw) | ours: single draw | ours: confirmed mean ± sem |",
              "|---|---|---|---|"]
    for key, label in (("andness", f"AND-ness, w = {w[0]:g}"), ("xorness_w1", f"XOR-ness, w = {w[0]:g} (the authors')")):
        marked = random_summary["marked"].get(f"max_{key}")
        if marked is not None:
            lines.append(f"| {label} | {random_summary['paper'][key]['max']} | {_drawn(marked, key)} |")
    return lines


def _half_adder_search(d: pathlib.Path) -> list[str]:
    config = run_folder.read_json(d / "half_adder" / run_folder.CONFIG)
    scene, names = experiment.scene(config), ("and_contrast", "xor_contrast")
    front = run_folder.read_json(d / "half_adder" / "front.json")
    distinct = {p["genome"]: p for p in front}.values()
    top = sorted(distinct, key=lambda p: -confirm.weakest(p["confirmed"], names))[:TOP]
    lines = ["| genome | run | carry: search | carry: confirmed worst replica | sum: search | sum: confirmed worst "
             "replica | chaotic cases |", "|---|---|---|---|---|---|---|"]
    for p in top:
        c = p["confirmed"]
        lines.append(f"| `{p['genome']}` | {p['run']} | {p['and_contrast']:.3g} | {plus_minus(c['and_contrast'], None)} | "
                     f"{p['xor_contrast']:.3g} | {plus_minus(c['xor_contrast'], None)} | "
                     f"{_chaotic(c, scene.frequencies)} |")
    return lines + ["", f"The {TOP} distinct front materials with the largest confirmed min(carry, sum) contrast "
                        f"({config['confirm']} fresh replicas; the search measured one trajectory per material)."]


def _authors(d: pathlib.Path) -> list[str]:
    path = d / "authors" / "authors.json"
    if not path.exists():
        return ["Not run in this reproduction (`python experiments/paper/reproduce_paper.py --authors PATH` runs it)."]
    a = run_folder.read_json(path)
    lines = [a["protocol"], "", f"| genome | role | case | theirs (draws) | ours: mean ± std ({a['replicas']} "
             "replicas) | regular? | verdict |", "|---|---|---|---|---|---|---|"]
    for m in a["materials"]:
        for case in m["cases"]:
            lines.append(f"| `{m['genome']}` | {m['role']} | {case['case']} | "
                         + ", ".join(f"{v:.6g}" for v in case["theirs"])
                         + f" | {case['ours_mean']:.6g} ± {case['ours_std']:.2g} | "
                           f"{'yes' if case['regular'] else 'no'} | {case['verdict']} |")
    return lines + ["", f"Verdict: {a['verdict']}."]


def _machine(docs: pathlib.Path) -> str:
    """The first part's machine, from its provenance: devices and host."""
    record = run_folder.read_json(docs / paper.PRESETS[0] / paper.PARTS[0] / run_folder.CONFIG)["provenance"][0]
    return f"{record['devices']} {record['platform'].upper()} devices, host {record['host']}"


def page(docs: pathlib.Path) -> str:
    """docs/paper.md, from the files `paper.export` wrote into `docs` alone."""
    rel = docs.name
    timing = run_folder.read_json(docs / paper.TIMING)
    total = sum(t["wall_seconds"] for t in timing.values())  # every session of every part (`paper.run`)
    commits = sorted({t["commit"] for t in timing.values()})
    ended = max(t["ended"] for t in timing.values())
    lines = ["# The paper, reproduced", "",
             "*Evolving Programmable Computational Metamaterials* (GECCO 2022), every figure and stated number beside "
             "ours. This page is written by `python experiments/paper/reproduce_paper.py` from the files under "
             f"[{rel}/]({rel}/) (`tests/test_paper.py` regenerates it from them and compares); do not edit it by hand.",
             "",
             "Two models: `gecco2022` is the authors' simulator (their missed contacts emulated), `physical` never "
             "misses a contact. The search measures each new material once (one trajectory), as the paper did; "
             "many driven cases are chaotic (docs/chaos.md), so a search value is one draw, and every front is "
             "confirmed with fresh replicas (`confirmed`). Errors: sem over replicas unless said otherwise.", "",
             f"Whole reproduction: {total / 60:.1f} min of wall time, summed over its parts (a resumed part: over "
             f"every session), on the machine it ran on ({_machine(docs)}; the wall time includes whatever else ran "
             f"there), ended {ended[:10]}, commit(s) {', '.join(c[:7] for c in commits)}. Per part:", "",
             "| part | wall time (min) | ended | commit | note |", "|---|---|---|---|---|"]
    for name in [f"{p}/{part}" for p in paper.PRESETS for part in paper.PARTS if f"{p}/{part}" in timing]:
        t = timing[name]
        lines.append(f"| {name} | {t['wall_seconds'] / 60:.1f} | {t['ended'][:16]} | {t['commit'][:7]} |"
                     + (f" {t['note']} |" if "note" in t else " |"))
    for preset in paper.PRESETS:
        d = docs / preset
        missing = [part for part in paper.PARTS if not (d / part / "summary.json").exists()]
        if missing:
            lines += ["", f"## The `{preset}` model", "", f"Not finished yet: {', '.join(missing)} (the command "
                      "resumes there)."]
            continue
        search = _search(d)
        random_summary = run_folder.read_json(d / "random" / "summary.json")
        img = lambda part, name: f"![{name}]({rel}/{preset}/{part}/{name})"
        g = search["generations"]
        lines += ["", f"## The `{preset}` model", "",
                  "### Fig. 3a: population means per generation", "", img("nsga2", "fig3a.png"), "",
                  *_fig3a(d, search), "",
                  f"### Fig. 3b: one run's population at generations 0, {g // 2} and {g}", "",
                  img("nsga2", "fig3b.png"), "", *_fig3b(d, random_summary, search),
                  "", "### Fig. 3c: random search", "", img("random", "histograms.png"), "",
                  *_fig3c(random_summary, search["w"]),
                  "", "### Fig. 4: the final front's materials", "", img("nsga2", "fig4.png"), "", *_fig4(d, search),
                  "", "### Figs. 5 and 6: the chosen material", "",
                  *[line for name in paper.FIGURES for line in (img("design", name), "")], *_fig56(d, search["w"]),
                  "", "### The winner's curse", "",
                  "The paper reports single draws (its Fig. 4 labels, its random-search extremes); so does our search. "
                  "Here they are beside their confirmed means.", "", *_winners_curse(d, random_summary, search),
                  "", "### The half-adder search (beyond the paper)", "", *_half_adder_search(d)]
        if preset == "gecco2022":
            lines += ["", "### The authors' simulator as the judge", "", *_authors(d)]
    return "\n".join(lines) + "\n"


def write_page(docs: pathlib.Path) -> pathlib.Path:
    """Write `page(docs)` beside `docs` (docs/paper/ gives docs/paper.md); returns its path."""
    path = docs.parent / f"{docs.name}.md"
    run_folder.write_atomic(path, lambda file: file.write(page(docs).encode()))
    return path
