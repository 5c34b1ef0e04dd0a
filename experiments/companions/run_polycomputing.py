"""The GECCO 2023 authors' polycomputing experiment (their exp3), on their settings, confirmed.

    python experiments/companions/run_polycomputing.py [--runs 5] [--population 100] [--generations 500] [--seed 0]
                                            [--gate NAND] [--preset gecco2023] [--dtype float64|float32]
                                            [--set FIELD=VALUE ...] [--replicas 1] [--confirm 8]
                                            [--confirm-seed S] [--out runs/polycomputing-...]

AFPO (`jaxgran.search.algorithms.afpo`, the authors' variant) evolves each disk's stiffness in [1, 10] at 0.1 and
the two input ports, maximising minus the worst --gate error at each frequency (gains rounded to 2
decimals; docs/search.md, "Polycomputing"). All runs advance together, one call per generation. Each
new material is measured with --replicas replicas (default 1, the authors' protocol).

At the end each run's final front (on fitness) is measured again with --confirm fresh replicas, the
best of each run (the smallest confirmed worst error over the frequencies) is set beside the authors'
five final bests, confirmed alike: `summary.json`, `front.json`, `best.png`, `authors_best.png`.
Re-running the same command on the same --out resumes; a larger --generations extends a finished run.
"""

import argparse
import pathlib
import sys

import jaxgran

jaxgran.configure()  # float64, JAXGRAN_CPU_DEVICES or one CPU device per core: before JAX starts
from jaxgran.cli import parse_assignments  # noqa: E402
from jaxgran.search.runs import polycomputing, run_folder  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    defaults = polycomputing.default_config()
    for name in ("runs", "population", "generations", "seed", "replicas", "confirm"):
        parser.add_argument(f"--{name.replace('_', '-')}", type=int, default=defaults[name])
    parser.add_argument("--gate", default=defaults["gate"])
    parser.add_argument("--preset", default=defaults["preset"], choices=sorted(jaxgran.PRESETS))
    parser.add_argument("--dtype", default=None, choices=["float64", "float32"])
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                        help="change a Scene field, as in `python -m jaxgran evaluate`")
    parser.add_argument("--confirm-seed", type=int, default=None, help="seed of the confirmation (default seed + 10000)")
    parser.add_argument("--out", type=pathlib.Path, default=None)
    args = parser.parse_args()
    configure = lambda: polycomputing.default_config(
        runs=args.runs, population=args.population, generations=args.generations, seed=args.seed, gate=args.gate,
        preset=args.preset, dtype=args.dtype, replicas=args.replicas, confirm=args.confirm,
        confirm_seed=args.confirm_seed, scene=parse_assignments(jaxgran.preset(args.preset), args.set))
    return run_folder.command(polycomputing.run, configure, args.out, "polycomputing")


if __name__ == "__main__":
    sys.exit(main())
