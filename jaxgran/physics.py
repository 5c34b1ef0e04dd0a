"""The soft-disk sheet: lattice, space, energy, contacts, FIRE relaxation and the driven run.

Every builder here takes a static `Scene` and returns pure functions over arrays, the way jax-md builds
physics from a space: `periodic_x` returns `(displacement_fn, shift_fn)`, `energy_fn` and `force_fn`
turn stiffnesses into an energy and forces, `relax_fn` returns a FIRE program (`jax.lax.while_loop`)
and `drive_fn` the driven velocity-Verlet run (`jax.lax.scan`). All of them work on one material and
are batched with `jax.vmap`.

Shapes: `N` disks, positions `[N, 2]`; contact candidates `[N, K]`.
"""

from __future__ import annotations

import math
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax_md import energy, space

from jaxgran.scene import Scene

Array = jax.Array


# ---- lattice and space ---------------------------------------------------------------------------
def lattice(scene: Scene) -> np.ndarray:
    """Ideal hexagonal lattice, float64 `[N, 2]`; disk `i = row*cols + col`, row 0 at the bottom."""
    rows, cols = np.divmod(np.arange(scene.n_disks), scene.cols)
    x = cols * scene.d0 + np.where(rows % 2 == 1, scene.d0 / 2, 0.0)
    y = rows * math.sqrt(3) / 2 * scene.d0 + scene.d0 / 2
    return np.stack([x, y], axis=-1)


def periodic_x(lx: float) -> tuple[Callable, Callable]:
    """A jax-md space periodic in x (minimum image `dx - round(dx/lx)*lx`) and free in y.

    Returns `(displacement_fn, shift_fn)`; positions are never wrapped.
    """

    def displacement_fn(ra: Array, rb: Array, **unused) -> Array:
        d = ra - rb
        return d.at[..., 0].set(d[..., 0] - jnp.round(d[..., 0] / lx) * lx)

    def shift_fn(r: Array, dr: Array, **unused) -> Array:
        return r + dr

    return displacement_fn, shift_fn


# ---- stiffness -----------------------------------------------------------------------------------
class Stiffness(NamedTuple):
    """Contact stiffnesses of one material: `pair [N, N]` (disk-disk) and `wall [N]` (disk-wall)."""

    pair: Array
    wall: Array


def stiffness(s: Array, scene: Scene) -> Stiffness:
    """Stiffness table of a material with per-disk stiffness fraction `s` `[N]` (1 = stiff, 0 = soft).

    Pairs follow the bilinear extension of the 2x2 table (soft-soft `k_soft`, stiff-stiff `k_stiff`,
    mixed `k_mix`), walls the linear one: exact at binary `s`, smooth and symmetric in between.
    """
    s = jnp.asarray(s)
    soft = 1 - s
    pair = (scene.k_soft * soft[:, None] * soft[None, :]
            + scene.k_mix * (s[:, None] * soft[None, :] + soft[:, None] * s[None, :])
            + scene.k_stiff * s[:, None] * s[None, :])
    wall = scene.k_soft * soft + scene.k_stiff * s
    return Stiffness(pair, wall)


# ---- energy and forces ---------------------------------------------------------------------------
def _pair_energy(dr: Array, k: Array, diameter: float) -> Array:
    """Soft-sphere (alpha 2) energy of one pair with displacement `dr [2]`."""
    return energy.soft_sphere(space.distance(dr), sigma=diameter, epsilon=k, alpha=2)


def _wall_energy(y: Array, k: Array, diameter: float, ly: float) -> Array:
    """Energy of one disk at height `y` with both walls: each wall acts as the disk's mirror image."""
    return _pair_energy(jnp.stack([0.0 * y, 2 * y]), k, diameter) + _pair_energy(
        jnp.stack([0.0 * y, 2 * (ly - y)]), k, diameter)


def all_pairs(n: int) -> np.ndarray:
    """Candidate table holding every other disk: int `[n, n-1]`."""
    idx = np.arange(n)
    return np.stack([np.delete(idx, i) for i in idx])


