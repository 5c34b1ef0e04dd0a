"""`evaluate(genomes, scene)`: a whole population, relaxed, driven and measured at once.

For each genome: FIRE from the ideal lattice, the spectrum and band gap at the relaxed state, and one
driven run per (frequency, driven case); gains and objectives follow. Two jitted calls do the work, each
over the whole population (FIRE and dynamical matrices; then every driven run), split over all devices
with `jax.shard_map` (every CPU core is a device, see `jaxgran/__init__.py`); each device runs its
genomes independently, so results do not depend on the number of devices beyond rounding.

With `Scene.candidate_shells` set, each driven run computes the lattice-shell pairs only and proves as
it goes that no other pair mattered: in the physical model that none came into contact
(`physics.close_segment`), in gecco2022 that none entered the authors' Verlet list at any of its
builds. The runs it cannot prove are run again with all pairs (a second jitted call over those runs
only), and `Evaluation.exact_fallback` says which genomes needed it.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, PartitionSpec

from jaxgran import gates, physics, spectra
from jaxgran.scene import Scene

Array = jax.Array


class Evaluation(NamedTuple):
    """Everything measured on a population of `G` genomes (numpy arrays, `F` drive frequencies).

    genomes: int8 `[G, N]`.
    andness: `[G]`, AND at `Scene.frequencies[0]`; xorness: `[G]`, XOR at `Scene.frequencies[-1]`.
    gains: `[G, F, 3]`, output gain per frequency and driven case (`gates.CASES`: 11, 10, 01).
    band_gap: `BandGap` of `[G]` arrays; eigenfrequencies: `[G, 2N]`.
    relaxation: `physics.Relaxation` of the FIRE runs (positions `[G, N, 2]`, converged, steps, residual).
    finite: bool `[G]`, every driven run stayed finite.
    exact_fallback: bool `[G]`, some run was re-run with all pairs (the lattice-shell shortcut unproven).
    rebuilds: int `[G, F, 3]`, Verlet-list rebuilds per run (gecco2022 model; 0 otherwise).
    valid: bool `[G]`: relaxation converged, runs finite, objectives finite and positive.
    """

    genomes: np.ndarray
    andness: np.ndarray
    xorness: np.ndarray
    gains: np.ndarray
    band_gap: spectra.BandGap
    eigenfrequencies: np.ndarray
    relaxation: physics.Relaxation
    finite: np.ndarray
    exact_fallback: np.ndarray
    rebuilds: np.ndarray
    valid: np.ndarray


def as_genomes(genomes, scene: Scene) -> np.ndarray:
    """Validated int8 `[G, N]` from bits `[G, N]` or `[N]`, or strings of '0'/'1'."""
    if isinstance(genomes, str) or (isinstance(genomes, (list, tuple)) and genomes
                                    and isinstance(genomes[0], str)):
        genomes = [genomes] if isinstance(genomes, str) else list(genomes)
        for g in genomes:
            if len(g) != scene.n_disks or set(g) - {"0", "1"}:
                raise ValueError(f"genome {g!r} must be {scene.n_disks} characters, each '0' or '1'")
        genomes = [[int(c) for c in g] for g in genomes]
    bits = np.asarray(genomes)
    if bits.ndim == 1:
        bits = bits[None]
    if bits.ndim != 2 or bits.shape[1] != scene.n_disks:
        raise ValueError(f"genomes must have shape [G, {scene.n_disks}] (one bit per disk), got {bits.shape}")
    if bits.shape[0] == 0:
        raise ValueError("genomes must hold at least one genome")
    if not np.isin(bits, (0, 1)).all():
        raise ValueError("genomes must hold bits 0 (soft) or 1 (stiff) only, got values "
                         f"{sorted(set(np.unique(bits).tolist()) - {0, 1})[:5]}")
    return bits.astype(np.int8)


def _sharded(fn, n_args: int, n_devices: int):
    """`fn` split over the first `n_devices` devices along the leading axis of its `n_args` inputs."""
    spec = PartitionSpec("batch")
    mesh = Mesh(np.array(jax.local_devices()[:n_devices]), ("batch",))
    # check_vma=False: with it on, jax 0.10.1 gives wrong while_loop results under vmap (seen in FIRE)
    return jax.shard_map(fn, mesh=mesh, in_specs=(spec,) * n_args, out_specs=spec, check_vma=False)


def bucket(n: int, minimum: int = 1) -> int:
    """The batch size a call of `n` items is padded to: the next power of two (at least `minimum`), so
    that a few shapes, and a few compilations, serve every size."""
    return max(minimum, 1 << (n - 1).bit_length())


def _pad(arrays, multiple: int):
    """Pad the leading axis of each array to a multiple by repeating its first row."""
    n = arrays[0].shape[0]
    extra = -n % multiple
    return [np.concatenate([a, np.repeat(a[:1], extra, axis=0)]) for a in arrays], n


def drive_plan(scene: Scene, drive: str = "sequential", cases=gates.CASES):
    """Per run `(w [R, T], amplitudes [R, 2], bin0 [R, T], fraction [R, T])` for the input `cases`.

    `"sequential"` (the paper's protocol, what `evaluate` runs): one run per (frequency, case), in that
    order, `T = 1`. `"superposed"`: one run per case with all `T = F` frequencies at once.
    """
    amps = np.array([[scene.amplitude * int(bit) for bit in case] for case in cases])
    w = np.array(scene.frequencies)
    bins = [spectra.frequency_bins(scene, f) for f in w]
    b, f = np.array([b for b, _ in bins], np.int32), np.array([f for _, f in bins])
    if drive == "superposed":
        c = len(cases)
        return np.tile(w, (c, 1)), amps, np.tile(b, (c, 1)), np.tile(f, (c, 1))
    rep = lambda a: np.repeat(a, len(cases))[:, None]
    return rep(w), np.tile(amps, (len(w), 1)), rep(b), rep(f)


def _materials(s, scene: Scene):
    """FIRE and dynamical matrices of materials `s [G, N]` (stiffness fractions), batch-first out."""
    k = physics.stiffness(s.T, scene)
    relaxed = physics.relax_fn(scene)(k)
    relaxed = relaxed._replace(position=jnp.moveaxis(relaxed.position, -1, 0))
    k_first = jax.tree.map(lambda a: jnp.moveaxis(a, -1, 0), k)
    matrices = jax.vmap(spectra.dynamical_matrix_fn(scene))(relaxed.position, k_first)
    return relaxed, matrices


def _runs(scene: Scene, s, r, w, amplitudes, bin0):
    """Driven runs of `G` materials, `R` each, `F` superposed tones: `s [G, N]`, `r [G, N, 2]`,
    `w, bin0 [G, R, F]`, `amplitudes [G, R, 2]`. Returns complex bins `[G, R, F, 2]`, unproven
    contacts, finite and list rebuilds `[G, R]`."""
    g, n_runs = w.shape[:2]
    last = lambda a: jnp.moveaxis(jnp.repeat(a, n_runs, axis=0), 0, -1)  # [G, ...] -> [..., G*R]
    flat = lambda a: jnp.moveaxis(a.reshape((g * n_runs,) + a.shape[2:]), 0, -1)  # [G, R, X] -> [X, G*R]
    out = physics.drive_fn(scene)(last(r), physics.stiffness(last(s), scene), flat(w), flat(amplitudes),
                                  flat(bin0))
    first = lambda a: jnp.moveaxis(a, -1, 0).reshape((g, n_runs) + a.shape[:-1])
    return first(out.bins), first(out.contacts.unproven), first(out.finite), first(out.contacts.rebuilds)


@functools.partial(jax.jit, static_argnums=(1, 2))
def _relax_batch(s: Array, scene: Scene, n_devices: int):
    """FIRE and dynamical matrices of a population `s [G, N]`, split over devices."""
    return _sharded(lambda si: _materials(si, scene), 1, n_devices)(s)


@functools.partial(jax.jit, static_argnums=(5, 6))
def _drive_batch(s, r, w, amplitudes, bin0, scene: Scene, n_devices: int):
    """Driven runs of `M` materials, `R` runs each: `s [M, N]`, `r [M, N, 2]`, `w, bin0 [M, R, F]`,
    `amplitudes [M, R, 2]`; split over devices. Returns what `_runs` returns, with a leading `M`."""
    return _sharded(lambda *a: _runs(scene, *a), 5, n_devices)(s, r, w, amplitudes, bin0)


def _device_count(n_devices: int | None) -> int:
    available = jax.local_device_count()
    if n_devices is None:
        return available
    if not 1 <= n_devices <= available:
        raise ValueError(f"n_devices must be in [1, {available}] (this process's devices), got {n_devices}")
    return n_devices


def relax(genomes, scene: Scene | None = None, n_devices: int | None = None):
    """FIRE for every genome, and the eigenfrequencies `[G, 2N]` at the relaxed states.

    Returns `(Relaxation, eigenfrequencies)` as numpy arrays (positions `[G, N, 2]`; converged, steps,
    residual, unproven `[G]`). FIRE computes the lattice-bond forces only; a material whose moves do not
    prove that no other pair touched is relaxed again with all pairs (its `unproven` stays True, as a
    record). `n_devices`: how many devices to split over (default all).
    """
    scene = Scene() if scene is None else scene
    bits = as_genomes(genomes, scene)
    n_dev = _device_count(n_devices)
    (padded,), g = _pad([bits.astype(scene.dtype)], n_dev)
    relaxed, matrices = jax.tree.map(lambda x: np.array(x[:g]), _relax_batch(padded, scene, n_dev))
    if relaxed.unproven.any():  # FIRE over the lattice bonds could not prove these: all pairs
        (gi,) = np.nonzero(relaxed.unproven)
        (again,), m = _pad([padded[gi]], bucket(len(gi), n_dev))
        exact = jax.tree.map(lambda x: np.asarray(x[:m]),
                             _relax_batch(again, scene.replace(candidate_shells=None), n_dev))
        for field, value in zip(relaxed, exact[0]):
            field[gi] = value
        matrices[gi] = exact[1]
    return relaxed, np.asarray(spectra.eigenfrequencies(matrices))


class Runs(NamedTuple):
    """Driven runs of `G` materials, `R` each: complex DFT bins `[G, R, F, 2]` (two per tone), finite,
    exact_fallback (re-run with all pairs) `[G, R]`, Verlet-list rebuilds `[G, R]` (numpy)."""

    bins: np.ndarray
    finite: np.ndarray
    exact_fallback: np.ndarray
    rebuilds: np.ndarray


def drive(bits: np.ndarray, positions: np.ndarray, w: np.ndarray, amplitudes: np.ndarray, bin0: np.ndarray,
          scene: Scene, n_devices: int | None = None) -> Runs:
    """The same `R` driven runs for each of `G` relaxed materials, with the exact fallback.

    `bits [G, N]`, relaxed `positions [G, N, 2]`; per run the tones `w [R, F]` and their DFT bins
    `bin0 [R, F]`, and the input amplitudes `amplitudes [R, 2]`. Runs the guarded search could not
    prove complete are run again with all pairs, in a second call over those runs only.
    """
    n_dev = _device_count(n_devices)
    (padded, r), g = _pad([np.asarray(bits).astype(scene.dtype), np.asarray(positions)], n_dev)
    tile = lambda a: np.broadcast_to(a, (len(padded),) + a.shape)
    out = _drive_batch(padded, r, tile(w), tile(amplitudes), tile(bin0), scene, n_dev)
    bins, unproven, finite, rebuilds = (np.array(x[:g]) for x in out)
    if unproven.any():
        gi, ri = np.nonzero(unproven)
        m = len(gi)
        args, _ = _pad([padded[gi], r[gi], w[ri, None], amplitudes[ri, None], bin0[ri, None]], bucket(m, n_dev))
        exact = _drive_batch(*args, scene.replace(candidate_shells=None), n_dev)
        bins[gi, ri] = np.asarray(exact[0])[:m, 0]
        finite[gi, ri] = np.asarray(exact[2])[:m, 0]
        rebuilds[gi, ri] = np.asarray(exact[3])[:m, 0]
    return Runs(bins, finite, unproven, rebuilds)


CHUNK = 32  # genomes per device and call: one batch of 500 costs 8% more per genome (benchmarks/scaling.py)


def evaluate(genomes, scene: Scene | None = None, n_devices: int | None = None,
             chunk: int | None = CHUNK) -> Evaluation:
    """Relax, drive and measure every genome; see `Evaluation` for what comes back.

    Args:
      genomes: bits `[G, N]` or `[N]` (1 = stiff), or strings of '0'/'1'.
      scene: the `Scene` (default `Scene()`, the physical preset).
      n_devices: how many devices to split the population over (default all).
      chunk: at most this many genomes per device in one call (the rest in further calls, same
        numbers); None: the whole population in one call.
    """
    scene = Scene() if scene is None else scene
    bits = as_genomes(genomes, scene)
    n_dev = _device_count(n_devices)
    if chunk is not None and len(bits) > chunk * n_dev:
        parts = [evaluate(bits[i:i + chunk * n_dev], scene, n_dev, None) for i in range(0, len(bits), chunk * n_dev)]
        return jax.tree.map(lambda *x: np.concatenate(x), *parts)
    relaxed, freqs = relax(bits, scene, n_dev)
    w, amplitudes, bin0, fraction = drive_plan(scene)
    runs = drive(bits, relaxed.position, w, amplitudes, bin0, scene, n_dev)
    n_freq = len(scene.frequencies)
    g = len(bits)
    out_mag = np.asarray(spectra.interpolate(runs.bins, fraction, scene.window)).reshape(g, n_freq, 3)
    in_mag = np.array([spectra.input_magnitude(scene, wf) for wf in scene.frequencies])
    driven = (amplitudes != 0).sum(-1).reshape(n_freq, 3)
    gains = out_mag / (in_mag[:, None] * driven)
    band = spectra.BandGap(*[np.asarray(x) for x in jax.vmap(spectra.band_gap, (0, None))(
        freqs, scene.spectrum_cutoff)])
    and_ = np.asarray(gates.andness(gains[:, 0]))
    xor_ = np.asarray(gates.xorness(gains[:, -1]))
    finite = runs.finite.all(-1)
    objectives_ok = np.isfinite(and_) & np.isfinite(xor_) & (and_ > 0) & (xor_ > 0)
    valid = np.asarray(relaxed.converged) & finite & objectives_ok
    return Evaluation(bits, and_, xor_, gains, band, np.asarray(freqs), relaxed, finite,
                      runs.exact_fallback.any(-1), runs.rebuilds.reshape(g, n_freq, 3), valid)
