"""Random-search baseline (docs/protocol.md, section 8): uniform random materials, scored in one pass.

    python experiments/run_random_search.py [--samples 5000] [--seed 0] [--preset physical|gecco2022]
                                            [--dtype float64|float32] [--chunk 250] [--replicas R]
                                            [--out runs/random-...]

Objectives are replica means (`--replicas`, default 4; 1 in gecco2022, the paper's protocol). Writes
`samples.npz` (genomes, objectives and their standard errors, chaos flags), `summary.json` (statistics of
the replica means beside the paper's, and the chaotic share of each case) and `histograms.png` (Fig. 3c).
"""

import argparse
import json
import pathlib
import sys
import time

import jaxgran

jaxgran.configure()  # float64, JAXGRAN_CPU_DEVICES or one CPU device per core: before JAX starts
import numpy as np  # noqa: E402
from jaxgran import evaluation, plot  # noqa: E402
from jaxgran.search import random_search  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--samples", type=int, default=5000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--preset", default="physical", choices=sorted(jaxgran.PRESETS))
    parser.add_argument("--dtype", default=None, choices=["float64", "float32"],
                        help="float type (default: the preset's, float32 in fast and float64 otherwise)")
    parser.add_argument("--chunk", type=int, default=250)
    parser.add_argument("--replicas", type=int, default=None,
                        help="runs per driven case (default 4; 1 in gecco2022, the paper's protocol)")
    parser.add_argument("--out", type=pathlib.Path, default=None)
    args = parser.parse_args()
    if args.samples < 1 or args.chunk < 1:
        print("error: --samples and --chunk must be >= 1", file=sys.stderr)
        return 2
    out = args.out or pathlib.Path("runs") / f"random-{args.preset}-{time.strftime('%Y%m%d-%H%M%S')}"
    out.mkdir(parents=True, exist_ok=True)
    scene = jaxgran.preset(args.preset, dtype=args.dtype)
    start = time.perf_counter()
    try:
        replicas, _ = evaluation.replica_settings(scene, args.replicas)
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    result = random_search.sample(args.samples, args.seed, scene, args.chunk, replicas)
    wall = time.perf_counter() - start
    np.savez(out / "samples.npz", **result)
    valid = result["valid"]
    summary = {key: random_search.statistics(result[key], valid) for key in ("andness", "xorness", "xorness_w1")}
    summary.update(samples=args.samples, invalid=int((~valid).sum()), preset=args.preset, dtype=scene.dtype,
                   seed=args.seed, replicas=replicas, wall_seconds=wall,
                   chaotic_share=random_search.chaotic_share(result, scene) if replicas > 1 else None,
                   paper={"andness": {"min": 0.026, "max": 7.88, "mean": 0.760},
                          "xorness_w1": {"min": 0.21, "max": 60.24, "mean": 1.622}})
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    plot.histograms(result, out / "histograms.png")
    print(json.dumps(summary, indent=1))
    print(f"results in {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
