"""What the paper's contact model costs against the physical one, per evaluation, side by side in one process.

    python benchmarks/contact_models.py [--genomes 64] [--repeats 6] [--seed 5]

`jaxgran.gecco2022()` (the authors' Verlet lists, emulated exactly) and `jaxgran.physical()`, float64,
one replica, all devices: the same random genomes evaluated by each, once to compile, then `--repeats`
rounds, the order swapped every round so that a change in the machine's load hits both. Printed: wall
ms per evaluation of each (best round, median in brackets), gecco2022/physical of the best rounds and of
the medians, and how many genomes each retried over a wider table (`Evaluation.retried`).
"""

import argparse
import statistics
import time

import jaxgran

jaxgran.configure()  # float64, JAXGRAN_CPU_DEVICES or one CPU device per core: before JAX starts
import jax  # noqa: E402
import numpy as np  # noqa: E402


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--genomes", type=int, default=64)
    parser.add_argument("--repeats", type=int, default=6)
    parser.add_argument("--seed", type=int, default=5)
    args = parser.parse_args()
    scenes = {"physical": jaxgran.physical(), "gecco2022": jaxgran.gecco2022()}
    genomes = np.random.default_rng(args.seed).integers(0, 2, (args.genomes, 30))
    retried = {name: int(jaxgran.evaluate(genomes, s, replicas=1).retried.sum()) for name, s in scenes.items()}
    walls = {name: [] for name in scenes}
    for r in range(args.repeats):
        for name in (list(scenes) if r % 2 == 0 else list(scenes)[::-1]):
            start = time.perf_counter()
            jaxgran.evaluate(genomes, scenes[name], replicas=1)
            walls[name].append(1e3 * (time.perf_counter() - start) / args.genomes)
    best = {n: min(v) for n, v in walls.items()}
    median = {n: statistics.median(v) for n, v in walls.items()}
    print(f"{args.genomes} genomes (seed {args.seed}), float64, 1 replica, {jax.local_device_count()} devices, "
          f"{args.repeats} alternating rounds: wall ms per evaluation, best (median)")
    for name in scenes:
        print(f"  {name:<10} {best[name]:7.2f} ({median[name]:7.2f})   retried {retried[name]} of {args.genomes}")
    print(f"gecco2022 / physical: {best['gecco2022'] / best['physical']:.3f} (best rounds), "
          f"{median['gecco2022'] / median['physical']:.3f} (medians)")


if __name__ == "__main__":
    main()
