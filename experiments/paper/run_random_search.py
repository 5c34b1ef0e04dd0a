"""Random-search baseline (docs/protocol.md, section 8): uniform random materials, scored in one pass.

    python experiments/paper/run_random_search.py [--samples 5000] [--seed 0] [--preset physical|gecco2022|fast|gecco2023]
                                            [--dtype float64|float32] [--chunk 250] [--replicas R]
                                            [--confirm 16] [--confirm-adaptive spread|tangent] [--out runs/random-...]

Objectives are replica means (`--replicas`, default 4; 1 in gecco2022, the paper's protocol). The folder
(`jaxgran.search.runs.random_search`) holds `config.json`, `samples.npz`, `front.json` (the samples' front and
the best and worst of each histogram, each confirmed by `--confirm` fresh replicas, seed + 10000;
--confirm-adaptive gives all of them only to the materials that need them, 2 to the others, as in
run_nsga2.py, and each record says its replicas),
`summary.json` (statistics beside the paper's) and `histograms.png` (Fig. 3c). Re-running the same
command on a finished folder prints its summary; other settings are refused. A preset that drives one
frequency (evoapps2022_*) is refused before any work: AND-ness and XOR-ness need two.
"""

import argparse
import sys

import jaxgran

jaxgran.configure()  # float64, JAXGRAN_CPU_DEVICES or one CPU device per core: before JAX starts
from jaxgran.search.runs import options, random_search  # noqa: E402


def parser() -> argparse.ArgumentParser:
    """This command line: the options every search script shares (`options.parser`) and the random search's."""
    defaults = random_search.default_config()
    parser = options.parser(__doc__, defaults, ("samples", "chunk"), confirms="the front and the extremes")
    parser.add_argument("--replicas", type=int, default=None,
                        help="runs per driven case (default 4; 1 in gecco2022, the paper's protocol)")
    return parser


def main() -> int:
    return options.main(parser(), random_search.default_config, random_search.run, "random-{preset}")


if __name__ == "__main__":
    sys.exit(main())
