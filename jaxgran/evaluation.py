"""`evaluate(genomes, scene)`: a whole population, relaxed, driven and measured at once.

For each genome: FIRE from the ideal lattice, the spectrum and band gap at the relaxed state, and one
driven run per (frequency, driven case); gains and objectives follow. Two jitted calls do the work, each
over the whole population (FIRE and dynamical matrices; then every driven run), split over all devices
with `jax.shard_map` (every CPU core is a device, see `jaxgran/__init__.py`); each device runs its
genomes independently, so results do not depend on the number of devices beyond rounding.

With `Scene.candidate_shells` set, each driven run computes the lattice-shell pairs only and proves as
it goes that no other pair came into contact (`contacts.close_segment`), so none felt a force (in
gecco2022 a pair feels one only if it touches and is on the authors' Verlet list). The runs it cannot
prove are run again over two, then three lattice shells, each with its own proof, and those still
unproven with all pairs (`wider_tables`; calls over those runs only); `Evaluation.retried` says which
genomes needed a re-run. A re-run resumes from the end of the last guard segment its run proved
(`physics.DriveCheckpoint`; `RESUME_RERUNS`), so it repeats none of the steps the proof covered.
"""

from __future__ import annotations

import functools
import os
from typing import NamedTuple

import jax
import numpy as np
from jax.sharding import Mesh, PartitionSpec

from jaxgran import config, materials, measurement, physics, spectra
from jaxgran.materials import Materials
from jaxgran.scene import Scene

Array = jax.Array


class Evaluation(NamedTuple):
    """Everything measured on a population of `G` materials (numpy arrays, `F` drive frequencies, `R`
    replicas of every driven run; `C` cases `measurement.measured_cases`: 01, 10, 11, and 00 first
    when the scene has source disks).

    genomes: int8 `[G, N]` when every material is a binary genome at the scene's ports, else None;
    materials: the `Materials` (stiffness and masses `[G, N]`, inputs `[G, n]`).
    andness: `[G]`, AND-ness of the replica-mean gains of the driven cases 01, 10, 11
      (`measurement.driven`) at `Scene.frequencies[0]`; xorness: `[G]`, XOR-ness at
      `Scene.frequencies[-1]` (a scene of `n > 2` inputs: of its `2^n - 1` driven cases, `AND{n}`, all
      inputs on, and `XOR{n}`, their parity: `measurement.paper_gates`);
      andness_sem, xorness_sem: `[G]`, their standard errors over the replicas (delta method,
      `measurement.gateness_sem`; NaN for one replica).
    gains: `[G, F, C]`, replica mean of the output gain per frequency and case; gains_std: the
      sample std over the replicas (NaN for one replica); replica_gains: `[G, R, F, C]`, every replica.
    chaotic: bool `[G, F, C]`, the case is chaotic: by `chaos="replicas"` (the default) its replicas
      disagree beyond what the jitter explains for a regular case (`measurement.replica_summary`; None for
      one replica); by `chaos="tangent"`, one tangent run predicts that they would (`jaxgran.tangent`,
      docs/tangent.md; with any number of replicas).
    replicas: `R`; replica 0 is the unperturbed run, replicas 1.. start `jitter*D` away (`measurement.jitter`).
    band_gap: `BandGap` of `[G]` arrays (no gap: width -inf, start and end NaN; not computed: all NaN);
      eigenfrequencies: `[G, 2N]`, negative where the Hessian has negative curvature (NaN where
      `Scene.spectrum` did not ask for them: by default from 256 disks); stable: bool `[G]`, the relaxed
      state is a minimum (`spectra.stable`'s rule, `spectra.Spectrum.minimum`).
    relaxation: `physics.Relaxation` of the FIRE runs (positions `[G, N, 2]`, converged, steps, residual,
      unproven: a contact outside the lattice bonds may have formed, so FIRE was re-run over wider tables).
    finite: bool `[G]`, every driven run stayed finite; resolved: bool `[G]`, the float type resolved the
      output's motion in every run (float32 may not, for tiny motions: `physics.DriveResult`).
    retried: bool `[G]`, some driven run was re-run over a wider table (the lattice-shell shortcut
      unproven: more shells, then all pairs, `wider_tables`).
    rebuilds: int `[G, R, F, C]`, Verlet-list rebuilds per run (gecco2022 model; 0 otherwise).
    sound: bool `[G]`: relaxation converged to a stable minimum, every run finite and resolved
      (`measurement.sound`): the simulation can be read, whatever is measured from it.
    valid: bool `[G]`: sound, and AND-ness and XOR-ness finite and positive (`measurement.valid` of the
      paper's objectives; a search on other objectives applies the same rule to its own:
      `search.objectives`).
    """

    genomes: np.ndarray | None
    materials: Materials
    andness: np.ndarray
    xorness: np.ndarray
    andness_sem: np.ndarray
    xorness_sem: np.ndarray
    gains: np.ndarray
    gains_std: np.ndarray
    replica_gains: np.ndarray
    chaotic: np.ndarray | None
    replicas: int
    band_gap: spectra.BandGap
    eigenfrequencies: np.ndarray
    stable: np.ndarray
    relaxation: physics.Relaxation
    finite: np.ndarray
    resolved: np.ndarray
    retried: np.ndarray
    rebuilds: np.ndarray
    sound: np.ndarray
    valid: np.ndarray


