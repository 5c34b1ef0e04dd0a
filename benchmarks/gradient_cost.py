"""What one gradient costs, in forward evaluations (float64, physical model, the paper's protocol).

    python benchmarks/gradient_cost.py [--materials 32] [--genomes 64] [--steps 10000] [--repeats 2]
                                       [--adjoints pairs autodiff] [--remat 100]

Side by side in one process: the value and gradient of the relaxed objectives
(`gradient.scalarised_grad_fn`: FIRE with its implicit gradient, then the 6 driven runs of `steps` steps
and their adjoint, each of `--adjoints`: `jaxgran.adjoint`'s, or autodiff through groups of `--remat`
steps) for a batch of `--materials` interior materials (`s ~ U[0.2, 0.8]`), against
`jaxgran.evaluate` of `--genomes` random binary genomes with one replica (the paper's protocol: FIRE and
the same 6 runs). Each is compiled first, then timed: the best of `--repeats` rounds, each round timing every call in turn. Prints, per material:
the gradient's time, the forward evaluation's, their ratio (the gradient's cost in forward evaluations),
the gradient path's own forward pass (`gradient.objectives`, the same runs without a tape), and the
memory of the gradient's compiled program per material (XLA's memory analysis: its temporaries,
arguments and outputs, over the batch).
"""

import argparse
import time

import numpy as np

import jaxgran

jaxgran.configure()  # float64, JAXGRAN_CPU_DEVICES or one CPU device per core: before JAX starts
import jax  # noqa: E402

from jaxgran.search.algorithms import gradient  # noqa: E402


def best_times(fns: dict, repeats: int) -> dict:
    """The shortest of `repeats` wall times of each of `fns` (name -> a compiled call), in seconds, the
    calls taken in turn in each round, so that a load that comes and goes weighs on all of them alike."""
    times = {name: [] for name in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            start = time.perf_counter()
            jax.block_until_ready(fn())
            times[name].append(time.perf_counter() - start)
    return {name: min(t) for name, t in times.items()}


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--materials", type=int, default=32, help="materials in the gradient's batch")
    parser.add_argument("--genomes", type=int, default=64, help="genomes in the forward evaluation")
    parser.add_argument("--steps", type=int, default=10000, help="steps per driven run (record from steps/2)")
    parser.add_argument("--adjoints", nargs="+", choices=gradient.ADJOINTS, default=list(gradient.ADJOINTS))
    parser.add_argument("--remat", type=int, default=100, help="steps per rematerialised group (autodiff)")
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    scene = jaxgran.physical(steps=args.steps, record_start=args.steps // 2)
    rng = np.random.default_rng(args.seed)
    s = rng.uniform(0.2, 0.8, (args.materials, scene.n_disks))
    weights = np.full((args.materials, 2), 0.5)
    genomes = rng.integers(0, 2, (args.genomes, scene.n_disks))

    grad_fns = {a: gradient.scalarised_grad_fn(scene, remat=args.remat, adjoint=a) for a in args.adjoints}
    calls = {"evaluate": lambda: jaxgran.evaluate(genomes, scene, replicas=1).andness,
             "forward": lambda: gradient.objectives(s, scene).value}
    calls.update({a: (lambda fn=fn: fn(s, weights)) for a, fn in grad_fns.items()})
    for fn in calls.values():
        fn()  # compile
    best = best_times(calls, args.repeats)
    t_eval, t_forward = best["evaluate"] / args.genomes, best["forward"] / args.materials
    print("| steps | adjoint | gradient ms / material | evaluate ms / genome | ratio (forward evaluations) | "
          "gradient path's forward ms / material | gradient memory MiB / material |")
    print("|---|---|---|---|---|---|---|")
    for a, fn in grad_fns.items():
        t_grad = best[a] / args.materials
        m = fn.lower(s, weights).compile().memory_analysis()  # the program just timed, compiled again
        mib = (m.temp_size_in_bytes + m.argument_size_in_bytes + m.output_size_in_bytes) / args.materials / 2 ** 20
        name = a if a == "pairs" else f"{a} (remat {args.remat})"
        print(f"| {args.steps} | {name} | {1e3 * t_grad:.1f} | {1e3 * t_eval:.1f} | {t_grad / t_eval:.2f} | "
              f"{1e3 * t_forward:.1f} | {mib:.1f} |", flush=True)
    print(f"<!-- {args.materials} materials against {args.genomes} genomes (one replica), "
          f"{jax.local_device_count()} devices, best of {args.repeats} -->")


if __name__ == "__main__":
    main()