def energy_fn(scene: Scene) -> Callable[[Array, Stiffness], Array]:
    """Total potential energy `U(R [N, 2], Stiffness) -> scalar` over all pairs and both walls."""
    displacement, _ = periodic_x(scene.box[0])
    idx = all_pairs(scene.n_disks)
    diameter, ly = scene.diameter, scene.box[1]
    pair = jax.vmap(jax.vmap(_pair_energy, (0, 0, None)), (0, 0, None))
    wall = jax.vmap(_wall_energy, (0, 0, None, None))

    def total_energy(r: Array, k: Stiffness) -> Array:
        dr = displacement(r[:, None, :], r[idx])
        k_rows = jnp.take_along_axis(k.pair, jnp.asarray(idx), axis=1)
        return 0.5 * jnp.sum(pair(dr, k_rows, diameter)) + jnp.sum(wall(r[:, 1], k.wall, diameter, ly))

    return total_energy


def force_fn(scene: Scene) -> Callable[[Array, Array, Array, Array, Array], Array]:
    """Forces `F(R [N,2], idx [N,K], mask [N,K], k_rows [N,K], k_wall [N]) -> [N, 2]`.

    Disk `i` feels the pairs `(i, idx[i, k])` where `mask[i, k]`, with stiffness `k_rows[i, k]`, and
    the walls. Each row is summed on its own (no scatter), so the table need not be symmetric.
    """
    displacement, _ = periodic_x(scene.box[0])
    diameter, ly = scene.diameter, scene.box[1]
    pair_force = jax.vmap(jax.vmap(jax.grad(lambda dr, k: -_pair_energy(dr, k, diameter))))
    wall_force = jax.vmap(jax.grad(lambda y, k: -_wall_energy(y, k, diameter, ly)))

    def forces(r, idx, mask, k_rows, k_wall):
        f = pair_force(displacement(r[:, None, :], r[idx]), k_rows)
        f = jnp.sum(jnp.where(mask[..., None], f, 0.0), axis=1)
        return f.at[:, 1].add(wall_force(r[:, 1], k_wall))

    return forces


# ---- contact candidates --------------------------------------------------------------------------
class Contacts(NamedTuple):
    """Which pairs are computed, and what proves the others stayed apart.

    idx: int `[N, K]`, the candidate partners of each disk.
    mask: bool `[N, K]`, candidates that feel forces (the gecco2022 Verlet list; all true otherwise).
    reference: `[N, 2]`, positions when the table was built.
    max_move: `[N]`, the largest displacement of each disk since that build (physical model: relative
      to the mean displacement of all disks, which no distance depends on).
    rebuilds: int, number of list rebuilds (gecco2022 driven runs).
    """

    idx: Array
    mask: Array
    reference: Array
    max_move: Array
    rebuilds: Array


def _distances(scene: Scene, r: Array, idx: Array) -> Array:
    displacement, _ = periodic_x(scene.box[0])
    return space.distance(displacement(r[:, None, :], r[idx]))


def verlet_list(scene: Scene, r: Array) -> Contacts:
    """The authors' list built at `r`: all pairs closer than `verlet_cutoff*D` (minimum image)."""
    idx = jnp.asarray(all_pairs(scene.n_disks))
    mask = _distances(scene, r, idx) < scene.verlet_cutoff * scene.diameter
    return Contacts(idx, mask, r, jnp.zeros(scene.n_disks, r.dtype), jnp.zeros((), jnp.int32))


def nearest_candidates(scene: Scene, r: Array) -> Contacts:
    """Each disk's `neighbours_per_disk` nearest disks at `r` (all others if it is None)."""
    idx = jnp.asarray(all_pairs(scene.n_disks))
    if scene.neighbours_per_disk is not None:
        order = jnp.argsort(_distances(scene, r, idx), axis=1)[:, : scene.neighbours_per_disk]
        idx = jnp.take_along_axis(idx, order, axis=1)
    return Contacts(idx, jnp.ones(idx.shape, bool), r, jnp.zeros(scene.n_disks, r.dtype),
                    jnp.zeros((), jnp.int32))


def track(scene: Scene, c: Contacts, r: Array) -> Contacts:
    """Update the contact record after a move to `r`; the gecco2022 list rebuilds after a skin's move."""
    u = r - c.reference
    if scene.contact_model != "gecco2022":  # distances ignore a common shift: measure from the mean
        move = jnp.linalg.norm(u - jnp.mean(u, axis=0), axis=-1)
        return c._replace(max_move=jnp.maximum(c.max_move, move))
    move = jnp.linalg.norm(u, axis=-1)
    rebuild = jnp.max(move) >= scene.verlet_skin * scene.diameter
    fresh = verlet_list(scene, r)
    pick = lambda new, old: jnp.where(rebuild, new, old)
    return Contacts(c.idx, pick(fresh.mask, c.mask), pick(r, c.reference),
                    pick(fresh.max_move, jnp.maximum(c.max_move, move)), c.rebuilds + rebuild)


