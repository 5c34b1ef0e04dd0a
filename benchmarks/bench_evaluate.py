"""Speed of `jaxgran.evaluate` against an independent numba implementation and a plain NumPy run, side by
side in one process. One evaluation = FIRE + 6 driven runs of the paper's protocol (one trajectory per
frequency and case, `replicas=1`) + spectrum.

1. jaxgran against numba (`benchmarks/numba_reference.py`: the same physical protocol and shortcuts, FIRE
   over the lattice bonds with its proof, the guarded driven runs with their all-pairs fallback, the
   spectrum; float64), both on every core: jaxgran splits the population over its devices (one per core),
   numba runs one thread per device (`prange` over materials). At each population size both are called
   once to compile and warm up, then timed alternately (`--repeats` rounds, the order swapped every
   round, so that a change in the machine's load hits both). Printed per size: wall ms per evaluation
   (best round; median in brackets), CPU ms per evaluation (all threads of the process, best round), and
   jaxgran/numba; then the marginal wall ms per evaluation between the smallest and the largest size,
   and how many gains the two agree on to 1e-6 (the others are chaotic cases, where any two float64
   implementations differ by percent). With `--default-width`, a third runner in the same rounds:
   jaxgran with its driven runs compiled at XLA's default vector width instead of
   `evaluation.DRIVE_COMPILER_OPTIONS`' 512 bits, its time beside the others' and whether its gains
   equal the wide program's bit for bit.
2. Unless `--numba-only`: a plain all-pairs NumPy run of one driven run (one run at a time, the way the
   authors' simulator runs; its per-evaluation time counts the 6 runs only), and jaxgran for each float
   type, contact model, device count and batch size: microseconds per simulated run-step, ms per
   evaluation, and the ratio to NumPy.

    python benchmarks/bench_evaluate.py --numba-only --sizes 64 256 --repeats 3
    python benchmarks/bench_evaluate.py --numba-only --sizes 128 --repeats 5 --default-width
    python benchmarks/bench_evaluate.py --quick      # also the table: batches of 6 and 300 runs
    python benchmarks/bench_evaluate.py              # also the table: batches of 6, 300 and 1500 runs

Needs numba (`pip install -e ".[bench]"`).
"""

import argparse
import pathlib
import statistics
import sys
import time

import jaxgran

jaxgran.configure()  # float64, JAXGRAN_CPU_DEVICES or one CPU device per core: before JAX starts
import jax  # noqa: E402
import numpy as np  # noqa: E402

try:
    import numba  # noqa: E402

    import numba_reference  # noqa: E402  (this folder)
except ImportError as error:
    raise SystemExit(f"bench_evaluate.py needs numba ({error}): pip install -e '.[bench]'") from None

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "tests"))
from numpy_reference import numpy_driven_run  # noqa: E402


def jax_evaluate(genomes, scene, n_devices):
    return jaxgran.evaluate(genomes, scene, n_devices=n_devices, replicas=1)


def numba_evaluate(genomes, scene, threads):
    return numba_reference.evaluate(genomes, scene, threads=threads)


DEFAULT_WIDTH_DRIVE = jaxgran.evaluation.drive_program({})


def default_width_evaluate(genomes, scene, n_devices):
    """`jax_evaluate` with the driven runs compiled without `evaluation.DRIVE_COMPILER_OPTIONS`."""
    wide, jaxgran.evaluation._drive_batch = jaxgran.evaluation._drive_batch, DEFAULT_WIDTH_DRIVE
    try:
        return jax_evaluate(genomes, scene, n_devices)
    finally:
        jaxgran.evaluation._drive_batch = wide


def timed(fn):
    """`(wall s, CPU s of the process, result)` of one call."""
    wall, cpu = time.perf_counter(), time.process_time()
    out = fn()
    return time.perf_counter() - wall, time.process_time() - cpu, out


