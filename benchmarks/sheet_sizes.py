"""Cost per genome and peak memory against the sheet's size: FIRE alone and the whole evaluation.

    python benchmarks/sheet_sizes.py [--sizes 6x5 12x10 24x20 36x30] [--genomes 32] [--rule per_disk]

Each size (ROWSxCOLS, `jaxgran.scene.sheet`: the physical preset, ports by the paper's rule; 6x5 is the
paper's sheet) runs in a fresh process of its own, so that its peak resident memory is its own: one
`evaluate` of `--genomes` random genomes (float64, 1 replica, all devices) to compile, then FIRE alone
(`evaluation.relax`) and the whole `evaluate` timed once each. Printed per size: the disks, FIRE's
seconds per genome (`evaluation.relax`: FIRE, then the spectrum of each relaxed state's dynamical
matrix as `Scene.spectrum="auto"` asks: the eigendecomposition below `spectra.BANDED_FROM` degrees of
freedom, the minimum check alone from there) and of them the spectrum's alone (LAPACK on the host),
beside it, on the same matrices, the minimum check (`spectra.is_minimum`), the eigendecomposition
(banded from `spectra.BANDED_FROM`) and the dense one (cubic in the disks), how many genomes converged
(and their steps), the whole evaluation's seconds per genome and its ratio to the first size's, the
genomes retried over a wider table, and the process's peak resident memory. The default 32 genomes fill
the paper's sheet's per-device calls (64 runs on each of 2 devices: 4 genomes would be padded to 5x
their runs and cost 4x more per genome). `--rule` is `Scene.fire_tolerance_rule` ("sum": the authors'
tolerance for the whole sheet at any size).
"""

import argparse
import json
import resource
import subprocess
import sys
import time


def measure(rows: int, cols: int, genomes: int, rule: str) -> dict:
    import jaxgran

    jaxgran.configure()
    import jax
    import numpy as np

    from jaxgran import evaluation, materials, spectra
    from jaxgran.scene import sheet

    scene = sheet(rows, cols, fire_tolerance_rule=rule)
    population = np.random.default_rng(0).integers(0, 2, (genomes, scene.n_disks))
    jaxgran.evaluate(population, scene, replicas=1)  # compiles FIRE and the driven runs at this size
    start = time.perf_counter()
    relaxed, _ = evaluation.relax(population, scene)
    fire = time.perf_counter() - start
    start = time.perf_counter()
    out = jaxgran.evaluate(population, scene, replicas=1)
    whole = time.perf_counter() - start
    m = materials.validate(population, scene)  # the spectrum alone: relax's eigendecomposition of its matrices
    s, mass = materials.fractions(m, scene).astype(scene.dtype), m.mass.astype(scene.dtype)
    matrices = np.asarray(evaluation._relax_batch(s, mass, scene, len(jax.devices()))[1])
    timed = {}
    for name, run in (("spectrum_s", lambda: spectra.spectrum(matrices, scene)),  # what relax ran
                      ("minimum_s", lambda: spectra.is_minimum(matrices)),  # side by side: the check alone,
                      ("banded_spectrum_s", lambda: spectra.eigenfrequencies(matrices)),  # every eigenvalue,
                      ("dense_spectrum_s", lambda: spectra.eigenfrequencies(matrices, banded_from=None))):  # dense
        start = time.perf_counter()
        run()
        timed[name] = (time.perf_counter() - start) / genomes
    return {"size": f"{rows}x{cols}", "disks": scene.n_disks, "fire_s": fire / genomes,
            "converged": int(np.asarray(relaxed.converged).sum()), "steps": np.asarray(relaxed.steps).tolist(),
            "evaluate_s": whole / genomes, **timed, "retried": int(out.retried.sum()),
            "valid": int(out.valid.sum()),
            "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sizes", nargs="+", default=["6x5", "12x10", "24x20", "36x30"])
    parser.add_argument("--genomes", type=int, default=32)
    parser.add_argument("--rule", default="per_disk", choices=["per_disk", "sum"])
    parser.add_argument("--one", help=argparse.SUPPRESS)  # a size measured in this process (the child)
    args = parser.parse_args()
    if args.one:
        rows, cols = map(int, args.one.split("x"))
        print(json.dumps(measure(rows, cols, args.genomes, args.rule)))
        return
    print(f"physical, float64, 1 replica, {args.genomes} genomes per size, FIRE tolerance rule {args.rule!r}\n\n"
          "| sheet | disks | FIRE s/genome | of which the spectrum (minimum check, banded, dense) | converged (steps) | "
          "evaluate s/genome | x the first | retried | peak memory |\n|---|---|---|---|---|---|---|---|---|", flush=True)
    first = None
    for size in args.sizes:
        child = subprocess.run([sys.executable, __file__, "--one", size, "--genomes", str(args.genomes),
                                "--rule", args.rule], capture_output=True, text=True)
        if child.returncode != 0:
            print(f"| {size} | failed: {child.stderr.strip().splitlines()[-1]} |", flush=True)
            continue
        r = json.loads(child.stdout.strip().splitlines()[-1])
        first = first or r["evaluate_s"]
        print(f"| {r['size']} | {r['disks']} | {r['fire_s']:.3f} | {r['spectrum_s']:.4f} ({r['minimum_s']:.4f}, "
              f"{r['banded_spectrum_s']:.4f}, {r['dense_spectrum_s']:.4f}) | "
              f"{r['converged']} of {args.genomes} "
              f"({min(r['steps'])}-{max(r['steps'])}) | {r['evaluate_s']:.3f} | {r['evaluate_s'] / first:.1f} | "
              f"{r['retried']} | {r['peak_mb']:.0f} MB |", flush=True)


if __name__ == "__main__":
    main()
