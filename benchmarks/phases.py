"""Where an evaluation's time goes, phase by phase, beside the hardware limit of each phase.

    python benchmarks/phases.py [--genomes 64] [--repeats 2] [--preset physical]

1. One `evaluate` call (`replicas=1`, after one that compiles) taken apart into the calls it makes, each
   timed as it runs (best of `--repeats` evaluations, wall and CPU ms per evaluation, all devices): FIRE
   with the dynamical matrices (`evaluation._relax_batch`), the eigenvalues (`spectra.eigenfrequencies`),
   the driven runs over the lattice bonds and the retries of the unproven runs over each wider table
   (`evaluation._drive_batch`, labelled by the table); "host" is the whole less the phases (Python,
   transfers, gains and statistics).
2. A micro-benchmark of this CPU through XLA: ns per element of an elementwise multiply-add chain, a
   square root and a division over `[78, 2, 64]` float64 arrays in a `lax.scan` (one device), the
   throughput the driven step's fusions can reach.
3. The limit of a driven run-step: its square roots and divisions at the measured rates (per pair: one
   square root and one division; the rest of its ~25 flops per pair and ~10 per disk at the multiply-add
   rate), against the measured ns per run-step.
"""

import argparse
import inspect
import time

import jaxgran

jaxgran.configure()
import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from jaxgran import evaluation as ev  # noqa: E402
from jaxgran import contacts, spectra  # noqa: E402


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


def _label(scene, name: str) -> str:
    tables = "all pairs" if scene.candidate_shells is None else f"{scene.candidate_shells} shell(s)"
    return f"{name} over {tables}"


def phases(scene, genomes, repeats):
    """Time the calls one `evaluate` makes (its jitted FIRE and drive calls, labelled by their force
    table, and the eigenvalues), by timing `evaluation`'s own functions during the best of `repeats`
    evaluations; returns CPU ns per run-step of the lattice-bond drive."""
    g = len(genomes)
    spent = {}
    n_items = {}

    def timed(fn, label):
        def wrapper(*args):
            w, c = time.perf_counter(), time.process_time()
            out = jax.block_until_ready(fn(*args))
            key = label(*args)
            times = spent.setdefault(key, [0.0, 0.0])
            times[0] += time.perf_counter() - w
            times[1] += time.process_time() - c
            n_items[key] = n_items.get(key, 0) + len(args[0])
            return out
        return wrapper

    originals = ev._relax_batch, ev._drive_batch, spectra.eigenfrequencies

    def scene_of(fn):  # the `scene` argument of a call to fn, by name
        return lambda *a: inspect.signature(fn).bind(*a).arguments["scene"]

    relax_scene, drive_scene = scene_of(originals[0]), scene_of(originals[1])
    ev._relax_batch = timed(originals[0], lambda *a: _label(relax_scene(*a), "FIRE + dynamical matrices"))
    ev._drive_batch = timed(originals[1], lambda *a: _label(drive_scene(*a), "driven runs"))
    spectra.eigenfrequencies = timed(originals[2], lambda m: "eigenvalues (eigvalsh)")
    try:
        rounds = []
        for _ in range(repeats + 1):  # the first compiles
            spent.clear()
            n_items.clear()
            w, c = time.perf_counter(), time.process_time()
            jaxgran.evaluate(genomes, scene, replicas=1)
            rounds.append((time.perf_counter() - w, time.process_time() - c, dict(spent), dict(n_items)))
    finally:
        ev._relax_batch, ev._drive_batch, spectra.eigenfrequencies = originals
    w, c, parts, items = min(rounds[1:], key=lambda r: r[0])
    print(f"{scene.contact_model} preset, {scene.dtype}, {g} genomes, {jax.local_device_count()} devices: ms per "
          f"evaluation (the best of {repeats} evaluations; items: materials or runs, padding included)\n\n"
          f"| phase | items | wall | CPU |\n|---|---|---|---|")
    for key, (pw, pc) in parts.items():
        print(f"| {key} | {items[key]} | {1e3 * pw / g:.2f} | {1e3 * pc / g:.2f} |")
    host_w, host_c = w - sum(p[0] for p in parts.values()), c - sum(p[1] for p in parts.values())
    print(f"| host (the whole less the phases) | | {1e3 * host_w / g:.2f} | {1e3 * host_c / g:.2f} |")
    print(f"| whole evaluate | | {1e3 * w / g:.2f} | {1e3 * c / g:.2f} |")
    key = _label(scene, "driven runs")
    return 1e9 * parts[key][1] / (items[key] * scene.steps)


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
    pairs = len(contacts.candidate_pairs(scene).i)
    limit = pairs * (ns["square root"] + ns["division"] + 25 * ns["multiply-add (x8 chain)"]) \
        + scene.n_disks * 2 * 10 * ns["multiply-add (x8 chain)"]
    print(f"\nDriven run-step ({pairs} pairs, {scene.n_disks} disks): limit ~{limit:.0f} ns of CPU at these rates "
          f"(one square root and one division per pair, ~25 other flops per pair and ~10 per coordinate); "
          f"measured {step_ns:.0f} ns of CPU per run-step ({step_ns / limit:.1f}x the limit)")


if __name__ == "__main__":
    main()
