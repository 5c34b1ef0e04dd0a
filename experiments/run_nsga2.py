"""The paper's NSGA-II experiment (SPEC.md section 8), checkpointed and resumable.

    python experiments/run_nsga2.py [--population 50] [--generations 250] [--runs 5] [--seed 0]
                                    [--preset physical|gecco2022] [--dtype float64|float32]
                                    [--crossover 0.2] [--bit-flip 0.05] [--distinct] [--set FIELD=VALUE ...]
                                    [--functions AND XOR] [--measure gain|contrast] [--out runs/nsga2-...]

--functions names one gate per drive frequency (`--set frequencies=7,10,13` for three);
--measure gain is the paper's gain ratio (one tone at a time), contrast the output contrast under the
superposed drive (the half adder: `--functions AND XOR --measure contrast`).

Re-running the same command on the same --out resumes; a larger --generations extends a finished run.
A material already simulated in the run is never simulated again (its objectives are cached).
"""

import argparse
import json
import pathlib
import sys
import time

import jaxgran  # noqa: F401  (first: every core becomes a JAX device)
from jaxgran.scene import parse_assignments
from jaxgran.search import experiment


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    defaults = experiment.default_config()
    parser.add_argument("--population", type=int, default=defaults["population"])
    parser.add_argument("--generations", type=int, default=defaults["generations"])
    parser.add_argument("--runs", type=int, default=defaults["runs"])
    parser.add_argument("--seed", type=int, default=defaults["seed"])
    parser.add_argument("--preset", default=defaults["preset"], choices=sorted(jaxgran.PRESETS))
    parser.add_argument("--dtype", default=defaults["dtype"], choices=["float64", "float32"])
    parser.add_argument("--crossover", type=float, default=defaults["crossover"])
    parser.add_argument("--bit-flip", type=float, default=defaults["bit_flip"])
    parser.add_argument("--distinct", action="store_true",
                        help="eliminate duplicate offspring, as pymoo does (off: the paper's loop)")
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                        help="change a Scene field, as in `python -m jaxgran evaluate`")
    parser.add_argument("--functions", nargs="+", default=defaults["functions"], metavar="GATE",
                        help="one gate per drive frequency (default: AND XOR, the paper's)")
    parser.add_argument("--measure", default=defaults["measure"], choices=["gain", "contrast"])
    parser.add_argument("--out", type=pathlib.Path, default=None)
    args = parser.parse_args()
    try:
        config = experiment.default_config(population=args.population, generations=args.generations,
                                           runs=args.runs, seed=args.seed, preset=args.preset,
                                           dtype=args.dtype, crossover=args.crossover, bit_flip=args.bit_flip,
                                           distinct=args.distinct, functions=args.functions,
                                           measure=args.measure,
                                           scene=parse_assignments(jaxgran.preset(args.preset), args.set))
        out = args.out or pathlib.Path("runs") / f"nsga2-{args.preset}-{time.strftime('%Y%m%d-%H%M%S')}"
        summary = experiment.run(out, config)
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print(json.dumps(summary, indent=1))
    print(f"results in {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
