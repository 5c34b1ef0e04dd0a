"""The winner's curse: the paper's protocol against the noise-aware search at equal simulation cost, every
final front re-measured with fresh replicas.

    python experiments/winners_curse.py [--runs 5] [--population 50] [--generations 40] [--fresh 32]
                                        [--preset physical] [--set FIELD=VALUE ...] [--out runs/winners-curse]

1. `paper/`: NSGA-II on single trajectories (`replicas = max_replicas = 1`), `--generations` generations;
   its cost in replica-runs (one material measured once) is the budget of the others.
2. `noise-aware/`: new materials measured once, survivors given one more replica per generation up to 8,
   objectives of the replica means, stopped at the paper run's budget.
   `lcb/`: two replicas per new material, up to 16, selection on mean - 2 sem, the same budget.
3. Every final-front material of every run is measured again with `--fresh` fresh replicas (another
   seed, replica 0 excluded). Per protocol: the median ratio of reported to fresh objective, the share
   of front points confirmed (every objective within 3 combined standard errors of its fresh value; the
   reported value's standard error is the fresh per-replica spread over the square root of the replicas
   it was measured with), and the hypervolume of the fresh values, per run.

Each search resumes from its folder; `winners_curse.json` holds the table, which is also printed.
"""

from __future__ import annotations

import argparse
import json
import pathlib

import jaxgran

jaxgran.configure()

import numpy as np  # noqa: E402

from jaxgran.scene import parse_assignments  # noqa: E402
from jaxgran.search import experiment  # noqa: E402
from jaxgran.search.hypervolume import hypervolume  # noqa: E402

PROTOCOLS = {
    "paper": dict(replicas=1, max_replicas=1),
    "noise-aware": dict(replicas=1, max_replicas=8),
    "lcb": dict(replicas=2, max_replicas=16, objective="lcb"),
}


def remeasure(out: pathlib.Path, config: dict, fresh: int) -> dict:
    front = json.loads((out / "front.json").read_text())
    scene, goal = experiment.scene(config), experiment.objective(config)
    names = goal.names(scene)
    genomes = np.array([[int(c) for c in p["genome"]] for p in front])
    values, sound = goal.sample(genomes, scene, fresh, first_replica=1, seed=config["seed"] + 10_000)
    f, sem = goal.score(values, sound)
    reported = np.array([[p[n] for n in names] for p in front])
    n_rep = np.array([p["replicas"] for p in front])[:, None]
    spread = sem * np.sqrt(fresh)  # the fresh per-replica spread of each objective
    combined = spread * np.sqrt(1 / n_rep + 1 / fresh)
    confirmed = np.all(np.abs(reported - f) <= 3 * combined, axis=1)
    runs = sorted({p["run"] for p in front})
    run_of = np.array([p["run"] for p in front])
    hv = [hypervolume(f[run_of == r], experiment.REFERENCE) for r in runs]
    reported_hv = [hypervolume(reported[run_of == r], experiment.REFERENCE) for r in runs]
    summary = json.loads((out / "summary.json").read_text())
    return {
        "front_points": len(front), "replica_runs": summary["replica_runs"], "generations": summary["generations"],
        "median_reported_over_fresh": {n: float(np.median(reported[:, i] / f[:, i])) for i, n in enumerate(names)},
        "confirmed_share": float(confirmed.mean()),
        "fresh_hypervolume": {"per_run": hv, "mean": float(np.mean(hv)), "std": float(np.std(hv))},
        "reported_hypervolume": {"mean": float(np.mean(reported_hv)), "std": float(np.std(reported_hv))},
        "points": [{**p, **{f"fresh_{n}": float(f[k, i]) for i, n in enumerate(names)},
                    **{f"fresh_{n}_sem": float(sem[k, i]) for i, n in enumerate(names)},
                    "confirmed": bool(confirmed[k])} for k, p in enumerate(front)],
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--population", type=int, default=50)
    parser.add_argument("--generations", type=int, default=40)
    parser.add_argument("--fresh", type=int, default=32)
    parser.add_argument("--preset", default="physical", choices=sorted(jaxgran.PRESETS))
    parser.add_argument("--protocols", nargs="+", default=list(PROTOCOLS), choices=list(PROTOCOLS))
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                        help="change a Scene field, as in `python -m jaxgran evaluate`")
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("runs/winners-curse"))
    args = parser.parse_args()
    common = dict(runs=args.runs, population=args.population, preset=args.preset,
                  scene=parse_assignments(jaxgran.preset(args.preset), args.set))
    budget = None
    table = {}
    for name in ["paper"] + [p for p in args.protocols if p != "paper"]:
        settings = dict(common, **PROTOCOLS[name])
        if name == "paper":
            settings["generations"] = args.generations
        else:  # as many generations as the budget allows
            settings.update(generations=100 * args.generations, budget=budget)
        config = experiment.default_config(**settings)
        summary = experiment.run(args.out / name, config)
        budget = budget or summary["replica_runs"]
        table[name] = remeasure(args.out / name, json.loads((args.out / name / "config.json").read_text()),
                                args.fresh)
        (args.out / "winners_curse.json").write_text(json.dumps(table, indent=1, allow_nan=False))
    names = list(table["paper"]["median_reported_over_fresh"])
    print(f"| protocol | replica-runs | generations | front points | median reported/fresh ({', '.join(names)}) "
          "| confirmed | fresh hypervolume | reported hypervolume |")
    print("|---|---|---|---|---|---|---|---|")
    for name, t in table.items():
        ratio = " / ".join(f"{t['median_reported_over_fresh'][n]:.3f}" for n in names)
        print(f"| {name} | {t['replica_runs']} | {t['generations']} | {t['front_points']} | {ratio} | "
              f"{t['confirmed_share']:.0%} | {t['fresh_hypervolume']['mean']:.1f} ± {t['fresh_hypervolume']['std']:.1f} | "
              f"{t['reported_hypervolume']['mean']:.1f} ± {t['reported_hypervolume']['std']:.1f} |")


if __name__ == "__main__":
    main()
