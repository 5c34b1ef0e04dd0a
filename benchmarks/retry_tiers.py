"""What the driven runs' re-runs over wider tables cost, for the gains' runs (each tone alone) and the
half adder's (both tones superposed), and whether resuming them or other re-run chunk sizes change that
or the numbers.

    python benchmarks/retry_tiers.py [--genomes 100] [--history runs/paper/physical/half_adder/history.npz]
                                     [--generation 5] [--repeats 4]
                                     [--settings start:16,2,1 resume:16,2,1 resume:8,2,1] [--steps 10000]

The genomes: the distinct members of one generation of a search's `history.npz` (the paper
reproduction's folder by default, where a search's batches come from), else random ones (`--history
none`). Physical preset, float64, one replica (as the searches measure), all devices. For each drive,
each call `evaluation.drive` makes: the table (lattice bonds, then `wider_tables`), runs per device,
runs and seconds. Then every `--settings` of `evaluation.RESUME_RERUNS` (resume: a re-run resumes
from its last proven guard segment; start: from the start) and `evaluation.RETRY_RUN_CHUNKS` (the
re-runs per device per call of each wider table), timed in alternating rounds after one that compiles:
the median seconds, its ratio to the first setting's, and whether every output is bit for bit the first's.
Then what a resumed re-run rests on: how many runs the first pass leaves unproven after their first `k`
steps (a run's first steps do not depend on its length; a resumed re-run skips those before its last
proven segment), and whether the runs it proves give bit for bit the same DFT bins over the wider tables.
"""

import argparse
import pathlib
import time

import jaxgran

jaxgran.configure()  # float64, JAXGRAN_CPU_DEVICES or one CPU device per core: before JAX starts
import jax  # noqa: E402
import numpy as np  # noqa: E402

from jaxgran import evaluation, materials, measurement, multifunction  # noqa: E402


