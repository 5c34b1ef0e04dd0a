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
import sys

import jaxgran

jaxgran.configure()  # float64, JAXGRAN_CPU_DEVICES or one CPU device per core: before JAX starts
from jaxgran.search.runs import gradient_run, options  # noqa: E402


def parser() -> argparse.ArgumentParser:
    """This command line: the options every search script shares (`options.parser`) and the relaxation's."""
    d = gradient_run.default_config()
    parser = options.parser(__doc__, d, ("designs", "steps", "learning_rate", "clip", "penalty", "polish", "remat"))
    parser.add_argument("--no-log", dest="log", action="store_false",
                        help="scalarise the objectives, not their logarithms")
    parser.add_argument("--binarize", default=d["binarize"], choices=gradient_run.BINARIZE)
    return parser


def main() -> int:
    return options.main(parser(), gradient_run.default_config, gradient_run.run, "relax")


if __name__ == "__main__":
    sys.exit(main())
