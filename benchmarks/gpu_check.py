"""One short script for an accelerator: the evaluation table, replicas, and the 20x24 sheet.

    python benchmarks/gpu_check.py [--sizes 64 256 1024] [--replicas 1 4 8] [--sheet 20x24] [--quick]

Written to finish in under 5 minutes on one GPU (each row compiles once, then is timed once); `--quick`
shrinks every size for a CPU dry run. Prints the platform, then ms per evaluation (FIRE, the driven runs
of every replica, the spectrum) for each population size and replica count, float64 and float32, and the
marginal cost per genome of the large sheet against the paper's 5x6. No GPU timing exists until this is
run on one (docs/performance.md).
"""

import argparse
import time

import jaxgran

jaxgran.configure()

import jax  # noqa: E402
import numpy as np  # noqa: E402

from jaxgran.scene import sheet  # noqa: E402


def timed(genomes, scene, replicas) -> float:
    jaxgran.evaluate(genomes, scene, replicas=replicas)  # compile this shape
    start = time.perf_counter()
    jaxgran.evaluate(genomes, scene, replicas=replicas)
    return time.perf_counter() - start


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sizes", type=int, nargs="+", default=[64, 256, 1024])
    parser.add_argument("--replicas", type=int, nargs="+", default=[1, 4, 8])
    parser.add_argument("--sheet", default="20x24")
    parser.add_argument("--quick", action="store_true", help="tiny sizes and short runs, for a CPU dry run")
    args = parser.parse_args()
    short = dict(steps=2000, record_start=1000) if args.quick else {}
    sizes = [4] if args.quick else args.sizes
    print(f"{time.strftime('%Y-%m-%d %H:%M')}: {jax.device_count()} x {jax.devices()[0].device_kind}, jax {jax.__version__}")
    print(f"{'dtype':<8} {'genomes':>7} {'R':>3} {'ms/eval':>9}")
    rng = np.random.default_rng(0)
    for dtype in ("float64", "float32"):
        scene = jaxgran.physical(dtype=dtype, **short)
        for size in sizes:
            genomes = rng.integers(0, 2, (size, scene.n_disks))
            for r in args.replicas:
                print(f"{dtype:<8} {size:>7} {r:>3} {1e3 * timed(genomes, scene, r) / size:9.2f}", flush=True)
    rows, cols = (int(x) for x in args.sheet.lower().split("x"))
    big, small = sheet(rows, cols, **short), jaxgran.physical(**short)
    n = 2 if args.quick else 8
    t_big = timed(rng.integers(0, 2, (n, big.n_disks)), big, 1) / n
    t_small = timed(rng.integers(0, 2, (n, small.n_disks)), small, 1) / n
    print(f"sheet {rows}x{cols}: {1e3 * t_big:.1f} ms/genome against {1e3 * t_small:.1f} for 5x6 "
          f"({t_big / t_small:.1f}x for {big.n_disks / small.n_disks:.0f}x the disks), {n} genomes, R = 1")


if __name__ == "__main__":
    main()
