"""Random-search baseline (docs/protocol.md, section 8): uniform random materials, scored in one pass.

    python experiments/paper/run_random_search.py [--samples 5000] [--seed 0] [--preset physical|gecco2022|fast|gecco2023]
                                            [--dtype float64|float32] [--chunk 250] [--replicas R]
                                            [--confirm 16] [--out runs/random-...]

Objectives are replica means (`--replicas`, default 4; 1 in gecco2022, the paper's protocol). The folder
(`jaxgran.search.runs.random_search`) holds `config.json`, `samples.npz`, `front.json` (the samples' front and
the best and worst of each histogram, each confirmed by `--confirm` fresh replicas, seed + 10000),
`summary.json` (statistics beside the paper's) and `histograms.png` (Fig. 3c). Re-running the same
command on a finished folder prints its summary; other settings are refused. A preset that drives one
frequency (evoapps2022_*) is refused before any work: AND-ness and XOR-ness need two.
"""

import argparse
import pathlib
import sys

import jaxgran

jaxgran.configure()  # float64, JAXGRAN_CPU_DEVICES or one CPU device per core: before JAX starts
from jaxgran.search.runs import random_search, run_folder  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    defaults = random_search.default_config()
    parser.add_argument("--samples", type=int, default=defaults["samples"])
    parser.add_argument("--seed", type=int, default=defaults["seed"])
    parser.add_argument("--preset", default="physical", choices=sorted(jaxgran.PRESETS))
    parser.add_argument("--dtype", default=None, choices=["float64", "float32"],
                        help="float type (default: the preset's, float32 in fast and float64 otherwise)")
    parser.add_argument("--chunk", type=int, default=defaults["chunk"])
    parser.add_argument("--replicas", type=int, default=None,
                        help="runs per driven case (default 4; 1 in gecco2022, the paper's protocol)")
    parser.add_argument("--confirm", type=int, default=defaults["confirm"],
                        help="fresh replicas that re-measure the front and the extremes (default 16)")
    parser.add_argument("--out", type=pathlib.Path, default=None)
    args = parser.parse_args()
    configure = lambda: random_search.default_config(
        samples=args.samples, seed=args.seed, preset=args.preset, dtype=args.dtype, chunk=args.chunk,
        replicas=args.replicas, confirm=args.confirm)
    return run_folder.command(random_search.run, configure, args.out, f"random-{args.preset}")


if __name__ == "__main__":
    sys.exit(main())
