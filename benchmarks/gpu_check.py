"""One short script for a lent accelerator: evaluations per second on it beside its host's CPU, and
whether the two compute the same numbers.

    python benchmarks/gpu_check.py [--sizes 50 500 5000] [--quick]

A child process on the CPU (`JAX_PLATFORMS=cpu`, every core a device) and then, once it has ended,
the default platform of this process (the GPU, when there is one; its calls hold
`evaluation.ACCELERATOR_SCALE` times the CPU's items) each evaluate the same random genomes of the
paper's sheet (physical preset, float64, one replica) at each population size, compiled once and then
timed once, and print evaluations per second. The two never run at once, so neither times the other's
load. Then both evaluate the first 50 genomes with 2 replicas: every
driven case that neither calls chaotic must give the same gains to 1e-10 (relative) on both, and the
script exits with status 1 where one does not. `--quick` shrinks the sizes and the runs for a dry run
on a CPU-only machine (then both sides are CPUs). Written to finish in well under 10 minutes on one
GPU and 16 cores.
"""

import argparse
import json
import os
import subprocess
import sys
import time

import jaxgran

jaxgran.configure()

import jax  # noqa: E402
import numpy as np  # noqa: E402

COMPARED = 50  # genomes whose gains are compared across the platforms


def measure(sizes, quick: bool) -> dict:
    """Evaluations per second at each size, and the 2-replica gains and chaos flags of `COMPARED` genomes."""
    scene = jaxgran.physical(**(dict(steps=2000, record_start=1000) if quick else {}))
    genomes = np.random.default_rng(0).integers(0, 2, (max(sizes + [COMPARED]), scene.n_disks))
    rates = {}
    for size in sizes:
        jaxgran.evaluate(genomes[:size], scene, replicas=1)  # compile this shape
        start = time.perf_counter()
        jaxgran.evaluate(genomes[:size], scene, replicas=1)
        rates[size] = size / (time.perf_counter() - start)
    check = jaxgran.evaluate(genomes[:COMPARED], scene, replicas=2)
    return dict(platform=f"{jax.device_count()} x {jax.devices()[0].device_kind}", rates=rates,
                gains=check.replica_gains[:, 0].tolist(), chaotic=check.chaotic.tolist())


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sizes", type=int, nargs="+", default=[50, 500, 5000])
    parser.add_argument("--quick", action="store_true", help="small sizes and short runs, for a CPU dry run")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)  # the CPU side, JSON out
    args = parser.parse_args()
    sizes = [4, 8] if args.quick else args.sizes
    if args.child:
        print(json.dumps(measure(sizes, args.quick)))
        return 0
    env = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", "JAXGRAN_CPU_DEVICES")}
    command = [sys.executable, __file__, "--child", "--sizes", *map(str, args.sizes)] + (["--quick"] if args.quick else [])
    child = subprocess.run(command, env=env | {"JAX_PLATFORMS": "cpu"}, stdout=subprocess.PIPE, text=True)
    if child.returncode:
        raise SystemExit(f"the CPU side failed (exit {child.returncode})")
    cpu = json.loads(child.stdout.strip().splitlines()[-1])
    here = measure(sizes, args.quick)
    print(f"{time.strftime('%Y-%m-%d %H:%M')}, jax {jax.__version__}: {here['platform']} against {cpu['platform']}")
    print(f"{'genomes':>7}  {'evaluations/s here':>18}  {'on the CPU':>10}  {'ratio':>6}")
    for size in sizes:
        a, b = here["rates"][size], cpu["rates"][str(size)]
        print(f"{size:>7}  {a:>18.1f}  {b:>10.1f}  {a / b:>6.2f}")
    regular = ~(np.array(here["chaotic"]) | np.array(cpu["chaotic"]))
    here_g, cpu_g = np.array(here["gains"])[regular], np.array(cpu["gains"])[regular]
    worst = float(np.max(np.abs(here_g - cpu_g) / np.abs(cpu_g))) if regular.any() else float("nan")
    ok = bool(regular.any()) and worst <= 1e-10
    print(f"regular driven cases of {COMPARED} genomes: {int(regular.sum())} of {regular.size}; largest relative "
          f"difference of their gains {worst:.2e} ({'within' if ok else 'NOT within'} 1e-10)")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
