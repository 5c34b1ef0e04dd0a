"""docs/gradients.md and docs/gradients/summary.json, written from the committed comparisons.

Each comparison of gradient design against black-box search is one *problem file* under docs/gradients/
(`<name>.json`, written by its study), in the row schema of `summary.json`:

    {"name": str, "parameters": int, "budget_s": float, "better": "lower" | "higher",
     "methods": {NAME: {"kind": "gradient" | "black-box", "confirmed": [one confirmed best per seed],
                        "wall_s": [one per seed]}},
     "provenance": [run_folder.provenance() of each session], optional "pilot": true, "note": str}

Optional, shown on the page where present: per method `"gains"` (one `{case: confirmed gain}` per seed, null where invalid)
and `"chaotic"` (one count of chaotic cases per seed) of each seed's best, and a problem's
`"loss_per_epoch"` (`{seed: [a method's own loss per epoch]}`, with `"loss_of"` naming the method).

`collect(folder)` reads and checks every problem file (a confirmed best is null where the seed's best
was invalid on its fresh replicas: it ranks below every valid one), `summary(problems)` is the
machine-readable summary, `comparison(problem)` the verdict on one problem (the best gradient method
against the best black-box one by median, one-sided Mann-Whitney p that the gradient's seeds are
better, and that they are worse) and `page(problems)` the markdown page.

How informative a gradient is, apart from any problem, is one results file under docs/gradients/
(`INFORMATIVENESS`, in a subfolder so that `collect` does not read it as a problem; written by
experiments/studies/gradient_informativeness.py): `informativeness(record)` is its section of the page.
"""

from __future__ import annotations

import json
import math
import pathlib

import numpy as np

KINDS = ("gradient", "black-box")
BETTER = ("lower", "higher")
SUMMARY = "summary.json"
COMMAND = "python experiments/studies/gradients.py"  # what writes the page, named on it
INFORMATIVENESS = "informativeness/informativeness.json"  # under docs/gradients/
LYAPUNOV_EDGES = (-0.25, 0.0, 0.25, 0.5, 1.0)  # bins of the largest finite-time Lyapunov exponent, 1 / time unit


def check(problem: dict, path: str = "problem") -> dict:
    """`problem` if it holds the schema's keys with valid values, else a ValueError naming the key."""
    for key in ("name", "parameters", "budget_s", "better", "methods"):
        if key not in problem:
            raise ValueError(f"{path}: missing key {key!r}")
    if problem["better"] not in BETTER:
        raise ValueError(f"{path}: better must be one of {BETTER}, got {problem['better']!r}")
    if not problem["methods"]:
        raise ValueError(f"{path}: methods must name at least one method")
    for name, m in problem["methods"].items():
        if m.get("kind") not in KINDS:
            raise ValueError(f"{path}: methods[{name!r}].kind must be one of {KINDS}, got {m.get('kind')!r}")
        if len(m.get("confirmed", [])) != len(m.get("wall_s", [])) or not m.get("confirmed"):
            raise ValueError(f"{path}: methods[{name!r}] needs one confirmed value and one wall_s per seed, "
                             f"got {len(m.get('confirmed', []))} and {len(m.get('wall_s', []))}")
        for key in ("gains", "chaotic"):
            if key in m and len(m[key]) != len(m["confirmed"]):
                raise ValueError(f"{path}: methods[{name!r}].{key} needs one entry per seed, got "
                                 f"{len(m[key])} for {len(m['confirmed'])} seeds")
    return problem


def collect(folder: pathlib.Path) -> list[dict]:
    """Every problem file of `folder` (all `*.json` but summary.json), checked, sorted by name."""
    files = sorted(p for p in pathlib.Path(folder).glob("*.json") if p.name != SUMMARY)
    return sorted((check(json.loads(p.read_text()), str(p)) for p in files), key=lambda p: p["name"])


def _ranked(values: list, better: str) -> np.ndarray:
    """Confirmed values as "larger is better" floats, an invalid seed (null) below every valid one."""
    sign = 1.0 if better == "higher" else -1.0
    return np.array([-math.inf if v is None else sign * float(v) for v in values])


