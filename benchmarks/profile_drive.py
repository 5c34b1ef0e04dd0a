"""Where a driven run's time goes, and what each variant of its hot loop costs, side by side.

    python benchmarks/profile_drive.py [--sizes 5x6 20x24] [--runs 32 8] [--steps 2000] [--repeats 5]
                                       [--dtypes float64 float32]

1. Variants of `physics.drive_fn` on the same runs (random genomes of `jaxgran.scene.sheet(rows, cols)`
   relaxed by FIRE, the sequential plan), CPU time per run-step on one device, best of `--repeats`,
   timed in turn in one process (the machine is shared: compare rows, not runs of the script):
   - default: steps in segments of `guard_interval` closed by the contact proof, tabulated phases,
     forces from offsets in float32 and from absolute positions in float64;
   - `direct_phases=True`: sin and cos of every step's tone and DFT phases;
   - `offsets=...`: the other force path of the dtype;
   - per-step guard: `physics.drive`'s functions in one flat scan, the proof closed by a `lax.cond`
     every `guard_interval` steps, phases direct (the loop before segments).
2. `jax.profiler` breakdown of the default at the first `--runs`: time per step of each XLA op,
   median duration times count (robust to a preempted op), largest first.
3. Drift of the tone over a 5000-step window: a rotation recurrence `z_{n+1} = z_n * exp(i*w*dt)` in
   the dtype against `drive_fn`'s segment tables (float64, the sum cast to the dtype), both against
   long-double sin.
"""

import argparse
import collections
import glob
import math
import tempfile
import time

import numpy as np

import jaxgran

jaxgran.configure()

import jax
import jax.numpy as jnp

from jaxgran import measurement, physics
from jaxgran.scene import sheet


