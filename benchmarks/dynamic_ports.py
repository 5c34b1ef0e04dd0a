"""What evolved ports cost: the paper's driven runs with the ports as a constant mask (`ports=None`)
against the same ports given per run (`physics.drive`'s one-hot masks, what `evaluate` passes), on one
batch, one device, side by side in one process; also checks the two are bit-identical.

    JAXGRAN_CPU_DEVICES=1 python benchmarks/dynamic_ports.py [--genomes 64] [--repeats 3]
"""

import argparse
import time

import numpy as np

import jaxgran

jaxgran.configure()
import jax  # noqa: E402

from jaxgran import evaluation, measurement, physics  # noqa: E402


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--genomes", type=int, default=64)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    scene = jaxgran.physical()
    genomes = np.random.default_rng(0).integers(0, 2, (args.genomes, scene.n_disks))
    relaxed, _ = evaluation.relax(genomes, scene)
    plan = measurement.drive_plan(scene)
    t = len(plan.w)
    tile = lambda a: np.tile(a, (args.genomes, 1))
    items = physics.batch_last((np.repeat(relaxed.position, t, 0), np.repeat(genomes, t, 0).astype(float),
                                tile(plan.w), tile(plan.amplitudes), tile(plan.bin0)))
    ports = physics.batch_last(np.tile(np.array(scene.input_disks, np.int32), (args.genomes * t, 1)))
    run = physics.drive_fn(scene)
    constant = jax.jit(lambda r, s, w, a, b: run(r, physics.stiffness(s, scene), w, a, b).bins)
    per_run = jax.jit(lambda r, s, w, a, b, p: run(r, physics.stiffness(s, scene), w, a, b, ports=p).bins)
    calls = {"constant mask": lambda: constant(*items), "ports per run": lambda: per_run(*items, ports)}
    outs = {name: np.asarray(f().block_until_ready()) for name, f in calls.items()}
    print("bit-identical:", np.array_equal(*outs.values()))
    best = {name: np.inf for name in calls}
    for _ in range(args.repeats):  # alternated, so that both see the same machine
        for name, f in calls.items():
            start = time.perf_counter()
            f().block_until_ready()
            best[name] = min(best[name], time.perf_counter() - start)
    for name, seconds in best.items():
        print(f"{name}: {1e3 * seconds / (args.genomes * t):.2f} ms per run (best of {args.repeats})")
    print(f"ratio (ports per run / constant): {best['ports per run'] / best['constant mask']:.3f}")


if __name__ == "__main__":
    main()