def side_by_side(sizes, repeats, n_devices, default_width=False):
    """Table 1: jaxgran and numba (and jaxgran at XLA's default vector width) at each population size,
    timed alternately in this process."""
    scene = jaxgran.physical()
    genomes = np.random.default_rng(1).integers(0, 2, (max(sizes), scene.n_disks))
    print(f"jaxgran against numba (physical preset, float64, {n_devices} JAX devices, {n_devices} numba threads): "
          f"wall ms per evaluation, best of {repeats} alternating rounds (median)")
    head = (f"{'genomes':>7}  {'jaxgran ms/eval':>17}  {'numba ms/eval':>15}  {'jaxgran/numba':>13}  "
            f"{'CPU ms/eval jaxgran, numba':>26}  {'fallback genomes jaxgran, numba':>31}  gains within 1e-6")
    print(head + "\n" + "-" * len(head), flush=True)
    best = {}
    for g in sizes:
        batch = genomes[:g]
        runners = {"jaxgran": lambda batch=batch: jax_evaluate(batch, scene, n_devices),
                   "numba": lambda batch=batch: numba_evaluate(batch, scene, n_devices)}
        if default_width:
            runners["default width"] = lambda batch=batch: default_width_evaluate(batch, scene, n_devices)
        for run in runners.values():
            run()  # compile and warm up at this size
        walls, cpus, outs = {k: [] for k in runners}, {k: [] for k in runners}, {}
        for r in range(repeats):
            for name in (list(runners) if r % 2 == 0 else list(runners)[::-1]):
                wall, cpu, outs[name] = timed(runners[name])
                walls[name].append(wall)
                cpus[name].append(cpu)
        ms = {k: 1e3 * min(v) / g for k, v in walls.items()}
        med = {k: 1e3 * statistics.median(v) / g for k, v in walls.items()}
        cpu = {k: 1e3 * min(v) / g for k, v in cpus.items()}
        best[g] = {k: min(v) for k, v in walls.items()}
        jx, nb = outs["jaxgran"], outs["numba"]
        fallback_nb = int(nb.fallback.any(axis=(1, 2)).sum())
        agree = np.isclose(jx.gains, nb.gains, rtol=1e-6, atol=0)
        print(f"{g:>7}  {ms['jaxgran']:>8.2f} ({med['jaxgran']:>6.2f})  {ms['numba']:>6.2f} ({med['numba']:>6.2f})  "
              f"{ms['jaxgran'] / ms['numba']:>13.2f}  {cpu['jaxgran']:>12.2f}, {cpu['numba']:>11.2f}  "
              f"{int(jx.retried.sum()):>18}, {fallback_nb:>4} of {g:<4}  {agree.mean():>17.0%}", flush=True)
        if default_width:
            same = np.array_equal(outs["default width"].replica_gains, jx.replica_gains)
            print(f"{'':>7}  at XLA's default vector width: {ms['default width']:.2f} "
                  f"({med['default width']:.2f}) ms, CPU {cpu['default width']:.2f}; /numba "
                  f"{ms['default width'] / ms['numba']:.2f} wall, {cpu['default width'] / cpu['numba']:.2f} CPU; "
                  f"jaxgran / it {ms['jaxgran'] / ms['default width']:.2f} wall, "
                  f"{cpu['jaxgran'] / cpu['default width']:.2f} CPU; gains bit for bit: {same}", flush=True)
    if len(sizes) > 1:
        lo, hi = min(sizes), max(sizes)
        marginal = {k: 1e3 * (best[hi][k] - best[lo][k]) / (hi - lo) for k in ("jaxgran", "numba")}
        print(f"marginal ms per evaluation from {lo} to {hi} genomes: jaxgran {marginal['jaxgran']:.2f}, "
              f"numba {marginal['numba']:.2f}, jaxgran/numba {marginal['jaxgran'] / marginal['numba']:.2f}")
    print(f"numba threading layer: {numba.threading_layer()}\n", flush=True)


def numpy_us_per_step(scene, steps=300) -> float:
    genome = np.random.default_rng(0).integers(0, 2, 30)
    r0 = jaxgran.evaluation.relax(genome, scene)[0].position[0]
    amps = np.full(2, scene.amplitude)
    start = time.perf_counter()
    numpy_driven_run(r0, genome, scene, scene.frequencies[0], amps, steps)
    return (time.perf_counter() - start) / steps * 1e6


def jax_seconds(genomes, scene, n_devices, repeats) -> tuple[float, int]:
    jax_evaluate(genomes, scene, n_devices)  # compile
    best, fallback = np.inf, 0
    for _ in range(repeats):
        start = time.perf_counter()
        out = jax_evaluate(genomes, scene, n_devices)
        best = min(best, time.perf_counter() - start)
        fallback = int(out.retried.sum())
    return best, fallback


def jaxgran_table(genome_counts, repeats, all_devices):
    """Table 2: the NumPy baseline and jaxgran over float types, contact models and device counts."""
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
                    seconds, fallback = jax_seconds(genomes, scene, n_devices, repeats)
                    us_step = seconds / (6 * g * scene.steps) * 1e6
                    ms_eval = seconds / g * 1e3
                    print(f"{dtype:<8} {model:<10} {n_devices:>7} {6 * g:>5}  {us_step:>11.3f}  {ms_eval:>8.2f}  "
                          f"{numpy_ms_eval / ms_eval:>8.0f}  {fallback:>5}/{g:<3}", flush=True)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sizes", type=int, nargs="+", default=[64, 256],
                        help="population sizes of the jaxgran-against-numba table")
    parser.add_argument("--numba-only", action="store_true", help="only the jaxgran-against-numba table")
    parser.add_argument("--quick", action="store_true", help="table 2 without the 1500-run batch")
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--default-width", action="store_true",
                        help="table 1 also times jaxgran's driven runs at XLA's default vector width")
    args = parser.parse_args()
    all_devices = len(jax.devices())
    print(f"devices: {all_devices} x {jax.devices()[0].device_kind}; jax {jax.__version__}; "
          f"numba {numba.__version__}")
    side_by_side(sorted(set(args.sizes)), args.repeats, all_devices, args.default_width)
    if not args.numba_only:
        jaxgran_table((1, 50) if args.quick else (1, 50, 250), args.repeats, all_devices)


if __name__ == "__main__":
    main()
