"""Random-search baseline (docs/protocol.md, section 8): uniform random materials, scored in one pass.

    python experiments/run_random_search.py [--samples 5000] [--seed 0] [--preset physical|gecco2022]
                                            [--dtype float64|float32] [--chunk 250] [--replicas R]
                                            [--confirm 16] [--out runs/random-...]

Objectives are replica means (`--replicas`, default 4; 1 in gecco2022, the paper's protocol). Writes
`config.json` (the settings and their `provenance`, as every run folder's), `samples.npz` (genomes,
objectives and their standard errors, chaos flags), `summary.json` (statistics of the replica means
beside the paper's, the chaotic share of each case, and the hypervolume of the samples' front, as
sampled and as confirmed), `front.json` (the non-dominated materials in AND-ness and XOR-ness, each
with its `confirmed` record: `--confirm` fresh replicas, seed + 10000, `jaxgran.search.confirm`) and
`histograms.png` (Fig. 3c).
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
from jaxgran.search import confirm, nsga2, random_search, run_folder  # noqa: E402
from jaxgran.search.hypervolume import hypervolume  # noqa: E402
from jaxgran.search.objectives import Objective  # noqa: E402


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
    parser.add_argument("--confirm", type=int, default=confirm.REPLICAS,
                        help="fresh replicas that re-measure the samples' front (default 16)")
    parser.add_argument("--out", type=pathlib.Path, default=None)
    args = parser.parse_args()
    if args.samples < 1 or args.chunk < 1:
        print("error: --samples and --chunk must be >= 1", file=sys.stderr)
        return 2
    out = args.out or pathlib.Path("runs") / f"random-{args.preset}-{time.strftime('%Y%m%d-%H%M%S')}"
    out.mkdir(parents=True, exist_ok=True)
    scene = jaxgran.preset(args.preset, dtype=args.dtype)
    settings = {k: v for k, v in vars(args).items() if k != "out"}
    (out / run_folder.CONFIG).write_text(json.dumps({**settings, "dtype": scene.dtype,
                                                      run_folder.PROVENANCE: [run_folder.provenance()]}, indent=1))
    start = time.perf_counter()
    try:
        replicas, _ = evaluation.replica_settings(scene, args.replicas)
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    result = random_search.sample(args.samples, args.seed, scene, args.chunk, replicas)
    wall = time.perf_counter() - start
    f = np.where(result["valid"][:, None], np.stack([result["andness"], result["xorness"]], -1), -np.inf)
    on_front = nsga2.first_front(f)
    confirmed = confirm.confirm(result["genomes"][on_front], scene, Objective(), args.confirm,
                                args.seed + confirm.SEED_OFFSET)
    front = [{"sample": int(i), "genome": "".join(map(str, result["genomes"][i])), "andness": float(f[i, 0]),
              "xorness": float(f[i, 1]), "confirmed": c} for i, c in zip(on_front, confirmed)]
    (out / "front.json").write_text(json.dumps(front, indent=1, allow_nan=False))
    np.savez(out / "samples.npz", **result)
    valid = result["valid"]
    summary = {key: random_search.statistics(result[key], valid) for key in ("andness", "xorness", "xorness_w1")}
    summary.update(samples=args.samples, invalid=int((~valid).sum()), preset=args.preset, dtype=scene.dtype,
                   seed=args.seed, replicas=replicas, wall_seconds=wall,
                   chaotic_share=random_search.chaotic_share(result, scene) if replicas > 1 else None,
                   front_hypervolume=hypervolume(f[on_front]),
                   confirmed_front_hypervolume=confirm.hypervolumes(confirmed, np.zeros(len(on_front)), 1,
                                                                   ["andness", "xorness"])[0],
                   confirmation={"replicas": args.confirm, "seed": args.seed + confirm.SEED_OFFSET,
                                 "materials": len(on_front)},
                   paper={"andness": {"min": 0.026, "max": 7.88, "mean": 0.760},
                          "xorness_w1": {"min": 0.21, "max": 60.24, "mean": 1.622}})
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    plot.histograms(result, out / "histograms.png")
    print(json.dumps(summary, indent=1))
    print(f"results in {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