def comparison(problem: dict) -> dict:
    """Per method its seed count, median and quartiles of the confirmed bests (linear interpolation; null
    where one falls on, or between, an invalid seed) and median wall time; the best method of each kind by median, and the one-sided
    Mann-Whitney p that the best gradient method's seeds are better than the best black-box method's, and
    the one that they are worse (both null when a kind is missing)."""
    from scipy import stats

    better = problem["better"]
    sign = 1.0 if better == "higher" else -1.0
    methods = {}
    for name, m in problem["methods"].items():
        ranked = _ranked(m["confirmed"], better)
        with np.errstate(invalid="ignore"):  # a quantile between an invalid seed and a valid one: null
            q = np.quantile(ranked, [0.25, 0.5, 0.75])
        value = lambda x: float(sign * x) if np.isfinite(x) else None
        methods[name] = {"kind": m["kind"], "seeds": len(ranked), "median": value(q[1]),
                         "quartiles": sorted([value(q[0]), value(q[2])], key=lambda v: (v is not None, v)),
                         "median_wall_s": float(np.median(m["wall_s"])), "_rank": float(np.nan_to_num(q[1], nan=-math.inf))}
    best = {}
    for kind in KINDS:
        named = [n for n, m in methods.items() if m["kind"] == kind]
        best[kind] = max(named, key=lambda n: methods[n]["_rank"]) if named else None
    p = {"greater": None, "less": None}
    if best["gradient"] and best["black-box"]:
        a = _ranked(problem["methods"][best["gradient"]]["confirmed"], better)
        b = _ranked(problem["methods"][best["black-box"]]["confirmed"], better)
        p = {side: float(stats.mannwhitneyu(a, b, alternative=side).pvalue) for side in p}
    for m in methods.values():
        del m["_rank"]
    return {"methods": methods, "best_gradient": best["gradient"], "best_black_box": best["black-box"],
            "p_gradient_better": p["greater"], "p_gradient_worse": p["less"]}


def summary(problems: list[dict]) -> dict:
    """The machine-readable summary: `{"problems": [...]}`, each problem file's row with its comparison."""
    return {"problems": [{**p, "comparison": comparison(p)} for p in problems]}


def _number(v) -> str:
    return "invalid" if v is None else f"{v:.4g}"


def _provenance(prov: dict) -> str:
    """One markdown line of a session's `run_folder.provenance()` record."""
    return (f"- {prov.get('started', '?')}, commit {str(prov.get('commit', '?'))[:10]}"
            f"{' (dirty)' if prov.get('dirty') else ''}, {prov.get('devices', '?')} "
            f"{prov.get('device_kind', '?')} device(s) on {prov.get('host', '?')}: "
            f"`{' '.join(prov.get('command', ['?'])[1:])}`")


def of_folder(folder: pathlib.Path) -> tuple[str, dict]:
    """docs/gradients.md's text and summary.json's record from docs/gradients folder `folder`: its problem
    files (`collect`) and its informativeness results, if any."""
    problems = collect(folder)
    return page(problems, COMMAND, informativeness_record(folder)), summary(problems)


def informativeness_record(folder: pathlib.Path) -> dict | None:
    """The informativeness results of docs/gradients folder `folder` (`INFORMATIVENESS`), None if it has none."""
    path = pathlib.Path(folder) / INFORMATIVENESS
    return json.loads(path.read_text()) if path.exists() else None


def _share(informative: list) -> str:
    """"share (k of n)" of the sound entries (True/False; None: unsound, left out), "-" for none."""
    known = [x for x in informative if x is not None]
    return f"{sum(known) / len(known):.2f} ({sum(known)} of {len(known)})" if known else "-"