def batch(scene, runs: int, seed: int = 0):
    """`runs` driven runs (6 per genome) of random genomes: `(r0, k, w, amplitudes, bin0)`, batch last."""
    genomes = np.random.default_rng(seed).integers(0, 2, (-(-runs // 6), scene.n_disks))
    fire = scene.replace(dtype="float64")
    relaxed = jax.jit(physics.relax_fn(fire))(physics.stiffness(genomes.T.astype(float), fire))
    plan = measurement.drive_plan(scene)
    t = len(plan.w)
    r0 = np.repeat(np.asarray(relaxed.position), t, axis=-1)[..., :runs]
    k = physics.stiffness(np.repeat(genomes.T, t, axis=-1)[..., :runs].astype(scene.dtype), scene)
    tile = lambda a: np.tile(a.T, (1, len(genomes)))[..., :runs]
    return r0, k, tile(plan.w), tile(plan.amplitudes), tile(plan.bin0)


def per_step_guard(scene):
    """The driven run as one flat scan of `physics.drive`'s steps, the guard closed by a `lax.cond`."""

    def run(r0, k, w, amplitudes, bin0):
        init_fn, step_fn, close_fn = physics.drive(scene, r0, k, amplitudes)
        bins = jnp.stack([bin0, bin0 + 1], axis=1)

        def step(carry, n):
            state, acc = carry
            state = step_fn(state, jnp.sum(jnp.sin(w * n * scene.time_step), axis=0).astype(scene.dtype))
            state = jax.lax.cond((n + 1) % scene.guard_interval == 0, close_fn, lambda s: s, state)
            phase = (2 * math.pi / scene.window) * ((bins * (n - scene.record_start)) % scene.window)
            x = jnp.where(n >= scene.record_start, state.position[scene.output_disk, 0], 0)
            return (state, acc + x * jnp.stack([jnp.cos(phase), -jnp.sin(phase)], axis=2)), None

        acc = jnp.zeros(bins.shape[:2] + (2,) + w.shape[1:])
        (state, acc), _ = jax.lax.scan(step, (init_fn(), acc), jnp.arange(scene.steps))
        return acc, state.contacts.unproven

    return run


def used(run):
    """`run` returning what `evaluate` reads (so that XLA keeps the contact proof)."""

    def outputs(*args):
        out = run(*args)
        return out.bins, out.contacts.unproven

    return outputs


def variants(scene):
    other = scene.dtype == "float64"  # the force path the dtype does not take by default
    return {
        "default": used(physics.drive_fn(scene)),
        "direct_phases=True": used(physics.drive_fn(scene, direct_phases=True)),
        f"offsets={other}": used(physics.drive_fn(scene, offsets=other)),
        "per-step guard (lax.cond)": per_step_guard(scene),
    }


def timings(scene, runs_list, repeats):
    rows = {}
    for runs in runs_list:  # every variant of every batch compiled first, then all timed in turn
        args = batch(scene, runs)
        for name, fn in variants(scene).items():
            fn = jax.jit(fn)
            jax.block_until_ready(fn(*args))
            rows[(runs, name)] = (fn, args, [])
    for _ in range(repeats):
        for fn, args, times in rows.values():
            start = time.process_time()
            jax.block_until_ready(fn(*args))
            times.append(time.process_time() - start)
    return {key: 1e9 * min(t) / (key[0] * scene.steps) for key, (_, _, t) in rows.items()}


def op_profile(scene, runs: int, top: int = 15):
    fn = jax.jit(variants(scene)["default"])
    args = batch(scene, runs)
    jax.block_until_ready(fn(*args))
    with tempfile.TemporaryDirectory() as folder:
        jax.profiler.start_trace(folder)
        jax.block_until_ready(fn(*args))
        jax.profiler.stop_trace()
        data = jax.profiler.ProfileData.from_file(glob.glob(f"{folder}/**/*.xplane.pb", recursive=True)[0])
    durations = collections.defaultdict(list)
    for plane in data.planes:
        for line in plane.lines:
            if "python" in line.name:
                continue
            for event in line.events:
                if not event.name.startswith(("end:", "Thunk", "while", "Threadpool")):
                    durations[event.name].append(event.duration_ns)
    per_step = {name: np.median(d) * len(d) / scene.steps / 1e3 for name, d in durations.items()}
    return sorted(per_step.items(), key=lambda kv: -kv[1])[:top], sum(per_step.values()), \
        sum(len(d) for d in durations.values()) / scene.steps


def drift(dtype, w: float = 10.0, dt: float = jaxgran.physical().time_step, n: int = 5000, segment: int = 10):
    """Largest error of sin(w*dt*j), j < n, from a rotation recurrence and from segment tables."""
    exact = np.sin(np.longdouble(w) * np.longdouble(dt) * np.arange(n, dtype=np.longdouble))
    step = np.exp(1j * w * dt).astype(np.complex64 if dtype == "float32" else np.complex128)
    z, recurrence = step ** 0, np.empty(n)
    for j in range(n):
        recurrence[j] = z.imag
        z = z * step
    j = np.arange(n)  # drive_fn's tables: float64 anchors and offsets, the sum cast to the dtype
    anchor, offset = w * ((j // segment) * segment) * dt, w * (j % segment) * dt
    tables = (np.sin(anchor) * np.cos(offset) + np.cos(anchor) * np.sin(offset)).astype(dtype)
    return float(np.abs(recurrence - exact).max()), float(np.abs(tables - exact).max())


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sizes", nargs="+", default=["5x6"], help="sheets, rows x cols")
    parser.add_argument("--runs", nargs="+", type=int, default=[32, 8])
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--dtypes", nargs="+", default=["float64", "float32"])
    args = parser.parse_args()
    print(f"jax {jax.__version__}, {jax.devices()[0].device_kind}, one device; {args.steps} steps per run\n")
    print("| sheet | dtype | runs | variant | ns / run-step |\n|---|---|---|---|---|")
    for size in args.sizes:
        rows, cols = map(int, size.split("x"))
        for dtype in args.dtypes:
            scene = sheet(rows, cols, steps=args.steps, record_start=args.steps // 2, dtype=dtype)
            for (runs, name), ns in timings(scene, args.runs, args.repeats).items():
                print(f"| {size} | {dtype} | {runs} | {name} | {ns:.0f} |", flush=True)
    scene = jaxgran.physical(steps=args.steps, record_start=args.steps // 2, dtype=args.dtypes[0])
    ops, total, count = op_profile(scene, args.runs[0])
    print(f"\nXLA ops of the default ({args.dtypes[0]}, {args.runs[0]} runs): {total:.1f} us per step in "
          f"{count:.1f} ops per step (profiled; each op of the unrecorded and the recorded loop runs in half "
          f"the steps, its time averaged over all)\n\n| op | us / step |\n|---|---|")
    for name, us in ops:
        print(f"| {name} | {us:.2f} |")
    print("\nPhase drift over 5000 steps, largest |error| of sin(w*n*dt) (w = 10):\n\n"
          "| dtype | rotation recurrence | segment tables |\n|---|---|---|")
    for dtype in ("float64", "float32"):
        print("| {} | {:.1e} | {:.1e} |".format(dtype, *drift(dtype)))


if __name__ == "__main__":
    main()