def unproven_contact(scene: Scene, c: Contacts) -> Array:
    """True when some pair outside `c.idx` may have touched since `c.reference` (bool scalar).

    With `u_i(t)` a disk's displacement and `c(t)` the mean displacement, `|r_ij(t)| >= |r_ij(ref)|
    - |u_i - c| - |u_j - c|` (triangle inequality), so a pair `(i, j)` not in row `i` stayed apart if
    `|r_ij(ref)| - max_move_i - max_move_j > D`: that proves row `i`'s force complete for the run.
    """
    n = scene.n_disks
    everyone = jnp.asarray(all_pairs(n))
    gap = _distances(scene, c.reference, everyone) - c.max_move[:, None] - c.max_move[everyone]
    listed = jnp.any(everyone[:, :, None] == c.idx[:, None, :], axis=-1)
    margin = scene.diameter * (1 + 1e-9)
    return jnp.any(~listed & (gap <= margin))


# ---- FIRE relaxation -----------------------------------------------------------------------------
class FireState(NamedTuple):
    """State of one FIRE minimisation (positions and forces `[N, 2]`, scalars otherwise)."""

    position: Array
    velocity: Array
    force: Array
    dt: Array
    alpha: Array
    positive_run: Array
    uphill_run: Array
    step: Array
    residual: Array


class Relaxation(NamedTuple):
    """Result of FIRE for one material: positions `[N, 2]`, and the report."""

    position: Array
    converged: Array
    steps: Array
    residual: Array


def relax_fn(scene: Scene) -> Callable[[Stiffness], Relaxation]:
    """The authors' FIRE (SPEC.md section 3) from the ideal lattice: `relax(Stiffness) -> Relaxation`.

    Contacts: all pairs in the physical model; in gecco2022 the list built once at the lattice.
    """
    dtype = jnp.dtype(scene.dtype)
    forces = force_fn(scene)
    r0 = jnp.asarray(lattice(scene), dtype)
    if scene.contact_model == "gecco2022":
        contacts = verlet_list(scene, r0)
    else:
        contacts = nearest_candidates(scene.replace(neighbours_per_disk=None), r0)
    dt0 = scene.fire_dt_initial
    dt_max, dt_min = dt0 * scene.fire_dt_max_ratio, dt0 * scene.fire_dt_min_ratio
    tol = scene.fire_tol

    def relax(k: Stiffness) -> Relaxation:
        k_rows = jnp.take_along_axis(k.pair, contacts.idx, axis=1).astype(dtype)
        k_wall = k.wall.astype(dtype)
        f_of = lambda r: forces(r, contacts.idx, contacts.mask, k_rows, k_wall)
        f0 = f_of(r0)
        zero = jnp.zeros((), jnp.int32)
        state = FireState(r0, jnp.zeros_like(r0), f0, jnp.asarray(dt0, dtype),
                          jnp.asarray(scene.fire_alpha_start, dtype), zero, zero, zero,
                          jnp.sum(jnp.abs(f0)))

        def running(s: FireState):
            return ((s.residual >= tol) & (s.uphill_run < scene.fire_max_uphill)
                    & (s.step < scene.fire_max_steps))

        def fire_step(s: FireState) -> FireState:
            x, v, f, dt, alpha = s.position, s.velocity, s.force, s.dt, s.alpha
            power = jnp.sum(v * f)
            downhill = power > 0
            positive_run = jnp.where(downhill, s.positive_run + 1, 0)
            uphill_run = jnp.where(downhill, 0, s.uphill_run + 1)
            speed_up = downhill & (positive_run > scene.fire_n_delay)
            restart = ~downhill & (s.step >= scene.fire_n_delay)
            shrink = restart & (dt * scene.fire_f_dec >= dt_min)
            dt = jnp.where(speed_up, jnp.minimum(dt * scene.fire_f_inc, dt_max),
                           jnp.where(shrink, dt * scene.fire_f_dec, dt))
            alpha = jnp.where(speed_up, alpha * scene.fire_f_alpha,
                              jnp.where(restart, scene.fire_alpha_start, alpha))
            x = jnp.where(restart, x - v * dt / 2, x)
            v = jnp.where(restart, 0.0, v)
            v = v + f * dt / 2
            f_norm = jnp.linalg.norm(f)
            mix = jnp.where(f_norm > 0, jnp.linalg.norm(v) / jnp.where(f_norm > 0, f_norm, 1), 0)
            v = (1 - alpha) * v + alpha * mix * f
            x = x + v * dt
            f = f_of(x)
            residual = jnp.sum(jnp.abs(f))
            v = jnp.where(residual < tol, v, v + f * dt / 2)
            return FireState(x, v, f, dt, alpha, positive_run, uphill_run, s.step + 1, residual)

        final = jax.lax.while_loop(running, fire_step, state)
        return Relaxation(final.position, final.residual < tol, final.step, final.residual)

    return relax


