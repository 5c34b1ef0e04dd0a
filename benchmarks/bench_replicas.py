"""The marginal cost of replicas: one `evaluate` of a population at R = 1, 4 and 8, side by side.

    python benchmarks/bench_replicas.py [--genomes 64] [--repeats 3] [--preset physical]

Each setting is compiled first (one call), then timed `--repeats` times, interleaved, best of; FIRE and the
spectrum are computed once per material whatever R is, the driven runs R times. Prints ms per evaluation
(one material, all its replicas) and the ratio to R = 1, which the chaos-aware protocol wants at most R;
the same in CPU time of the process (all threads), which a machine shared with other jobs disturbs less.
"""

import argparse
import time

import jaxgran

jaxgran.configure()

import jax  # noqa: E402
import numpy as np  # noqa: E402


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--genomes", type=int, default=64)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--preset", default="physical", choices=sorted(jaxgran.PRESETS))
    parser.add_argument("--replicas", type=int, nargs="+", default=[1, 4, 8])
    args = parser.parse_args()
    scene = jaxgran.preset(args.preset)
    genomes = np.random.default_rng(0).integers(0, 2, (args.genomes, scene.n_disks))
    run = lambda r: jaxgran.evaluate(genomes, scene, replicas=r)
    for r in args.replicas:
        run(r)  # compile
    best = {r: np.inf for r in args.replicas}
    cpu = {r: np.inf for r in args.replicas}
    for _ in range(args.repeats):
        for r in args.replicas:
            start, start_cpu = time.perf_counter(), time.process_time()
            run(r)
            best[r] = min(best[r], time.perf_counter() - start)
            cpu[r] = min(cpu[r], time.process_time() - start_cpu)
    print(f"{time.strftime('%Y-%m-%d')}, {jax.device_count()} x {jax.devices()[0].platform}, preset {args.preset}, "
          f"{args.genomes} genomes, best of {args.repeats}")
    print(f"{'R':>3} {'ms/eval':>9} {'x R=1':>7} {'per replica':>12} {'CPU ms/eval':>12} {'x R=1':>7}")
    for r in args.replicas:
        ratio, ratio_cpu = best[r] / best[args.replicas[0]], cpu[r] / cpu[args.replicas[0]]
        print(f"{r:>3} {1e3 * best[r] / args.genomes:9.1f} {ratio:7.2f} {ratio / r:12.2f} "
              f"{1e3 * cpu[r] / args.genomes:12.1f} {ratio_cpu:7.2f}")


if __name__ == "__main__":
    main()
