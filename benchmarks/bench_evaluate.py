"""Speed of `jaxgran.evaluate` against a plain NumPy run, side by side in one process.

Prints, for each float type, contact model, device count and batch size (runs = 6 per genome):
microseconds per simulated run-step and milliseconds per genome evaluation (FIRE + 6 driven runs +
spectrum), and the ratio to a plain all-pairs NumPy implementation of the same driven run (one run at
a time, the way the authors' simulator runs; its per-evaluation time counts the 6 runs only).

    python benchmarks/bench_evaluate.py            # batches of 6, 300 and 1500 runs
    python benchmarks/bench_evaluate.py --quick    # batches of 6 and 300 runs
"""

import argparse
import pathlib
import sys
import time

import jaxgran  # first: every core becomes a JAX device
import jax
import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "tests"))
from numpy_reference import numpy_driven_run  # noqa: E402


def numpy_us_per_step(scene, steps=300) -> float:
    genome = np.random.default_rng(0).integers(0, 2, 30)
    r0 = jaxgran.evaluation.relax(genome, scene)[0].position[0]
    amps = np.full(2, scene.amplitude)
    start = time.perf_counter()
    numpy_driven_run(r0, genome, scene, scene.frequencies[0], amps, steps)
    return (time.perf_counter() - start) / steps * 1e6


def jax_seconds(genomes, scene, n_devices, repeats) -> tuple[float, int]:
    jaxgran.evaluate(genomes, scene, n_devices=n_devices)  # compile
    best, fallback = np.inf, 0
    for _ in range(repeats):
        start = time.perf_counter()
        out = jaxgran.evaluate(genomes, scene, n_devices=n_devices)
        best = min(best, time.perf_counter() - start)
        fallback = int(out.exact_fallback.sum())
    return best, fallback


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="skip the 1500-run batch")
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()
    genome_counts = (1, 50) if args.quick else (1, 50, 250)
    all_devices = len(jax.devices())
    print(f"devices: {all_devices} x {jax.devices()[0].device_kind}; jax {jax.__version__}")
    base = jaxgran.physical()
    numpy_us = numpy_us_per_step(base)
    numpy_ms_eval = numpy_us * 6 * base.steps / 1e3
    print(f"NumPy baseline (all pairs, one run at a time, float64): {numpy_us:.1f} us/step, "
          f"{numpy_ms_eval:.0f} ms per evaluation (6 runs)\n")
    head = (f"{'dtype':<8} {'contacts':<10} {'devices':>7} {'runs':>5}  {'us/run-step':>11}  "
            f"{'ms/eval':>8}  {'x NumPy':>8}  {'fallback':>8}")
    print(head + "\n" + "-" * len(head), flush=True)
    rng = np.random.default_rng(1)
    for dtype in ("float64", "float32"):
        for model in ("physical", "gecco2022"):
            scene = jaxgran.preset(model, dtype=dtype)
            for n_devices in sorted({1, all_devices}):
                for g in genome_counts:
                    genomes = rng.integers(0, 2, (g, 30))
                    seconds, fallback = jax_seconds(genomes, scene, n_devices, args.repeats)
                    us_step = seconds / (6 * g * scene.steps) * 1e6
                    ms_eval = seconds / g * 1e3
                    print(f"{dtype:<8} {model:<10} {n_devices:>7} {6 * g:>5}  {us_step:>11.3f}  {ms_eval:>8.2f}  "
                          f"{numpy_ms_eval / ms_eval:>8.0f}  {fallback:>5}/{g:<3}", flush=True)


if __name__ == "__main__":
    main()
