"""What an adaptive confirmation saves on the committed paper fronts, and whether its values stay those
of the full one (issue 35 item 4, issue 36 item 2).

For each front (`front.json` of an NSGA-II run folder, beside its `config.json`): every member's genome
is confirmed again, in one process, with the same replicas and seed as its committed `confirmed`
record, three ways (`jaxgran.search.confirm.confirm`): every design all replicas (the default),
`adaptive="spread"` and `adaptive="tangent"` (2 replicas for the designs that need no more). Printed
per front and way: the wall time (each way compiled first), the replica-runs (one design measured once: all its driven runs), the
tangent runs, the designs given all replicas, and how many confirmed values (objectives of every member)
stay within their error bar of the committed ones:
`|new - committed| <= max(3 * max(sem_new, sem_committed), 1e-12 * |committed|)` (the relative 1e-12:
a regular design's 2 replicas agree with its 16 to rounding, below its standard error's own rounding),
both None (invalid) counting as agreement. The numbers go to `--results` (strict JSON with the date,
commit, `nproc` and command).

    python benchmarks/adaptive_confirm.py                       # both paper fronts, every member
    python benchmarks/adaptive_confirm.py --runs 0 --members 3  # run 0's first 3 members only
"""

import argparse
import json
import os
import pathlib
import time

import jaxgran

jaxgran.configure()  # float64 before JAX starts
import numpy as np  # noqa: E402

from jaxgran.search import confirm  # noqa: E402
from jaxgran.search.runs import experiment, run_folder  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]
FRONTS = [ROOT / "docs/paper/gecco2022/nsga2/front.json", ROOT / "docs/paper/physical/nsga2/front.json"]
WAYS = (None, "spread", "tangent")


def agrees(new: dict, old: dict, names) -> list[bool]:
    """Per objective of `names`: is `new`'s confirmed value within its error bar of `old`'s?"""
    out = []
    for n in names:
        a, b = new[n], old[n]
        if a is None or b is None:
            out.append(a is None and b is None)
            continue
        sem = max(new[f"{n}_sem"] or 0.0, old[f"{n}_sem"] or 0.0)
        out.append(abs(a - b) <= max(3 * sem, 1e-12 * abs(b)))
    return out


def measure(path: pathlib.Path, runs, members: int | None) -> dict:
    config = json.loads((path.parent / "config.json").read_text())
    scene, goal = experiment.scene(config), experiment.objective(config)
    front = [p for p in json.loads(path.read_text()) if runs is None or p["run"] in runs][:members]
    (replicas,), (seed,) = {p["confirmed"]["replicas"] for p in front}, {p["confirmed"]["seed"] for p in front}
    genomes = np.array([[int(b) for b in p["genome"]] for p in front], np.int8)
    names = goal.names(scene)
    cases = len(scene.frequencies) * len(jaxgran.measurement.measured_cases(scene))
    out = {"front": str(path.relative_to(ROOT)), "preset": config["preset"], "members": len(front),
           "replicas": replicas, "seed": seed, "ways": {}}
    for way in WAYS:  # compiled first, on the first member, so that no way's time counts compilation
        confirm.confirm(genomes[:1], scene, goal, replicas, seed, adaptive=way)
    for way in WAYS:
        start = time.perf_counter()
        records = confirm.confirm(genomes, scene, goal, replicas, seed, adaptive=way)
        wall = time.perf_counter() - start
        ok = [agrees(r, p["confirmed"], names) for r, p in zip(records, front)]
        bit = [all(r[n] == p["confirmed"][n] for n in names) for r, p in zip(records, front)]
        out["ways"][str(way)] = {
            "wall_s": wall, "replica_runs": sum(r["replicas"] for r in records),
            "tangent_runs": len(front) * cases if way == "tangent" else 0,
            "all_replicas": sum(r["replicas"] == replicas for r in records),
            "values": len(front) * len(names), "within_error_bar": int(np.sum(ok)),
            "members_equal_to_committed": int(np.sum(bit)),
            "few_replicas_largest_relative_difference": max(
                (abs(r[n] - p["confirmed"][n]) / abs(p["confirmed"][n]) for r, p in zip(records, front)
                 if r["replicas"] < replicas and r["valid"] and p["confirmed"]["valid"] for n in names), default=None),
            "outside": [{"genome": p["genome"], "committed": {n: p["confirmed"][n] for n in names},
                         "new": {n: r[n] for n in names}, "replicas": r["replicas"],
                         "committed_sem": {n: p["confirmed"][f"{n}_sem"] for n in names},
                         "new_sem": {n: r[f"{n}_sem"] for n in names}}
                        for r, p, o in zip(records, front, ok) if not all(o)]}
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--fronts", nargs="+", type=pathlib.Path, default=FRONTS, help="front.json files")
    parser.add_argument("--runs", nargs="+", type=int, default=None, help="only these runs' members (default all)")
    parser.add_argument("--members", type=int, default=None, help="only the first this many (default all)")
    parser.add_argument("--results", type=pathlib.Path, default=ROOT / "docs/adaptive_confirm.json")
    args = parser.parse_args()
    if args.members is not None and args.members < 1:
        parser.error(f"--members must be an integer >= 1, got {args.members}")
    fronts = [measure(p.resolve(), args.runs, args.members) for p in args.fronts]
    for f in fronts:
        full = f["ways"]["None"]
        print(f"{f['front']} ({f['preset']}): {f['members']} members, {f['replicas']} replicas, seed {f['seed']}")
        print(f"  {'way':8} {'wall s':>7} {'replica-runs':>12} {'saved':>6} {'tangent runs':>12} "
              f"{'all R':>5} {'within':>9} {'equal':>6}")
        for way, w in f["ways"].items():
            print(f"  {way:8} {w['wall_s']:7.1f} {w['replica_runs']:12d} "
                  f"{1 - w['replica_runs'] / full['replica_runs']:6.0%} {w['tangent_runs']:12d} "
                  f"{w['all_replicas']:5d} {w['within_error_bar']:4d}/{w['values']:<4d} "
                  f"{w['members_equal_to_committed']:6d}")
    prov = run_folder.provenance()
    record = {"date": time.strftime("%Y-%m-%d"), "commit": prov["commit"], "dirty": prov["dirty"],
              "nproc": os.cpu_count(), "command": prov["command"], "fronts": fronts}
    args.results.parent.mkdir(parents=True, exist_ok=True)
    args.results.write_text(json.dumps(record, indent=1, allow_nan=False) + "\n")
    print(f"wrote {args.results}")


if __name__ == "__main__":
    main()