def _sharded(fn, n_args: int, n_devices: int):
    """`fn` split over the first `n_devices` devices along the leading axis of its `n_args` inputs."""
    spec = PartitionSpec("batch")
    mesh = Mesh(np.array(jax.local_devices()[:n_devices]), ("batch",))
    # check_vma=False: with it on, jax 0.10.1 gives wrong while_loop results under vmap (seen in FIRE)
    return jax.shard_map(fn, mesh=mesh, in_specs=(spec,) * n_args, out_specs=spec, check_vma=False)


# Items per device in every call: each device always runs the same compiled program on the same shape,
# so a genome's numbers do not depend on the batch it came in, nor on the number of devices
# (tests/test_replicas.py). docs/performance.md measures the cost of each size.
# Sizes on the paper's 30-disk sheet; a larger sheet takes proportionally fewer items (`per_device`), so
# that a call holds about the same data, and one genome of a big sheet is not padded to many.
RELAX_CHUNK = 8  # materials per device per FIRE call
RUN_CHUNK = 64  # driven runs per device per call
RETRY_RUN_CHUNKS = (16, 2, 1)  # re-runs per device per call over each of `wider_tables` (few runs need them)
RESUME_RERUNS = True  # a re-run resumes from its last proven guard segment (False: from the start; the same
# numbers, tests/test_drive.py; benchmarks/retry_tiers.py measures the steps and time it saves)
ACCELERATOR_SCALE = 64  # the sizes above times this on a GPU (one device, thousands of lanes): not measured
# yet (no GPU lent); 64 puts 4096 runs in one drive call, 5000 genomes of the paper in 8 calls, not 470