def first_pass(m, start, plan, scene):
    """`evaluation.drive` over `scene`'s table alone, no wider table: `Runs`, `retried` = unproven."""
    wider, evaluation.wider_tables = evaluation.wider_tables, lambda scene: []
    try:
        return evaluation.drive(m, start, plan, scene)
    finally:
        evaluation.wider_tables = wider


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--genomes", type=int, default=100)
    parser.add_argument("--history", default="runs/paper/physical/half_adder/history.npz")
    parser.add_argument("--generation", type=int, default=5)
    parser.add_argument("--repeats", type=int, default=4)
    parser.add_argument("--settings", nargs="+", default=["start:16,2,1", "resume:16,2,1", "resume:8,2,1"])
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--steps", type=int, default=jaxgran.physical().steps,
                        help="the runs' length (the record its last half); shorter for a smoke test")
    args = parser.parse_args()
    try:
        settings = [(mode == "resume", tuple(int(c) for c in chunks.split(",")))
                    for mode, chunks in (s.split(":") for s in args.settings)]
        ok = all(mode in ("resume", "start") for mode in (s.split(":")[0] for s in args.settings))
    except ValueError:
        ok = False
    if not ok or any(len(c) != len(evaluation.RETRY_RUN_CHUNKS) or min(c) < 1 for _, c in settings):
        parser.error(f"--settings: each is resume: or start: and {len(evaluation.RETRY_RUN_CHUNKS)} positive "
                     f"integers, e.g. resume:16,2,1; got {args.settings}")
    if args.steps < 1000:
        parser.error(f"--steps must be >= 1000 (a record long enough for the tones), got {args.steps}")
    if args.history.lower() == "none":
        genomes = np.random.default_rng(args.seed).integers(0, 2, (args.genomes, 30))
        source = f"random (seed {args.seed})"
    else:
        with np.load(pathlib.Path(args.history)) as history:
            genomes = np.unique(history["genomes"][args.generation].reshape(-1, 30), axis=0)[:args.genomes]
        source = f"generation {args.generation} of {args.history}"
    scene = jaxgran.physical(steps=args.steps, record_start=args.steps // 2)
    drives = {"gains": lambda: evaluation.evaluate(genomes, scene, replicas=1).replica_gains,
              "superposed": lambda: multifunction.respond(genomes, scene, replicas=1).replica_outputs}
    wider_tables = evaluation.wider_tables(scene)  # 2 shells, 3 shells, all pairs
    print(f"{len(genomes)} genomes, {source}; physical, float64, 1 replica, {jax.local_device_count()} devices")

    calls, blocks, drive, driving = [], evaluation._blocks, evaluation.drive, []

    def logged(fn, arrays, per_device, n_devices):  # the calls of `evaluation.drive` only, timed
        start = time.perf_counter()
        out = blocks(fn, arrays, per_device, n_devices)
        if driving:
            calls.append((per_device, len(arrays[0]), time.perf_counter() - start))
        return out

    def logged_drive(*a, **k):
        driving.append(True)
        try:
            return drive(*a, **k)
        finally:
            driving.pop()

    evaluation.RESUME_RERUNS, evaluation.RETRY_RUN_CHUNKS = settings[0]
    evaluation._blocks, evaluation.drive = logged, logged_drive
    tables = ["lattice bonds"] + [f"{s.candidate_shells} shells" if s.candidate_shells else "all pairs"
                                  for s in wider_tables]
    for name, run in drives.items():
        run()
        calls.clear()
        run()
        print(f"{name}: " + "; ".join(f"{t}: {n} runs ({p} per device) {s:.2f} s"
                                      for t, (p, n, s) in zip(tables, calls)))
    evaluation._blocks, evaluation.drive = blocks, drive

    times, first, same = {}, {}, {}
    for setting in settings:  # compile
        evaluation.RESUME_RERUNS, evaluation.RETRY_RUN_CHUNKS = setting
        for name, run in drives.items():
            out = run()
            first.setdefault(name, out)
            same[name, setting] = np.array_equal(out, first[name], equal_nan=True)
    for _ in range(args.repeats):
        for setting in settings:
            evaluation.RESUME_RERUNS, evaluation.RETRY_RUN_CHUNKS = setting
            for name, run in drives.items():
                start = time.perf_counter()
                out = run()
                times.setdefault((name, setting), []).append(time.perf_counter() - start)
                same[name, setting] &= np.array_equal(out, first[name], equal_nan=True)
    evaluation.RESUME_RERUNS, evaluation.RETRY_RUN_CHUNKS = settings[0]
    print(f"{args.repeats} alternating rounds: median s of the whole drive (speed-up over {args.settings[0]}), "
          f"bit for bit")
    for name in drives:
        median = {s: np.median(times[name, s]) for s in settings}
        print(f"  {name:<10} " + "   ".join(
            f"{label}: {median[s]:.2f} ({median[settings[0]] / median[s]:.2f}x, {'same' if same[name, s] else 'DIFFERENT'})"
            for label, s in zip(args.settings, settings)))

    m = materials.validate(genomes, scene)
    start = evaluation.relax(m, scene)[0].position
    lengths = [k for k in (1000, 2000, 5000) if k < scene.steps] + [scene.steps]
    for name, drive_mode in (("gains", "sequential"), ("superposed", "superposed")):
        counts = [int(first_pass(m, start, measurement.drive_plan(sc, drive_mode), sc).retried.sum()) for sc in
                  (scene.replace(steps=k, record_start=max(0, k - scene.window)) for k in lengths)]
        plan = measurement.drive_plan(scene, drive_mode)
        ref = first_pass(m, start, plan, scene)
        bitwise = []
        for wider in wider_tables[::2]:  # one more shell, and all pairs
            other = first_pass(m, start, plan, wider)
            both = ~ref.retried & ~other.retried
            equal = np.all(ref.bins[both] == other.bins[both], axis=(-2, -1))
            bitwise.append(f"{int(equal.sum())} of {int(both.sum())}")
        print(f"{name}: unproven after the first k steps: " + ", ".join(f"{k}: {c}" for k, c in zip(lengths, counts))
              + f"; proven runs bit for bit over {wider_tables[0].candidate_shells} shells: {bitwise[0]}, "
              f"over all pairs: {bitwise[1]}")


if __name__ == "__main__":
    main()
