"""Which noise protocol pays? The paper's protocol against the guarded noise-aware search (and its
lower-confidence-bound variant) at an equal replica-run budget, judged by confirmed hypervolume.

    python experiments/studies/winners_curse.py [--runs 10] [--population 30] [--generations 20] [--confirm 16]
                                        [--protocols paper guarded lcb] [--preset physical]
                                        [--set FIELD=VALUE ...] [--out runs/winners-curse]

1. `paper/`: NSGA-II on single trajectories (`replicas = max_replicas = 1`), `--generations`
   generations; its cost in replica-runs (one material measured once) is the budget of the others.
2. `guarded/`: new materials measured once; an entrant about to demote a first-front member is
   measured again (doubling, up to 8 replicas) while measured once or chaotic, and the selection made
   again (`jaxgran.search.runs.experiment`). `lcb/`: two replicas per new material, guarded up to 8,
   selection on the one-sided 97.5 % Student-t lower bound. Both stop at the paper run's budget.
3. Every search confirms its final fronts with `--confirm` fresh replicas (another seed, replica 0
   excluded). Per protocol: the confirmed hypervolume of each run (mean and std with ddof=1), the
   confirmed hypervolume per 1000 replica-runs, the median ratio of the search's value to the
   confirmed one, the share of front points confirmed (every objective within 3 combined standard
   errors), and the two-sided Mann-Whitney U test of its per-run confirmed hypervolumes against the
   paper's.

Each search resumes from its folder; `winners_curse.json` holds the table, which is also printed.
"""

from __future__ import annotations

import argparse
import json
import pathlib

import jaxgran

jaxgran.configure()

import numpy as np  # noqa: E402
import scipy.stats  # noqa: E402

from jaxgran.cli import parse_assignments  # noqa: E402
from jaxgran.search import confirm  # noqa: E402
from jaxgran.search.runs import experiment, run_folder  # noqa: E402

PROTOCOLS = {
    "paper": dict(replicas=1, max_replicas=1),
    "guarded": dict(replicas=1, max_replicas=8),
    "lcb": dict(replicas=2, max_replicas=8, objective="lcb"),
}


def judge(out: pathlib.Path, config: dict) -> dict:
    """The confirmed numbers of one protocol's finished folder `out`."""
    front = json.loads((out / "front.json").read_text())
    summary = json.loads((out / "summary.json").read_text())
    names = experiment.objective(config).names(experiment.scene(config))
    search = np.array([[np.nan if p[n] is None else p[n] for n in names] for p in front],  # null: invalid
                      float).reshape(-1, len(names))
    search_sem = np.array([[p[f"{n}_sem"] if p[f"{n}_sem"] is not None else 0.0 for n in names]
                           for p in front]).reshape(-1, len(names))
    confirmed = confirm.values([p["confirmed"] for p in front], names)
    confirmed_sem = np.array([[p["confirmed"][f"{n}_sem"] or 0.0 if p["confirmed"]["valid"] else np.nan for n in names]
                              for p in front]).reshape(-1, len(names))
    valid = np.isfinite(confirmed).all(-1) & np.isfinite(search).all(-1)  # valid in the search and confirmed
    # the search value's error: its own replicas' spread where it had several, else the fresh spread
    spread = confirmed_sem * np.sqrt(config["confirm"])
    n_rep = np.array([p["replicas"] for p in front])[:, None]
    search_err = np.where(n_rep > 1, search_sem, spread / np.sqrt(n_rep))
    combined = np.sqrt(search_err ** 2 + confirmed_sem ** 2)
    agrees = valid & np.all(np.abs(search - confirmed) <= 3 * combined, axis=1)
    hv = summary["confirmed_hypervolume"]
    return {
        "front_points": len(front), "replica_runs": summary["replica_runs"], "generations": summary["generations"],
        "confirmed_hypervolume": hv,
        "confirmed_hypervolume_per_1000_replica_runs": 1000 * hv["mean"] / summary["replica_runs"],
        "search_hypervolume": summary["search_hypervolume"],
        "median_search_over_confirmed": {n: float(np.median(search[valid, i] / confirmed[valid, i])) if valid.any()
                                         else None for i, n in enumerate(names)},
        "invalid_when_confirmed": int((~np.isfinite(confirmed).all(-1)).sum()),
        "confirmed_share": float(agrees.mean()) if len(front) else None,
        "wall_seconds": summary["wall_seconds"],
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=10)
    parser.add_argument("--population", type=int, default=30)
    parser.add_argument("--generations", type=int, default=20)
    parser.add_argument("--confirm", type=int, default=confirm.REPLICAS)
    parser.add_argument("--preset", default="physical", choices=sorted(jaxgran.PRESETS))
    parser.add_argument("--protocols", nargs="+", default=list(PROTOCOLS), choices=list(PROTOCOLS))
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                        help="change a Scene field, as in `python -m jaxgran evaluate`")
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("runs/winners-curse"))
    args = parser.parse_args()
    common = dict(runs=args.runs, population=args.population, preset=args.preset, confirm=args.confirm,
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
        table[name] = judge(args.out / name, config)
        if name != "paper":
            u = scipy.stats.mannwhitneyu(table[name]["confirmed_hypervolume"]["per_run"],
                                         table["paper"]["confirmed_hypervolume"]["per_run"], alternative="two-sided")
            table[name]["against_paper"] = {"mann_whitney_u": float(u.statistic), "p_value": float(u.pvalue)}
        run_folder.write_json(args.out / "winners_curse.json", table)
    names = list(table["paper"]["median_search_over_confirmed"])
    print(f"| protocol | replica-runs | generations | front points | confirmed hypervolume (mean ± std, ddof=1) "
          f"| per 1000 replica-runs | median search/confirmed ({', '.join(names)}) | confirmed | U, p against paper |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, t in table.items():
        ratio = " / ".join("-" if t["median_search_over_confirmed"][n] is None else
                           f"{t['median_search_over_confirmed'][n]:.3f}" for n in names)
        test = (f"{t['against_paper']['mann_whitney_u']:.0f}, {t['against_paper']['p_value']:.3f}"
                if "against_paper" in t else "-")
        share = "-" if t["confirmed_share"] is None else f"{t['confirmed_share']:.0%}"
        hv = t["confirmed_hypervolume"]
        print(f"| {name} | {t['replica_runs']} | {t['generations']} | {t['front_points']} | {hv['mean']:.1f} ± "
              f"{hv['std']:.1f} | {t['confirmed_hypervolume_per_1000_replica_runs']:.2f} | {ratio} | {share} | {test} |")


if __name__ == "__main__":
    main()
