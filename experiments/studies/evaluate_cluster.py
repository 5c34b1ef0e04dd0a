"""Random genomes evaluated by several processes (hosts) at once, through `jaxgran.cluster`.

    python experiments/studies/evaluate_cluster.py --coordinator HOST:PORT --processes N --process-id I
                                           [--samples 64] [--seed 0] [--preset physical]
                                           [--set FIELD=VALUE ...] [--out file.npz]

Run it once per process, with the same arguments except --process-id (0 .. N-1); HOST:PORT is where
process 0 listens. Every process draws the same `--samples` genomes from `--seed`, evaluates its share
on its local devices (`JAXGRAN_CPU_DEVICES` sets how many on CPU) and receives all results; process 0
writes genomes, andness, xorness, gains and valid to --out (NPZ) and prints a one-line summary.
"""

import argparse
import pathlib
import sys
import time

import jaxgran

jaxgran.configure()  # float64, JAXGRAN_CPU_DEVICES or one CPU device per core: before JAX starts
import jax  # noqa: E402
import numpy as np  # noqa: E402

from jaxgran import cluster  # noqa: E402
from jaxgran.cli import parse_assignments  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--coordinator", required=True, metavar="HOST:PORT")
    parser.add_argument("--processes", type=int, required=True)
    parser.add_argument("--process-id", type=int, required=True)
    parser.add_argument("--samples", type=int, default=64)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--preset", default="physical", choices=sorted(jaxgran.PRESETS))
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                        help="change a Scene field, as in `python -m jaxgran evaluate`")
    parser.add_argument("--out", type=pathlib.Path, default=None, help="NPZ written by process 0")
    args = parser.parse_args()
    try:
        if args.samples < 1:
            raise ValueError(f"--samples must be >= 1, got {args.samples}")
        scene = jaxgran.preset(args.preset)
        scene = scene.replace(**parse_assignments(scene, args.set))
        cluster.initialize(args.coordinator, args.processes, args.process_id)
        genomes = np.random.default_rng(args.seed).integers(0, 2, (args.samples, scene.n_disks))
        start = time.perf_counter()
        result = cluster.evaluate(genomes, scene)
        seconds = time.perf_counter() - start
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    if jax.process_index() == 0:
        if args.out is not None:
            args.out.parent.mkdir(parents=True, exist_ok=True)
            np.savez(args.out, genomes=result.genomes, andness=result.andness, xorness=result.xorness,
                     gains=result.gains, valid=result.valid)
        print(f"{args.samples} genomes on {jax.process_count()} processes x {jax.local_device_count()} "
              f"devices in {seconds:.1f} s: {int(result.valid.sum())} valid, "
              f"best andness {np.nanmax(result.andness):.4g}, best xorness {np.nanmax(result.xorness):.4g}"
              + (f"; results in {args.out}" if args.out is not None else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
