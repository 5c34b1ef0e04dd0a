"""docs/gradients.md and docs/gradients/summary.json, written from the committed comparisons.

Each comparison of gradient design against black-box search is one *problem file* under docs/gradients/
(`<name>.json`, written by its study), in the row schema of `summary.json`:

    {"name": str, "parameters": int, "budget_s": float, "better": "lower" | "higher",
     "methods": {NAME: {"kind": "gradient" | "black-box", "confirmed": [one confirmed best per seed],
                        "wall_s": [one per seed]}},
     "provenance": [run_folder.provenance() of each session], optional "pilot": true, "note": str}

`collect(folder)` reads and checks every problem file (a confirmed best is null where the seed's best
was invalid on its fresh replicas: it ranks below every valid one), `summary(problems)` is the
machine-readable summary, `comparison(problem)` the verdict on one problem (the best gradient method
against the best black-box one by median, one-sided Mann-Whitney p that the gradient's seeds are
better) and `page(problems)` the markdown page.
"""

from __future__ import annotations

import json
import math
import pathlib

import numpy as np

KINDS = ("gradient", "black-box")
BETTER = ("lower", "higher")
SUMMARY = "summary.json"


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
    Mann-Whitney p that the best gradient method's seeds are better than the best black-box method's
    (null when a kind is missing)."""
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
    p = None
    if best["gradient"] and best["black-box"]:
        a = _ranked(problem["methods"][best["gradient"]]["confirmed"], better)
        b = _ranked(problem["methods"][best["black-box"]]["confirmed"], better)
        p = float(stats.mannwhitneyu(a, b, alternative="greater").pvalue)
    for m in methods.values():
        del m["_rank"]
    return {"methods": methods, "best_gradient": best["gradient"], "best_black_box": best["black-box"],
            "p_gradient_better": p}


def summary(problems: list[dict]) -> dict:
    """The machine-readable summary: `{"problems": [...]}`, each problem file's row with its comparison."""
    return {"problems": [{**p, "comparison": comparison(p)} for p in problems]}


def _number(v) -> str:
    return "invalid" if v is None else f"{v:.4g}"


def page(problems: list[dict], command: str) -> str:
    """docs/gradients.md: per problem the table of methods and the verdict, with where it came from."""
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
                          f"**{c['best_black_box']}**: p = {c['p_gradient_better']:.3g}."]
        for prov in p.get("provenance", []):
            lines.append(f"- {prov.get('started', '?')}, commit {str(prov.get('commit', '?'))[:10]}"
                         f"{' (dirty)' if prov.get('dirty') else ''}, {prov.get('devices', '?')} "
                         f"{prov.get('device_kind', '?')} device(s) on {prov.get('host', '?')}: "
                         f"`{' '.join(prov.get('command', ['?'])[1:])}`")
    return "\n".join(lines) + "\n"