# ---- driven run ----------------------------------------------------------------------------------
class DriveResult(NamedTuple):
    """One driven run: the two DFT bins around the drive frequency (complex `[2]`), the contact
    record at the end, whether the run stayed finite, and the output record `[window]` if asked."""

    bins: Array
    contacts: Contacts
    finite: Array
    record: Array


def drive_fn(scene: Scene, record: bool = False) -> Callable:
    """Driven velocity-Verlet run exactly as SPEC.md section 4.

    Returns `run(r0 [N,2], k: Stiffness, contacts: Contacts, w, amplitudes [2], bin0) -> DriveResult`:
    the input disks follow `r0 + amplitudes*sin(w*n*dt)` in x; the DFT of the output disk's x is
    accumulated over the recorded window at integer bins `bin0` and `bin0 + 1`.
    """
    dtype = jnp.dtype(scene.dtype)
    forces = force_fn(scene)
    dt, drag, mass = scene.time_step, scene.drag, scene.mass
    inputs, out = jnp.asarray(scene.input_disks), scene.output_disk
    window = scene.window

    def run(r0, k: Stiffness, contacts: Contacts, w, amplitudes, bin0) -> DriveResult:
        r0 = r0.astype(dtype)
        k_rows = jnp.take_along_axis(k.pair, contacts.idx, axis=1).astype(dtype)
        k_wall = k.wall.astype(dtype)
        x_in, y_in = r0[inputs, 0], r0[inputs, 1]
        amplitudes = amplitudes.astype(dtype)
        bins = jnp.stack([bin0, bin0 + 1])
        x_out0 = r0[out, 0]

        def step(carry, n, recording):
            x, v, a_old, c, acc = carry
            x = x + v * dt + a_old * (dt * dt / 2)
            x = x.at[inputs, 0].set(x_in + amplitudes * jnp.sin(w * n * dt))
            x = x.at[inputs, 1].set(y_in)
            c = track(scene, c, x)
            a = (forces(x, c.idx, c.mask, k_rows, k_wall) - drag * v) / mass
            v = v + (a_old + a) * (dt / 2)
            if recording:  # the mean only enters bin 0, so the rest position is taken out
                phase = (2 * math.pi / window) * ((bins * (n - scene.record_start)) % window).astype(dtype)
                acc = acc + (x[out, 0] - x_out0) * jnp.stack([jnp.cos(phase), -jnp.sin(phase)])
            return (x, v, a, c, acc), (x[out, 0] if record and recording else None)

        carry = (r0, jnp.zeros_like(r0), jnp.zeros_like(r0), contacts, jnp.zeros((2, 2), dtype))
        carry, _ = jax.lax.scan(lambda cr, n: step(cr, n, False), carry, jnp.arange(scene.record_start))
        carry, trace = jax.lax.scan(lambda cr, n: step(cr, n, True), carry,
                                    jnp.arange(scene.record_start, scene.steps))
        x, v, _, c, acc = carry
        finite = jnp.all(jnp.isfinite(x)) & jnp.all(jnp.isfinite(v)) & jnp.all(jnp.isfinite(acc))
        trace = trace if record else jnp.zeros((0,), dtype)
        return DriveResult(acc[0] + 1j * acc[1], c, finite, trace)

    return run