def informativeness(record: dict, edges: tuple = LYAPUNOV_EDGES) -> list[str]:
    """Markdown lines of the informativeness section from a gradient_informativeness.py results record:

        {"objectives": [M names], "threshold": float, "settings": {"h": float, ...},
         "groups": {GROUP: {"horizons": {"<steps>": {"informative": [G][M] true/false/null (unsound),
                                                     "lyapunov": [G] float or null (not finite),
                                                     "chaotic": [G] bool}}}},
         "provenance": [run_folder.provenance() of each session]}

    A table per horizon and group of the share of sound materials whose gradient is informative, per
    objective; and one per horizon and bin of the largest Lyapunov exponent (`edges`; a null exponent,
    an overflowed tangent, in the last bin), and one per horizon and chaos flag, all groups together."""
    names, groups = record["objectives"], record["groups"]
    horizons = sorted({int(h) for g in groups.values() for h in g["horizons"]})
    at = lambda g, h: groups[g]["horizons"].get(str(h))
    lines = ["", "## How informative a gradient is", "",
             f"The change a gradient predicts at a step of h = {record['settings']['h']:g} in `s` along a unit "
             "direction `v` (about h / 5.5 per disk; one Adam step of the optimiser, learning rate 0.1 on the "
             "logits, moves each disk's `s` by up to 0.025), `h * grad . v`, against the measured change "
             "`f(s + h v) - f(s)` (one-sided: what a step does, so less often within the threshold than "
             "benchmarks/gradient_check.py's central differences); a gradient is *informative* where their "
             "relative error is below "
             f"{record['threshold']:g} (gradient_check.py's threshold). Groups: random interior materials "
             "(`s ~ U[0.2, 0.8]`), random binary genomes, and the committed NSGA-II front of the physical model "
             "([paper/physical/nsga2/front.json](paper/physical/nsga2/front.json), evolved at 10000 steps); binary "
             "materials are stepped inward (`v` points into [0, 1] at every disk). Each horizon is a physical "
             "scene of that many steps, recorded over its second half. Shares are of the sound materials (FIRE, "
             "runs and tangent sound at `s` and `s + h v`), with the counts; the results, every material's "
             f"numbers: [gradients/{INFORMATIVENESS}](gradients/{INFORMATIVENESS}).", "",
             "| steps | objective | " + " | ".join(groups) + " |", "|---|---|" + "---|" * len(groups)]
    for h in horizons:
        for i, name in enumerate(names):
            cells = [_share([row[i] for row in at(g, h)["informative"]]) if at(g, h) else "-" for g in groups]
            lines.append(f"| {h} | {name} | " + " | ".join(cells) + " |")
    labels = [f"< {edges[0]:g}"] + [f"{a:g} .. {b:g}" for a, b in zip(edges, edges[1:])] + [f">= {edges[-1]:g}"]
    lines += ["", "The same shares by the largest finite-time Lyapunov exponent of the material (`tangent.flags`' "
                  "`lyapunov` at the same horizon, the largest over frequencies and cases, per unit time; an "
                  f"overflowed tangent counts in the last bin), all groups together, {' / '.join(names)}:", "",
              "| steps | " + " | ".join(labels) + " |", "|---|" + "---|" * len(labels)]
    for h in horizons:
        binned = [[[] for _ in names] for _ in labels]
        for g in groups:
            if at(g, h):
                for row, lyapunov in zip(at(g, h)["informative"], at(g, h)["lyapunov"]):
                    b = len(edges) if lyapunov is None else int(np.searchsorted(edges, lyapunov, side="right"))
                    for i, x in enumerate(row):
                        binned[b][i].append(x)
        lines.append(f"| {h} | " + " | ".join(" / ".join(_share(x) for x in cell) for cell in binned) + " |")
    lines += ["", "And by the tangent's chaos flag (`tangent.flags`' `chaotic`, any frequency or case), all groups "
                  f"together, {' / '.join(names)}:", "", "| steps | regular | chaotic |", "|---|---|---|"]
    for h in horizons:
        rows = [(row, c) for g in groups if at(g, h) for row, c in zip(at(g, h)["informative"], at(g, h)["chaotic"])]
        cells = [" / ".join(_share([row[i] for row, c in rows if c == chaotic]) for i in range(len(names)))
                 for chaotic in (False, True)]
        lines.append(f"| {h} | " + " | ".join(cells) + " |")
    return lines + [""] + [_provenance(prov) for prov in record.get("provenance", [])]


