"""Gradient-relaxed design (continuous stiffness, optax), checkpointed and resumable.

    python experiments/studies/run_relax.py [--designs 8] [--steps 60] [--learning-rate 0.1] [--clip 1.0]
                                    [--penalty 1.0] [--polish 2] [--seed 0] [--dtype float64]
                                    [--no-log] [--remat 100] [--binarize penalty|straight_through]
                                    [--set FIELD=VALUE ...] [--out runs/relax-...]

Each design maximises `a*log(AND-ness) + (1-a)*log(XOR-ness)` for its own weight `a` (evenly in [0, 1])
over continuous stiffness fractions, with an annealed penalty pushing them to 0/1 (or, with
--binarize straight_through, over binary materials by the gradient paper's straight-through estimator:
a threshold at 0.5 forward, the identity backward; --penalty unused); it is then rounded and polished
by exact bit flips. Re-running the same command on the same --out resumes.
"""

import argparse
import pathlib
import sys

import jaxgran

jaxgran.configure()  # float64, JAXGRAN_CPU_DEVICES or one CPU device per core: before JAX starts
from jaxgran.cli import parse_assignments  # noqa: E402
from jaxgran.search.runs import gradient_run, run_folder  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    d = gradient_run.default_config()
    parser.add_argument("--designs", type=int, default=d["designs"])
    parser.add_argument("--steps", type=int, default=d["steps"])
    parser.add_argument("--learning-rate", type=float, default=d["learning_rate"])
    parser.add_argument("--clip", type=float, default=d["clip"])
    parser.add_argument("--penalty", type=float, default=d["penalty"])
    parser.add_argument("--polish", type=int, default=d["polish"])
    parser.add_argument("--seed", type=int, default=d["seed"])
    parser.add_argument("--dtype", default=d["dtype"], choices=["float64", "float32"])
    parser.add_argument("--no-log", action="store_true", help="scalarise the objectives, not their logarithms")
    parser.add_argument("--remat", type=int, default=d["remat"])
    parser.add_argument("--binarize", default=d["binarize"], choices=gradient_run.BINARIZE)
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE")
    parser.add_argument("--out", type=pathlib.Path, default=None)
    args = parser.parse_args()
    configure = lambda: gradient_run.default_config(
        designs=args.designs, steps=args.steps, learning_rate=args.learning_rate, clip=args.clip,
        penalty=args.penalty, polish=args.polish, seed=args.seed, dtype=args.dtype, log=not args.no_log,
        remat=args.remat, binarize=args.binarize, scene=parse_assignments(jaxgran.physical(), args.set))
    return run_folder.command(gradient_run.run, configure, args.out, "relax")


if __name__ == "__main__":
    sys.exit(main())
