"""Cost per evaluation against lattice size, batch size and device count (physical model, float64).

    python benchmarks/scaling.py [--sizes 6x5 12x10 24x20] [--batches 1 8 64 500] [--repeats 1]

Lattices larger than the paper's use `jaxgran.scene.sheet` (ports placed by the paper's rule). Each row
times one `evaluate` call (one replica; fixed per-device chunks, `evaluation.RUN_CHUNK`) after a compile of the same shape; "runs" = genomes x 6
driven runs; the curve is how the cost grows with batch and sheet size. Prints a
markdown table and writes `scaling.png` to --out.
"""

import argparse
import pathlib
import time

import numpy as np

import jaxgran

jaxgran.configure()  # float64, JAXGRAN_CPU_DEVICES or one CPU device per core: before JAX starts
import jax  # noqa: E402
from jaxgran.scene import sheet  # noqa: E402
from jaxgran.search.runs import run_folder  # noqa: E402


def timed(genomes, scene, devices, repeats):
    jaxgran.evaluate(genomes, scene, n_devices=devices, replicas=1)  # compile this shape
    best = np.inf
    for _ in range(repeats):
        start = time.perf_counter()
        out = jaxgran.evaluate(genomes, scene, n_devices=devices, replicas=1)
        best = min(best, time.perf_counter() - start)
    return best, out


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sizes", nargs="+", default=["6x5", "12x10", "24x20"])
    parser.add_argument("--batches", nargs="+", type=int, default=[1, 8, 64, 500])
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("runs/scaling"))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(0)
    rows = []
    print("| lattice | disks | genomes | runs | devices | ms / evaluation | fallback |")
    print("|---|---|---|---|---|---|---|")
    for size in args.sizes:
        cols, nrows = map(int, size.split("x"))
        scene = sheet(nrows, cols)
        batches = args.batches if size == args.sizes[0] else [b for b in args.batches if b <= 8]
        for batch in batches:
            for devices in sorted({1, len(jax.devices())}):
                genomes = rng.integers(0, 2, (batch, scene.n_disks))
                seconds, out = timed(genomes, scene, devices, args.repeats)
                rows.append((size, scene.n_disks, batch, devices, 1e3 * seconds / batch))
                print(f"| {size} | {scene.n_disks} | {batch} | {6 * batch} | {devices} | {1e3 * seconds / batch:.1f} "
                      f"| {out.retried.sum()}/{batch} |", flush=True)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4), constrained_layout=True)
    for size in args.sizes:
        for devices in sorted({1, len(jax.devices())}):
            pts = [(b, ms) for s, _, b, d, ms in rows if s == size and d == devices]
            ax.plot(*zip(*pts), "o-", label=f"{size}, {devices} device(s)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("genomes per call (x 6 driven runs)")
    ax.set_ylabel("ms per evaluation")
    ax.legend(fontsize=8)
    run_folder.write_atomic(args.out / "scaling.png", lambda f: fig.savefig(f, dpi=120, format="png"))


if __name__ == "__main__":
    main()