def _details(problem: dict) -> list[str]:
    """The page's lines for a problem's optional records: the confirmed gains and chaotic cases of each
    method's bests (medians over seeds), and a method's own loss per epoch (median and range over seeds
    at six epochs)."""
    lines = []
    with_gains = {n: m for n, m in problem["methods"].items() if "gains" in m}
    if with_gains:
        cases = list(next(g for m in with_gains.values() for g in m["gains"] if g is not None))
        lines += ["", "Confirmed gains of each seed's best (median over seeds) and its chaotic cases (all seeds):", "",
                  "| method | " + " | ".join(f"gain {c}" for c in cases) + " | chaotic cases |",
                  "|---|" + "---|" * (len(cases) + 1)]
        for name, m in with_gains.items():
            valid = [g for g in m["gains"] if g is not None and None not in g.values()]
            medians = [_number(float(np.median([g[c] for g in valid])) if valid else None) for c in cases]
            chaotic = f"{sum(m['chaotic'])} of {len(m['chaotic']) * len(cases)}" if "chaotic" in m else "?"
            lines.append(f"| {name} | " + " | ".join(medians) + f" | {chaotic} |")
    if problem.get("loss_per_epoch"):
        curves = np.array(list(problem["loss_per_epoch"].values()), float)  # [seeds, epochs]
        epochs = np.unique(np.linspace(0, curves.shape[1] - 1, 6).round().astype(int))
        lines += ["", f"{problem.get('loss_of', 'The gradient method')}'s own loss over its epochs "
                      f"(median over {len(curves)} seeds, min .. max):", "",
                  "| epoch | " + " | ".join(str(e) for e in epochs) + " |", "|---|" + "---|" * len(epochs),
                  "| loss | " + " | ".join(f"{np.median(curves[:, e]):.3g} ({curves[:, e].min():.3g} .. "
                                            f"{curves[:, e].max():.3g})" for e in epochs) + " |"]
    return lines


def page(problems: list[dict], command: str, informativeness_results: dict | None = None) -> str:
    """docs/gradients.md: per problem the table of methods and the verdict, with where it came from;
    then, given a gradient_informativeness.py results record, how informative a gradient is."""
    lines = ["# Gradient design against black-box search", "",
             f"Generated by `{command}` from the problem files under [gradients/](gradients/) "
             "(machine-readable: [gradients/summary.json](gradients/summary.json)); do not edit by hand.",
             "Each method's seeds ran at the problem's budget of wall time; every best is confirmed on fresh "
             "replicas (an invalid confirmed best ranks below every valid one). The p is one-sided "
             "Mann-Whitney: the best gradient method's seeds better than the best black-box method's.", "",
             "Where gradients carry information at all is measured by the tangent chaos map "
             "([tangent.md](tangent.md)); what one gradient costs, in forward evaluations, by "
             "`benchmarks/gradient_cost.py` ([search.md](search.md))."]
    for p in problems:
        c = comparison(p)
        lines += ["", f"## {p['name']} ({p['parameters']} parameters, {p['budget_s']:g} s per seed, "
                      f"{p['better']} is better)" + (" — pilot" if p.get("pilot") else ""), ""]
        if p.get("note"):
            lines += [p["note"], ""]
        lines += ["| method | kind | seeds | median confirmed best | quartiles | median wall s |",
                  "|---|---|---|---|---|---|"]
        for name, m in c["methods"].items():
            lo, hi = m["quartiles"]
            lines.append(f"| {name} | {m['kind']} | {m['seeds']} | {_number(m['median'])} | "
                         f"{_number(lo)} .. {_number(hi)} | {m['median_wall_s']:.4g} |")
        if c["p_gradient_better"] is not None:
            verdict = "beats" if c["p_gradient_better"] < 0.05 else "does not beat (at p < 0.05)"
            lines += ["", f"Best gradient method **{c['best_gradient']}** {verdict} the best black-box method "
                          f"**{c['best_black_box']}**: p = {c['p_gradient_better']:.3g} (that it is worse: "
                          f"p = {c['p_gradient_worse']:.3g})."]
        details = _details(p)
        lines += details + [""] * bool(details)  # the provenance list apart from a table
        lines += [_provenance(prov) for prov in p.get("provenance", [])]
    if informativeness_results is not None:
        lines += informativeness(informativeness_results)
    return "\n".join(lines) + "\n"
