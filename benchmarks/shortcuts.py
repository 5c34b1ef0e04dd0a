"""What each "model only what the scene requires" shortcut saves, measured on one batch.

    python benchmarks/shortcuts.py [--genomes 50]

1. Case 00 not simulated (it drives nothing; its output is 0, `tests/test_multifunction.py`): the 6
   driven runs of an evaluation against 8 with the two 00 runs.
2. The guarded lattice-bond contact search against all pairs (`candidate_shells=None`), physical and
   gecco2022 (same numbers: `tests/test_evaluate.py`).
3. FIRE over the lattice bonds with a proof from the largest moves, against all pairs.
4. Two DFT bins accumulated in the scan against the stored output trajectory and an FFT afterwards
   (same numbers: `tests/test_multifunction.py::test_traces_match_the_outputs`): time and memory.
The input's DFT value is computed once from the prescribed signal (`measurement.input_magnitude`, checked
against the reference values of docs/protocol.md in `tests/test_calibration.py`), so no input is ever recorded.
"""

import argparse
import time

import numpy as np

import jaxgran

jaxgran.configure()  # float64, JAXGRAN_CPU_DEVICES or one CPU device per core: before JAX starts
import jax  # noqa: E402
from jaxgran import evaluation, materials, measurement, physics  # noqa: E402


def best_of(fn, repeats=2):
    fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--genomes", type=int, default=50)
    args = parser.parse_args()
    scene = jaxgran.physical()
    genomes = materials.validate(np.random.default_rng(0).integers(0, 2, (args.genomes, scene.n_disks)), scene)
    relaxed, _ = evaluation.relax(genomes, scene)
    plan = measurement.drive_plan(scene)
    w, amps, bin0, _ = plan
    drive = lambda p, sc=scene: evaluation.drive(genomes, relaxed.position, p, sc)
    six = best_of(lambda: drive(plan))
    eight = best_of(lambda: drive(measurement.drive_plan(scene, cases=measurement.CASES)))
    print(f"1. case 00 skipped: 6 runs {1e3 * six / args.genomes:.1f} ms/genome, 8 runs "
          f"{1e3 * eight / args.genomes:.1f} ms/genome: saves {100 * (1 - six / eight):.0f}%")
    for name in ("physical", "gecco2022"):
        sc = jaxgran.preset(name)
        r, _ = evaluation.relax(genomes, sc)
        m = materials.validate(genomes, sc)
        guarded = best_of(lambda: evaluation.drive(m, r.position, plan, sc))
        exact = best_of(lambda: evaluation.drive(m, r.position, plan, sc.replace(candidate_shells=None)))
        fire = best_of(lambda: evaluation.relax(genomes, sc))
        fire_all = best_of(lambda: evaluation.relax(genomes, sc.replace(candidate_shells=None)))
        print(f"3. {name} FIRE (+ spectrum): lattice bonds {1e3 * fire / args.genomes:.1f} ms/genome, all pairs "
              f"{1e3 * fire_all / args.genomes:.1f} ms/genome: {fire_all / fire:.1f}x faster")
        print(f"2. {name}: lattice bonds + check {1e3 * guarded / args.genomes:.1f} ms/genome, all pairs "
              f"{1e3 * exact / args.genomes:.1f} ms/genome: {exact / guarded:.1f}x faster")
    runs = 6 * args.genomes
    r0 = np.repeat(relaxed.position.transpose(1, 2, 0), 6, axis=-1)
    k = physics.stiffness(np.repeat(genomes.bits.T, 6, axis=-1).astype(float), scene.replace(candidate_shells=None))
    wt, at, bt = (np.tile(x.T, (1, args.genomes)) for x in (w, amps, bin0))
    online = jax.jit(lambda r, k: physics.drive_fn(scene.replace(candidate_shells=None))(r, k, wt, at, bt).bins)
    stored = jax.jit(lambda r, k: jax.numpy.fft.rfft(
        physics.drive_fn(scene.replace(candidate_shells=None), record=True)(r, k, wt, at, bt).record, axis=0))
    t_online = best_of(lambda: online(r0, k).block_until_ready(), 1)
    t_stored = best_of(lambda: stored(r0, k).block_until_ready(), 1)
    memory = scene.window * runs * 8 / 2**20
    print(f"4. online DFT bins {1e3 * t_online / args.genomes:.1f} ms/genome, stored trajectory + FFT "
          f"{1e3 * t_stored / args.genomes:.1f} ms/genome (one device, all pairs); the stored record would hold "
          f"{memory:.1f} MiB for {runs} runs ({scene.window} samples each), the bins {4 * runs * 8 / 2**10:.1f} KiB")


if __name__ == "__main__":
    main()