def per_device(items: int, scene: Scene) -> int:
    """Items per device per call for `scene`: `items` (sized for 30 disks on a CPU core) scaled by 30 / its
    disks, and by `ACCELERATOR_SCALE` where JAX's default backend is not the CPU."""
    scale = 1 if jax.default_backend() == "cpu" else ACCELERATOR_SCALE
    return max(1, items * scale * 30 // scene.n_disks)


BASELINE_MEMORY = 2 ** 30  # bytes a jaxgran process holds before its arrays (JAX, XLA, compiled programs)


def memory_needed(scene: Scene, genomes: int, n_devices: int) -> int:
    """Bytes that `evaluate` of `genomes` genomes of `scene` on `n_devices` devices needs at its peak, from
    its largest arrays: the population's dynamical matrices (kept for the eigenvalues, and numpy's copy),
    and on each device the larger of a FIRE call (stiffness tables `[N, N]` and matrices `[2N, 2N]`
    per material, with the assembly's temporaries) and an all-pairs re-run (about 16 arrays over all
    pairs per run live in a step), plus `BASELINE_MEMORY`. 20x24, one genome: 1.2 GB estimated, 0.76
    GB measured (peak resident size)."""
    n, item = scene.n_disks, np.dtype(scene.dtype).itemsize
    matrices = 2 * genomes * (2 * n) ** 2 * item
    fire = per_device(RELAX_CHUNK, scene) * (3 * n * n + 4 * (2 * n) ** 2) * item
    rerun = per_device(RETRY_RUN_CHUNKS[-1], scene) * 16 * n * (n - 1) // 2 * item
    return BASELINE_MEMORY + matrices + n_devices * max(fire, rerun)


def check_memory(scene: Scene, genomes: int, n_devices: int | None = None) -> None:
    """Refuse, before anything runs, an evaluation that `memory_needed` says this machine cannot hold."""
    n_dev = _device_count(n_devices)
    need = memory_needed(scene, genomes, n_dev)
    have = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    if need > have:
        raise ValueError(
            f"evaluating {genomes} genome(s) of a {scene.rows}x{scene.cols} sheet ({scene.n_disks} disks) on "
            f"{n_dev} device(s) needs about {need / 2 ** 30:.1f} GiB, more than this machine's "
            f"{have / 2 ** 30:.1f} GiB: evaluate fewer genomes per call, use fewer devices "
            f"(JAXGRAN_CPU_DEVICES), or a smaller sheet")


def _blocks(fn, arrays, per_device: int, n_devices: int):
    """`fn` over the leading axis of `arrays`, in calls of exactly `per_device * n_devices` items (the
    last padded by repeating the first item); outputs (a pytree) concatenated as numpy, padding dropped."""
    size = per_device * n_devices
    n = len(arrays[0])
    padded = [np.concatenate([a, np.repeat(a[:1], -n % size, axis=0)]) for a in arrays]
    outs = [fn(*[a[i:i + size] for a in padded]) for i in range(0, n + (-n % size), size)]
    return jax.tree.map(lambda *x: np.concatenate([np.asarray(v) for v in x])[:n], *outs)


def _materials(s, mass, scene: Scene):
    """Relaxations and dynamical matrices of materials `s [G, N]` (stiffness fractions) of masses
    `mass [G, N]`, batch-first out."""
    k = physics.stiffness(physics.batch_last(s), scene)
    relaxed = physics.batch_first(physics.relax_fn(scene)(k, physics.batch_last(mass)))
    matrices = jax.vmap(spectra.dynamical_matrix_fn(scene))(relaxed.position, physics.batch_first(k), mass)
    return relaxed, matrices


def _runs(scene: Scene, s, mass, ports, r, w, amplitudes, bin0, resume=None):
    """Driven runs, one per item: materials `s [M, N]` (stiffness fractions) of masses `mass [M, N]`,
    driven disks `ports [M, P]`, starting positions `r [M, N, 2]`, tones and their DFT bins `w, bin0
    [M, F]`, `amplitudes [M, P]`, resumed from `resume` (a batch-first `physics.DriveCheckpoint`, or
    None: from the start). Returns complex bins `[M, F, 2]`, unproven contacts, finite, list rebuilds
    and resolved (the dtype resolved the output) `[M]`, and the batch-first checkpoint of the proven
    part (None over all pairs)."""
    r, s, mass, ports, w, amplitudes, bin0, resume = physics.batch_last((r, s, mass, ports, w, amplitudes, bin0,
                                                                         resume))
    out = physics.drive_fn(scene)(r, physics.stiffness(s, scene), w, amplitudes, bin0, ports=ports, mass=mass,
                                  resume=resume)
    return physics.batch_first((out.bins, out.contacts.unproven, out.finite, out.contacts.rebuilds, out.resolved,
                                out.proven))


@functools.partial(jax.jit, static_argnums=(2, 3))
def _relax_batch(s: Array, mass: Array, scene: Scene, n_devices: int):
    """Relaxations and dynamical matrices of a population `s, mass [G, N]`, split over devices."""
    return _sharded(lambda si, mi: _materials(si, mi, scene), 2, n_devices)(s, mass)


# XLA's CPU code generator vectorises at most 256 bits wide unless told (LLVM's prefer-vector-width). The
# driven runs' program, elementwise over its batch axis, takes 0.81x the time at AVX-512's full width (an
# evaluation beside the numba port, docs/performance.md), the same numbers bit for bit on the shapes used
# (tests/test_evaluate.py); on a machine without AVX-512 it changes nothing. FIRE's program keeps XLA's
# default: at 512 bits its sums over the disks change order, and it gains nothing measurable.
DRIVE_COMPILER_OPTIONS = {"xla_cpu_prefer_vector_width": "512"}


def _drive_sharded(s, mass, ports, r, w, amplitudes, bin0, resume, scene: Scene, n_devices: int):
    """`_runs` split over devices."""
    return _sharded(lambda *a: _runs(scene, *a), 8, n_devices)(s, mass, ports, r, w, amplitudes, bin0, resume)


def drive_program(compiler_options: dict):
    """`_drive_sharded` jitted with XLA's `compiler_options` (`{}`: XLA's defaults); `evaluate`'s is
    `_drive_batch`, at `DRIVE_COMPILER_OPTIONS`."""
    return jax.jit(_drive_sharded, static_argnums=(8, 9), compiler_options=compiler_options)


_drive_batch = drive_program(DRIVE_COMPILER_OPTIONS)


def _device_count(n_devices: int | None) -> int:
    available = jax.local_device_count()
    if n_devices is None:
        return available
    if not 1 <= n_devices <= available:
        raise ValueError(f"n_devices must be in [1, {available}] (this process's devices), got {n_devices}")
    return n_devices


def relax(population, scene: Scene | None = None, n_devices: int | None = None):
    """The scene's relaxation (FIRE, or the steepest descent) of every material (`Materials`, or
    binary genomes), and the spectrum at the relaxed states as `Scene.spectrum` asks.

    Returns `(Relaxation, spectra.Spectrum)` as numpy arrays (positions `[G, N, 2]`; converged, steps,
    residual, unproven `[G]`; eigenfrequencies `[G, 2N]` and whether each state is a minimum `[G]`).
    FIRE computes the lattice-bond forces only; a material whose moves do not prove that no other pair
    touched is relaxed again over the wider tables in turn (`wider_tables`: two and three lattice shells,
    each with its own proof, then all pairs), as `drive` re-runs its runs; its `unproven` stays True, as
    a record. `n_devices`: how many devices to split over (default all).
    """
    scene = Scene() if scene is None else scene
    config.require_dtype(scene)
    m = materials.validate(population, scene)
    s, mass = materials.fractions(m, scene).astype(scene.dtype), m.mass.astype(scene.dtype)
    n_dev = _device_count(n_devices)
    call = lambda sc: (lambda s, mass: _relax_batch(s, mass, sc, n_dev))
    compiled = scene.replace(spectrum=Scene.spectrum)  # the spectrum is computed on the host: one program for all
    chunk = per_device(RELAX_CHUNK, scene)
    relaxed, matrices = _blocks(call(compiled), [s, mass], chunk, n_dev)
    pending = relaxed.unproven
    for wider in wider_tables(compiled):  # unproven over the table: relaxed again over the next
        (gi,) = np.nonzero(pending)
        if not len(gi):
            break
        again, again_matrices = _blocks(call(wider), [s[gi], mass[gi]], chunk, n_dev)
        for name in ("position", "converged", "steps", "residual"):
            getattr(relaxed, name)[gi] = getattr(again, name)
        matrices[gi] = again_matrices
        pending = np.zeros_like(pending)
        pending[gi] = again.unproven
    return relaxed, spectra.spectrum(np.asarray(matrices), scene)


class Runs(NamedTuple):
    """Driven runs of `G` materials, `T` each: complex DFT bins `[G, T, F, 2]` (two per tone), finite,
    retried (re-run over a wider table), Verlet-list rebuilds, resolved (the float type resolved
    the output's motion, `physics.DriveResult`) `[G, T]` (numpy)."""

    bins: np.ndarray
    finite: np.ndarray
    retried: np.ndarray
    rebuilds: np.ndarray
    resolved: np.ndarray


def wider_tables(scene: Scene) -> list[Scene]:
    """The scenes an unproven run or relaxation is run again in, in turn: one and two more lattice
    shells (each with its own proof), then all pairs (`candidate_shells=None`, nothing to prove); none
    for a scene already exact. On 64 random genomes of the paper's sheet, 22 of 384 runs were unproven
    over the lattice bonds, 2 of them over two shells, none over three (docs/performance.md)."""
    if scene.candidate_shells is None:
        return []
    shells = scene.candidate_shells
    return [scene.replace(candidate_shells=shells + 1), scene.replace(candidate_shells=shells + 2),
            scene.replace(candidate_shells=None)]


def drive(m: Materials, positions: np.ndarray, plan: measurement.DrivePlan, scene: Scene,
          n_devices: int | None = None) -> Runs:
    """The runs of `plan` (`T` of them) for each of `G` materials (`Materials` validated for `scene`:
    `materials.validate`), with the exact fallback.

    Starting `positions [G, N, 2]`, or `[G, T, N, 2]` to start each run elsewhere (the replicas). Runs
    the guarded search could not prove complete are run again over a wider table (`wider_tables`), in
    calls over those runs only, until one is proven; each from its last proven guard segment
    (`RESUME_RERUNS`), the calls' runs in order of it.
    """
    n_dev = _device_count(n_devices)
    g, t = len(materials.require(m, scene).stiffness), len(plan.w)
    positions = np.asarray(positions, np.float64)
    if positions.ndim == 3:
        positions = np.repeat(positions[:, None], t, axis=1)
    per_run = lambda a: np.broadcast_to(a, (g,) + a.shape).reshape((g * t,) + a.shape[1:])
    items = [np.repeat(materials.fractions(m, scene).astype(scene.dtype), t, axis=0),
             np.repeat(m.mass.astype(scene.dtype), t, axis=0),
             np.repeat(materials.ports(m, scene).astype(np.int32), t, axis=0), positions.reshape(g * t, -1, 2),
             per_run(plan.w), per_run(plan.amplitudes), per_run(plan.bin0)]
    def call(sc: Scene, checkpoints=None):  # checkpoints: the treedef of the runs' `DriveCheckpoint`s
        resume = lambda leaves: None if checkpoints is None else jax.tree.unflatten(checkpoints, leaves)
        return lambda *a: _drive_batch(*a[:7], resume(a[7:]), sc, n_dev)

    bins, unproven, finite, rebuilds, resolved, proven = _blocks(call(scene), items, per_device(RUN_CHUNK, scene),
                                                                 n_dev)
    retried, pending = unproven.copy(), unproven
    for wider, chunk in zip(wider_tables(scene), RETRY_RUN_CHUNKS):
        (ri,) = np.nonzero(pending)
        if not len(ri):
            break
        if RESUME_RERUNS:  # latest checkpoints first: a call's runs resume near one another, and its
            ri = ri[np.argsort(-proven.step[ri], kind="stable")]  # padding (copies of its first) skips most
            leaves, checkpoints = jax.tree.flatten(proven)
            out = _blocks(call(wider, checkpoints), [a[ri] for a in items + leaves], per_device(chunk, scene), n_dev)
        else:
            out = _blocks(call(wider), [a[ri] for a in items], per_device(chunk, scene), n_dev)
        bins[ri], finite[ri], rebuilds[ri], resolved[ri] = out[0], out[2], out[3], out[4]
        pending = np.zeros_like(pending)
        pending[ri] = out[1]
        if out[5] is not None:  # a wider partial table: its own checkpoints for the next
            for a, b in zip(jax.tree.leaves(proven), jax.tree.leaves(out[5])):
                a[ri] = b
    shaped = lambda a: a.reshape((g, t) + a.shape[1:])
    return Runs(shaped(bins), shaped(finite), shaped(retried), shaped(rebuilds), shaped(resolved))


def replica_settings(scene: Scene, replicas: int | None = None, jitter: float | None = None,
                     seed: int = 0) -> tuple[int, float]:
    """Validated `(replicas, jitter)`; defaults where None: 1 replica (the paper's protocol) in gecco2022
    and 4 otherwise, jitter `measurement.JITTER` of the scene's dtype. `seed`, the jitter's, is checked
    too (an integer >= 0, as numpy's `SeedSequence` takes it), so a bad one is refused before any work."""
    if replicas is None:
        replicas = 1 if scene.contact_model == "gecco2022" else 4
    jitter = measurement.JITTER[scene.dtype] if jitter is None else jitter
    if isinstance(replicas, bool) or not isinstance(replicas, (int, np.integer)) or replicas < 1:
        raise ValueError(f"replicas must be an integer >= 1, got {replicas!r}")
    if isinstance(jitter, bool) or not isinstance(jitter, (int, float)) or not 0 < jitter <= 1e-3:
        raise ValueError(f"jitter must be a number in (0, 1e-3] (disk diameters), got {jitter!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
    return int(replicas), float(jitter)


def replica_runs(m: Materials, relaxed_positions: np.ndarray, plan: measurement.DrivePlan, scene: Scene,
                 replicas: int, jitter: float, seed: int, n_devices: int | None = None, first_replica=0):
    """The runs of `plan`, `replicas` times per material (`Materials` validated for `scene`) from the
    relaxed state plus its jitter
    (replicas `first_replica, ...`: an int, or one per material `[G]`; `measurement.jitter`).

    Returns `(outputs [G, R, T, F], Runs with [G, R*T, ...] fields)`: outputs are the interpolated
    spectra at each run's tones, replica-major."""
    replicas, jitter = replica_settings(scene, replicas, jitter, seed)
    g, t = len(relaxed_positions), len(plan.w)
    start = relaxed_positions[:, None] + measurement.jitter(m, scene, replicas, jitter, seed, first_replica)
    start = np.repeat(start, t, axis=1)  # [G, R*T, N, 2], replica-major
    tiled = measurement.DrivePlan(*[np.tile(a, (replicas,) + (1,) * (a.ndim - 1)) for a in plan])
    runs = drive(m, start, tiled, scene, n_devices)
    outputs = np.asarray(measurement.interpolate(runs.bins, tiled.fraction, scene.window))
    return outputs.reshape(g, replicas, t, -1), runs


CHAOS = ("replicas", "tangent")  # how `evaluate` flags a chaotic case


def evaluate(population, scene: Scene | None = None, n_devices: int | None = None, replicas: int | None = None,
             jitter: float | None = None, seed: int = 0, first_replica=0, chaos: str = "replicas") -> Evaluation:
    """Relax, drive and measure every material; see `Evaluation` for what comes back.

    Args:
      population: `Materials` (stiffness `[G, N]`, inputs `[G, 2]`), or binary genomes: bits `[G, N]`
        or `[N]` (1 = stiff), or strings of '0'/'1'; converted and validated once (`materials.validate`).
      scene: the `Scene` (default `Scene()`, the physical preset).
      n_devices: how many devices to split the population over (default all).
      replicas: runs per driven case (default `replica_settings`: 4, or 1 in gecco2022); replica 0
        is the unperturbed run, so `replicas=1` is the single trajectory of the paper's protocol.
      jitter: std of the replicas' initial displacements, in disk diameters (default
        `measurement.JITTER` of the scene's dtype; docs/chaos.md).
      seed: seeds the jitter, with each material's key (`Materials.keys`) and the replica index.
      first_replica: the index of the first replica run (an int, or one per genome `[G]`): a search
        adds replicas to a genome it has measured before (then replica 0 may be absent).
      chaos: how `Evaluation.chaotic` is flagged (`CHAOS`): `"replicas"`, by the replicas' spread;
        `"tangent"`, by one tangent run per case from the relaxed state (`tangent.flags_at`: about two
        forward runs; it agrees with 16 replicas on 99.9 % of the cases they are sure of, docs/tangent.md).
    """
    scene = Scene() if scene is None else scene
    if chaos not in CHAOS:
        raise ValueError(f"chaos must be one of {CHAOS}, got {chaos!r}")
    replicas, jitter = replica_settings(scene, replicas, jitter, seed)
    m = materials.validate(population, scene)
    check_memory(scene, len(m.stiffness), n_devices)
    relaxed, spectrum = relax(m, scene, n_devices)
    plan = measurement.drive_plan(scene)
    outputs, runs = replica_runs(m, relaxed.position, plan, scene, replicas, jitter, seed, n_devices, first_replica)
    g, f, c = len(m.stiffness), len(scene.frequencies), len(measurement.measured_cases(scene))
    replica_gains = measurement.gains(outputs.reshape(g, replicas, f, c), scene)
    stats = measurement.replica_summary(replica_gains, 1, measurement.chaos_floor(scene, jitter))
    chaotic = stats.chaotic
    if chaos == "tangent":
        from jaxgran import tangent  # built on this module

        chaotic = tangent.flags_at(m, relaxed, spectrum, scene, seed, jitter, n_devices).chaotic
    band = spectra.band_gap(spectrum.frequencies, scene.spectrum_cutoff)
    gate_and, gate_xor = measurement.paper_gates(len(scene.input_disks))
    mean, driven = measurement.driven(stats.mean), measurement.driven(replica_gains)  # 01, 10, 11 for two inputs
    and_ = np.asarray(measurement.gateness(mean[:, 0], gate_and))
    xor_ = np.asarray(measurement.gateness(mean[:, -1], gate_xor))
    finite = runs.finite.all(-1)
    stable = spectrum.minimum
    resolved = runs.resolved.all(-1)
    sound = measurement.sound(np.asarray(relaxed.converged), stable, finite, resolved)
    return Evaluation(m.bits, m, and_, xor_,
                      measurement.gateness_sem(driven[:, :, 0], gate_and),
                      measurement.gateness_sem(driven[:, :, -1], gate_xor), stats.mean, stats.std,
                      replica_gains, chaotic, replicas, band, spectrum.frequencies, stable, relaxed, finite, resolved,
                      runs.retried.any(-1), runs.rebuilds.reshape(g, replicas, f, c), sound,
                      measurement.valid(sound, np.stack([and_, xor_], -1)))
