"""Where an evaluation's time goes, phase by phase, beside the hardware limit of each phase.

    python benchmarks/phases.py [--genomes 64] [--repeats 2] [--preset physical]

1. One `evaluate` call (`replicas=1`) taken apart into the calls it makes, each timed on its own after a
   compile of the same shape (best of `--repeats`, wall and CPU ms per evaluation, all devices):
   FIRE with the dynamical matrices (`evaluation._relax_batch`), the eigenvalues (`spectra.eigenfrequencies`),
   the driven runs over the lattice bonds, the retries of the unproven runs over each wider table
   (`evaluation.wider_tables`), and the whole `evaluate`; "host" is the whole less the phases (Python,
   transfers, padding, gains and statistics).
2. A micro-benchmark of this CPU through XLA: ns per element of an elementwise multiply-add chain, a
   square root and a division over `[78, 2, 64]` float64 arrays in a `lax.scan` (one device), the
   throughput the driven step's fusions can reach.
3. The limit of a driven run-step: its square roots and divisions at the measured rates (per pair: one
   square root and one division; the rest of its ~25 flops per pair and ~10 per disk at the multiply-add
   rate), against the measured ns per run-step.
"""

import argparse
import time

import jaxgran

jaxgran.configure()
import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from jaxgran import evaluation as ev  # noqa: E402
from jaxgran import measurement, physics, spectra  # noqa: E402


def best(fn, repeats):
    """`(wall s, CPU s, output)`: the best of `repeats` calls, after one to compile."""
    out = fn()
    wall, cpu = [], []
    for _ in range(repeats):
        w, c = time.perf_counter(), time.process_time()
        out = fn()
        wall.append(time.perf_counter() - w)
        cpu.append(time.process_time() - c)
    return min(wall), min(cpu), out


def phases(scene, genomes, repeats):
    n_dev = jax.local_device_count()
    bits = genomes.astype(scene.dtype)
    g = len(genomes)
    rows = []
    w, c, (relaxed, matrices) = best(lambda: ev._blocks(lambda s: ev._relax_batch(s, scene, n_dev), [bits],
                                                         ev.per_device(ev.RELAX_CHUNK, scene), n_dev), repeats)
    rows.append(("FIRE + dynamical matrices", w, c, f"{int(relaxed.unproven.sum())} of {g} re-relaxed"))
    w, c, _ = best(lambda: np.asarray(spectra.eigenfrequencies(matrices)), repeats)
    rows.append(("eigenvalues (eigvalsh)", w, c, ""))
    plan = measurement.drive_plan(scene)
    t = len(plan.w)
    start = np.repeat(np.asarray(relaxed.position, np.float64)[:, None], t, axis=1).reshape(g * t, -1, 2)
    per_run = lambda a: np.broadcast_to(a, (g,) + a.shape).reshape((g * t,) + a.shape[1:])
    items = [np.repeat(bits, t, axis=0), start, per_run(plan.w), per_run(plan.amplitudes), per_run(plan.bin0)]
    call = lambda sc: (lambda *a: ev._drive_batch(*a, sc, n_dev))
    w, c, out = best(lambda: ev._blocks(call(scene), items, ev.per_device(ev.RUN_CHUNK, scene), n_dev), repeats)
    drive_cpu = c
    rows.append((f"driven runs ({g * t}), lattice bonds", w, c, f"{int(out[1].sum())} unproven"))
    pending = out[1]
    for wider, chunk in zip(ev.wider_tables(scene), ev.RETRY_RUN_CHUNKS):
        (ri,) = np.nonzero(pending)
        if not len(ri):
            break
        w, c, retry = best(lambda: ev._blocks(call(wider), [a[ri] for a in items], ev.per_device(chunk, scene), n_dev), repeats)
        name = "all pairs" if wider.candidate_shells is None else f"{wider.candidate_shells} shells"
        rows.append((f"retry over {name} ({len(ri)} runs)", w, c, f"{int(retry[1].sum())} still unproven"))
        pending = np.zeros_like(pending)
        pending[ri] = retry[1]
    w, c, _ = best(lambda: jaxgran.evaluate(genomes, scene, replicas=1), repeats)
    parts_w, parts_c = sum(r[1] for r in rows), sum(r[2] for r in rows)
    rows.append(("host (whole less the phases)", w - parts_w, c - parts_c, ""))
    rows.append(("whole evaluate", w, c, ""))
    print(f"{scene.contact_model} preset, {scene.dtype}, {g} genomes, {n_dev} devices: ms per evaluation "
          f"(best of {repeats})\n\n| phase | wall | CPU | note |\n|---|---|---|---|")
    for name, w, c, note in rows:
        print(f"| {name} | {1e3 * w / g:.2f} | {1e3 * c / g:.2f} | {note} |")
    return 1e9 * drive_cpu / (g * t * scene.steps)


def micro(repeats):
    """ns per element of XLA elementwise loops on one device: `{name: ns}`."""
    x0 = jnp.asarray(np.random.default_rng(0).random((78, 2, 64)))
    ops = {"multiply-add (x8 chain)": (lambda x: ((((((((x * 0.9 + 0.1) * x + 0.2) * x + 0.3) * x + 0.1) * x
                                                       + 0.2) * x + 0.3) * x + 0.1) * 0.5), 8),
           "square root": (lambda x: jnp.sqrt(x * x + 0.5), 1),
           "division": (lambda x: 0.5 / (x + 1.0), 1)}
    ns = {}
    device = jax.local_devices()[0]
    for name, (op, count) in ops.items():
        fn = jax.jit(lambda x: jax.lax.scan(lambda c, _: (op(c), None), x, None, length=2000)[0], device=device)
        w, _, _ = best(lambda: jax.block_until_ready(fn(x0)), repeats)
        ns[name] = 1e9 * w / (2000 * x0.size * count)
    return ns


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--genomes", type=int, default=64)
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--preset", default="physical", choices=sorted(jaxgran.PRESETS))
    args = parser.parse_args()
    scene = jaxgran.preset(args.preset)
    genomes = np.random.default_rng(1).integers(0, 2, (args.genomes, scene.n_disks)).astype(np.int8)
    step_ns = phases(scene, genomes, args.repeats)
    ns = micro(args.repeats)
    print("\nXLA elementwise throughput, one device, float64 [78, 2, 64] in a scan: ns per element\n")
    for name, v in ns.items():
        print(f"- {name}: {v:.3f} ns per operation")
    pairs = len(physics.candidate_pairs(scene).i)
    limit = pairs * (ns["square root"] + ns["division"] + 25 * ns["multiply-add (x8 chain)"]) \
        + scene.n_disks * 2 * 10 * ns["multiply-add (x8 chain)"]
    print(f"\nDriven run-step ({pairs} pairs, {scene.n_disks} disks): limit ~{limit:.0f} ns of CPU at these rates "
          f"(one square root and one division per pair, ~25 other flops per pair and ~10 per coordinate); "
          f"measured {step_ns:.0f} ns of CPU per run-step ({step_ns / limit:.1f}x the limit)")


if __name__ == "__main__":
    main()
