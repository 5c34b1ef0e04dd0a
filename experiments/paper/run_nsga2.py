"""The paper's NSGA-II experiment (docs/protocol.md, section 8), checkpointed, resumable, and confirmed.

    python experiments/paper/run_nsga2.py [--population 50] [--generations 250] [--runs 5] [--seed 0]
                                    [--preset physical|gecco2022|fast|gecco2023|evoapps2022_mass|...]
                                    [--dtype float64|float32]
                                    [--crossover 0.2] [--bit-flip 0.05] [--distinct] [--set FIELD=VALUE ...]
                                    [--functions AND XOR] [--measure gain|contrast]
                                    [--replicas 1] [--max-replicas 1] [--objective mean|lcb] [--lcb-level 0.975]
                                    [--budget REPLICA_RUNS] [--confirm 16] [--confirm-seed S]
                                    [--confirm-adaptive spread|tangent]
                                    [--out runs/nsga2-...]

--functions names one gate per drive frequency (`--set frequencies=7,10,13` for three; one,
`--functions AND`, on the evoapps2022 presets, which drive one: the default two are refused there);
--measure gain is the paper's gain ratio (one tone at a time), contrast the output contrast under the
superposed drive (the half adder: `--functions AND XOR --measure contrast`).

The search (docs/search.md): each new material is measured with --replicas replicas (default 1, the
paper's protocol). With --max-replicas above --replicas, survival is guarded: an entrant about to
demote a member of the first front is measured again (its replicas doubled, up to --max-replicas) while
it is measured once or chaotic, and the selection is made again. --objective lcb selects on the lower
confidence bound at --lcb-level. --budget stops at that many replica-runs (one replica-run: one material
measured once), so that protocols compare at equal simulation cost.

At the end every final-front material is measured again with --confirm fresh replicas (seed
--confirm-seed, default seed + 10000; replica 0 excluded): `front.json` gives both values, and
`summary.json` both hypervolumes. --confirm-adaptive gives all of them only to the designs that need
them, 2 to the others: those regular on 2 replicas (`spread`), or on one tangent run per case
(`tangent`; not with --measure contrast); each record says its replicas (docs/chaos.md).

Re-running the same command on the same --out resumes; a larger --generations or --budget extends a
finished run. A replica already simulated in the run is never simulated again (all are logged).
"""

import argparse
import pathlib
import sys

import jaxgran

jaxgran.configure()  # float64, JAXGRAN_CPU_DEVICES or one CPU device per core: before JAX starts
from jaxgran.cli import parse_assignments  # noqa: E402
from jaxgran.search.runs import experiment, run_folder  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    defaults = experiment.default_config()
    parser.add_argument("--population", type=int, default=defaults["population"])
    parser.add_argument("--generations", type=int, default=defaults["generations"])
    parser.add_argument("--runs", type=int, default=defaults["runs"])
    parser.add_argument("--seed", type=int, default=defaults["seed"])
    parser.add_argument("--preset", default=defaults["preset"], choices=sorted(jaxgran.PRESETS))
    parser.add_argument("--dtype", default=None, choices=["float64", "float32"],
                        help="float type (default: the preset's, float32 in fast and float64 otherwise)")
    parser.add_argument("--crossover", type=float, default=defaults["crossover"])
    parser.add_argument("--bit-flip", type=float, default=defaults["bit_flip"])
    parser.add_argument("--distinct", action="store_true",
                        help="eliminate duplicate offspring, as pymoo does (off: the paper's loop)")
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                        help="change a Scene field, as in `python -m jaxgran evaluate`")
    parser.add_argument("--functions", nargs="+", default=defaults["functions"], metavar="GATE",
                        help="one gate per drive frequency (default: AND XOR, the paper's)")
    parser.add_argument("--measure", default=defaults["measure"], choices=["gain", "contrast"])
    parser.add_argument("--replicas", type=int, default=1, help="replicas of a new material (default 1)")
    parser.add_argument("--max-replicas", type=int, default=None,
                        help="replicas a guarded entrant may accumulate (default: --replicas, no guard)")
    parser.add_argument("--objective", default=defaults["objective"], choices=["mean", "lcb"])
    parser.add_argument("--lcb-level", type=float, default=defaults["lcb_level"])
    parser.add_argument("--budget", type=int, default=None, help="stop after this many replica-runs")
    parser.add_argument("--confirm", type=int, default=defaults["confirm"],
                        help="fresh replicas that re-measure the final fronts (default 16)")
    parser.add_argument("--confirm-seed", type=int, default=None, help="their seed (default: --seed + 10000)")
    parser.add_argument("--confirm-adaptive", default=None, choices=["spread", "tangent"],
                        help="all --confirm replicas only for the designs that need them, the others 2, decided by "
                             "2 replicas' spread or by one tangent run per case (default: every design all)")
    parser.add_argument("--out", type=pathlib.Path, default=None)
    args = parser.parse_args()
    configure = lambda: experiment.default_config(
        population=args.population, generations=args.generations, runs=args.runs, seed=args.seed,
        preset=args.preset, dtype=args.dtype, crossover=args.crossover, bit_flip=args.bit_flip,
        distinct=args.distinct, functions=args.functions, measure=args.measure, replicas=args.replicas,
        max_replicas=args.max_replicas, objective=args.objective, lcb_level=args.lcb_level, budget=args.budget,
        confirm=args.confirm, confirm_seed=args.confirm_seed, confirm_adaptive=args.confirm_adaptive,
        scene=parse_assignments(jaxgran.preset(args.preset), args.set))
    return run_folder.command(experiment.run, configure, args.out, f"nsga2-{args.preset}")


if __name__ == "__main__":
    sys.exit(main())
