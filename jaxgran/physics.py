"""The soft-disk sheet's dynamics: space, stiffness, energy and forces, relaxation and the driven run.

Every builder here takes a static `Scene` and returns pure functions over arrays, the way jax-md builds
physics from a space: `periodic_x` returns `(displacement_fn, shift_fn)` (a boxed lattice's space is
free), `energy_fn` turns stiffnesses into the total energy (jax-md's `soft_sphere`, alpha
`Scene.contact_exponent`, walls as mirror images),
`force_fn` gives its forces over a static `PairTable`, `fire_fn` returns FIRE as jax-md's
`(init_fn, step_fn)` pair (`descent_fn` the EvoApplications mass model's steepest descent) and
`relax_fn` runs the scene's to the end (`jax.lax.while_loop`). The driven run has the same shape, in
three layers: `drive` returns one velocity-Verlet step and the guard's close as `(init_fn, step_fn,
close_fn)` over a `DriveState`; `drive_loop` returns one guard segment as `(init_fn, segment_fn)` over a
`DriveLoopState` (the step state, the DFT sums, the proven checkpoint): the drive's phases, the steps,
the DFT accumulation, the close and the checkpoint; `drive_fn` is the driver, `scan_segments` over the
transient and the recorded window (`resumed`, `remat`: small wrappers). Which pairs
are computed, the contact records and the proofs that no other pair touched (`close_segment`, linear in
the disks) are `jaxgran.contacts`'s.

Layout: the simulation functions take any number of trailing batch axes `*B` (one per material or
run), positions `[N, 2, *B]`, per-pair values `[P, *B]`. With the batch innermost, every operation of a
step is vectorised over the whole population, and pairs are gathered with static indices:
this is several times faster on a CPU than `vmap` over batch-first arrays. `energy_fn` works on one
material `[N, 2]` (it is differentiated, not stepped). A population held batch-first, one row per
material (`[G, N, 2]`: `evaluation`, the searches), enters and leaves through `batch_last` and
`batch_first`, the one place the two layouts meet.
"""

from __future__ import annotations

import math
from typing import Callable, NamedTuple, Optional

import jax
import jax.numpy as jnp
import numpy as np
from jax_md import energy, space

from jaxgran.contacts import (Contacts, PairTable, all_pairs, candidate_pairs, close_segment, contacts_at, lattice,
                              minimum_image, offset_frame, offset_x, pair_separations, precise_dtype, track,
                              unlisted_pairs, wall_overlaps)
from jaxgran.scene import Scene

Array = jax.Array


# ---- layout and space ----------------------------------------------------------------------------
def batch_last(tree):
    """Every array of `tree` from batch-first `[B, ...]` (a population) to the simulation's `[..., B]`:
    a transpose, numpy or JAX as given."""
    return jax.tree.map(lambda a: a.transpose(tuple(range(1, a.ndim)) + (0,)), tree)


def batch_first(tree):
    """Every array of `tree` from the simulation's `[..., B]` to batch-first `[B, ...]` (`batch_last`'s inverse)."""
    return jax.tree.map(lambda a: a.transpose((a.ndim - 1,) + tuple(range(a.ndim - 1))), tree)


def periodic_x(lx: float) -> tuple[Callable, Callable]:
    """A jax-md space periodic in x and free in y: `(displacement_fn, shift_fn)` over `[..., 2]`.

    Positions are never wrapped; only separations take the minimum image in x.
    """

    def displacement_fn(ra: Array, rb: Array, **unused) -> Array:
        d = ra - rb
        return jnp.stack([minimum_image(d[..., 0], lx), d[..., 1]], axis=-1)

    def shift_fn(r: Array, dr: Array, **unused) -> Array:
        return r + dr

    return displacement_fn, shift_fn


# ---- stiffness -----------------------------------------------------------------------------------
class Stiffness(NamedTuple):
    """Contact stiffnesses: `pair [N, N, *B]` (disk-disk) and `wall [N, *B]` (disk-wall)."""

    pair: Array
    wall: Array


def stiffness(s: Array, scene: Scene) -> Stiffness:
    """Stiffness table of materials with per-disk stiffness fraction `s [N, *B]` of the scene's range
    (0: `k_soft`, 1: `k_stiff`; a disk's stiffness is `k_soft*(1 - s) + k_stiff*s`, exact at 0 and 1).

    Pairs follow `Scene.pair_rule`: "table", the bilinear extension of the 2x2 table (soft-soft
    `k_soft`, stiff-stiff `k_stiff`, mixed `k_mix`; smooth and symmetric in between); "authors", `k_i`
    for equal disks (closer than `Scene.pair_tolerance`; exactly equal at 0) and `k_i k_j/(k_i + k_j)`
    otherwise; "harmonic", `2 k_i k_j/(k_i + k_j)`. At binary
    `s` the three agree when `k_mixed` is None, but for "harmonic"'s mixed pairs (twice the series).
    Walls: each disk's own stiffness, or `Scene.wall_stiffness` for every disk when set.
    """
    s = jnp.asarray(s)
    soft = 1 - s
    k = scene.k_soft * soft + scene.k_stiff * s
    if scene.pair_rule == "table":
        si, sj, ti, tj = s[:, None], s[None, :], soft[:, None], soft[None, :]
        pair = scene.k_soft * ti * tj + scene.k_mix * (si * tj + ti * sj) + scene.k_stiff * si * sj
    else:
        ki, kj = k[:, None], k[None, :]
        series = ki * kj / (ki + kj)
        equal = ki == kj if scene.pair_tolerance == 0 else jnp.abs(ki - kj) < scene.pair_tolerance
        pair = jnp.where(equal, ki, series) if scene.pair_rule == "authors" else 2 * series
    return Stiffness(pair, k if scene.wall_stiffness is None else jnp.full_like(k, scene.wall_stiffness))


def pair_stiffness(k: Stiffness, table: PairTable) -> Array:
    """Stiffness of each pair of `table`, `[P, *B]`."""
    return k.pair[table.i, table.j]


# ---- energy and forces ---------------------------------------------------------------------------
def _pair_energy(distance: Array, k: Array, diameter: float, exponent: float = 2) -> Array:
    """jax-md's `soft_sphere`, `(k/alpha)*(1 - r/D)^alpha` for `r < D`: an integer power at alpha 2 (as
    before), else its masked real power (finite gradients where the pair is apart)."""
    alpha = 2 if exponent == 2 else np.float64(exponent)
    return energy.soft_sphere(distance, sigma=diameter, epsilon=k, alpha=alpha)


def energy_fn(scene: Scene) -> Callable[[Array, Stiffness], Array]:
    """Total potential energy `U(R [N, 2], Stiffness) -> scalar` of one material.

    Disk pairs: jax-md `soft_sphere` (alpha `Scene.contact_exponent`) over every pair, minimum image in
    x when periodic. Walls (the y walls; in a boxed lattice the x walls too): each disk against its
    mirror image in each wall (same law, so `U = (k_w/alpha)*(1 - d/(D/2))^alpha`, `k_w` `Stiffness.wall`).
    """
    displacement = periodic_x(scene.box[0])[0] if scene.periodic else (lambda ra, rb: ra - rb)  # boxed: free
    table = all_pairs(scene.n_disks)
    diameter, exponent = scene.diameter, scene.contact_exponent

    def total_energy(r: Array, k: Stiffness) -> Array:
        dist = space.distance(displacement(r[table.i], r[table.j]))
        walls = sum(_pair_energy(2 * r[:, axis], k.wall, diameter, exponent)
                    + _pair_energy(2 * (scene.box[axis] - r[:, axis]), k.wall, diameter, exponent)
                    for axis in scene.wall_axes)
        return jnp.sum(_pair_energy(dist, pair_stiffness(k, table), diameter, exponent)) + jnp.sum(walls)

    return total_energy


def force_fn(scene: Scene, table: PairTable, once: bool = False) -> Callable:
    """Forces `F(R [N,2,*B], k_pairs [P,*B], k_wall [N,*B], mask [P,*B]|None, frame=None) -> [N,2,*B]`.

    `-grad` of `energy_fn` restricted to the pairs of `table` (where `mask`), written out: each pair
    is computed once, and each disk sums its pairs through the static `table.incidence`. A pair of
    overlap `o = 1 - r/D > 0` pushes with `k*o^(alpha - 1)/D` (alpha `Scene.contact_exponent`; at 2, `k*o/D`
    as written before), a wall with `2*k_w*o^(alpha - 1)/D` (`o = 1 - d/(D/2)`).
    `once`: make XLA keep to that on CPU (`_computed_once`: the paper's sheet's forces 2.4x faster, the
    same values but for the rounding of fused multiply-adds).
    `frame`: a `contacts.Frame` of the same batch: `R` are then offsets from its origin, and each pair's overlap is
    its exact rest overlap less the change `(2 d0.du + du.du) / ((|d0 + du| + |d0|) D)` of separation
    `d0 + du`, so its rounding is that of the offsets, not of the positions.
    """
    diameter = scene.diameter
    incidence, sign = table.incidence, table.sign
    soften = softening(scene.contact_exponent)  # k -> k*o^(alpha - 2) for alpha != 2
    push = lambda o: jnp.maximum(o, 0) if soften is None else jnp.maximum(o, 0) * soften(o)

    def forces(r, k_pairs, k_wall, mask=None, frame=None):
        if frame is None:
            dx, dy = pair_separations(scene, r, table)
            dist = jnp.sqrt(dx * dx + dy * dy)
            overlap = 1 - dist / diameter
            touching = overlap > 0 if mask is None else (overlap > 0) & mask
            k = k_pairs if soften is None else k_pairs * soften(overlap)
            magnitude = jnp.where(touching, k * overlap / (diameter * dist), 0.0)
            walls = wall_overlaps(scene, r)  # [low, high] per wall axis
        else:  # overlap * (|d| + |d0|) * D, with |d| - |d0| = (2 d0.du + du.du) / (|d| + |d0|): one division
            du = r[table.i] - r[table.j]
            rest = frame.pairs  # [P, 4, *B]: x, y, distance, overlap at the origin
            dx, change_x = offset_x(scene, rest[:, 0], du[:, 0])
            dy = rest[:, 1] + du[:, 1]
            dist = jnp.sqrt(dx * dx + dy * dy)
            both = dist + rest[:, 2]
            scaled = rest[:, 3] * diameter * both - (change_x * (rest[:, 0] + dx) + du[:, 1] * (rest[:, 1] + dy))
            touching = scaled > 0 if mask is None else (scaled > 0) & mask
            k = k_pairs if soften is None else k_pairs * soften(scaled / (diameter * both))
            magnitude = jnp.where(touching, k * scaled / (diameter ** 2 * dist * both), 0.0)
            walls = []
            for a, axis in enumerate(scene.wall_axes):
                u = 2 * r[:, axis] / diameter
                walls += [frame.walls[:, 2 * a] - u, frame.walls[:, 2 * a + 1] + u]
        if once:  # the magnitude (a square root and a division) once per pair, not per component
            magnitude = _computed_once(magnitude, r)
        f = jnp.stack([magnitude * dx, magnitude * dy], axis=1)  # on i, from j: [P, 2, *B]
        f = _computed_once(f, r) if once else f
        f = jnp.concatenate([f, jnp.zeros_like(f[:1])])
        s = sign.reshape(sign.shape + (1,) * (f.ndim - 1)).astype(f.dtype)
        total = jnp.sum(f[incidence] * s, axis=1)
        for a, axis in enumerate(scene.wall_axes):
            low, high = walls[2 * a], walls[2 * a + 1]
            total = total.at[:, axis].add(2 * k_wall / diameter * (push(low) - push(high)))
        return total

    return forces


def softening(exponent: float) -> Optional[Callable]:
    """`o -> o^(alpha - 2)` where the overlap `o > 0` (0 elsewhere; finite derivatives everywhere): the
    factor that turns a harmonic contact's force `k*o` into one of exponent `alpha`; None at alpha 2."""
    if exponent == 2:
        return None

    def soften(o: Array) -> Array:
        touching = o > 0
        return jnp.where(touching, jnp.where(touching, o, 1.0) ** (exponent - 2), 0.0)

    return soften


def _computed_once(a: Array, key: Array) -> Array:
    """`a`, computed once before its uses. XLA's CPU fusion copies an elementwise producer into each
    consumer that gathers from it, so `force_fn`'s incidence sum would compute every pair's force (a
    square root and a division) once per disk and component that reads it (on the paper's sheet 180
    slots x 2 components for 78 pairs: 4.6x the work). Fusion does not cross a conditional; both
    branches return `a`, and
    its predicate reads an element of `key`, an input already at hand (not of `a`, which would make its
    producers feed a second consumer)."""
    if a.size == 0 or key.size == 0:
        return a

    def barrier(a):
        return jax.lax.cond(jnp.isnan(key.reshape(-1)[0]), lambda a: a + 0, lambda a: a, a)

    return jax.lax.platform_dependent(a, cpu=barrier, default=lambda a: a)


# ---- FIRE relaxation -----------------------------------------------------------------------------
class FireState(NamedTuple):
    """State of FIRE minimisations of a batch of materials (`fire_fn`'s `step_fn` maps it to the next).

    position, velocity, force: `[N, 2, *B]`, the force at `position` (unit masses: it is also the
      acceleration).
    dt, alpha: `[*B]`, FIRE's time step and velocity mixing.
    positive_run, uphill_run, step: int `[*B]`, the steps with `P = v.F > 0` in a row, with `P <= 0` in
      a row, and all steps so far.
    residual: `[*B]`, the L1 norm of `force` (converged below `Scene.fire_tol`).
    k_pairs: `[P, *B]`, k_wall: `[N, *B]`, the material: the stiffness of each pair of the force table,
      and of each disk against the walls.
    contacts: the `Contacts` record built at the start (`reference`, `[N, 2, *B]`) and never rebuilt:
      in gecco2022 the authors' list (`mask`) and `unproven` where a pair outside the table is on it;
      `max_move2` `[N, *B]` is the square of each disk's largest distance from `reference` so far.
    """

    position: Array
    velocity: Array
    force: Array
    dt: Array
    alpha: Array
    positive_run: Array
    uphill_run: Array
    step: Array
    residual: Array
    k_pairs: Array
    k_wall: Array
    contacts: Contacts


class Relaxation(NamedTuple):
    """Result of a relaxation (FIRE or steepest descent): positions `[N, 2, *B]`; converged, steps, L1
    force residual and `unproven` (a pair outside the computed table may have touched: re-run with all
    pairs) `[*B]`."""

    position: Array
    converged: Array
    steps: Array
    residual: Array
    unproven: Array


def _relaxation_start(scene: Scene, k: Stiffness, r0, table: PairTable, others, forces) -> tuple:
    """What a relaxation starts from: positions `r0 [N, 2, *B]` (default the ideal lattice) in the
    scene's dtype, the contact record there (`contacts_at`: in gecco2022 the authors' list, kept for the
    whole relaxation), the stiffness of each pair of `table` and of each disk against the walls, and
    the forces at `r0`."""
    dtype = jnp.dtype(scene.dtype)
    batch = k.wall.shape[1:]
    if r0 is None:
        r0 = jnp.broadcast_to(jnp.asarray(lattice(scene), dtype).reshape((-1, 2) + (1,) * len(batch)),
                              k.wall.shape[:1] + (2,) + batch)
    r0 = jnp.asarray(r0, dtype)
    contacts = contacts_at(scene, r0, table, others)
    k_pairs, k_wall = pair_stiffness(k, table).astype(dtype), k.wall.astype(dtype)
    return r0, contacts, k_pairs, k_wall, forces(r0, k_pairs, k_wall, contacts.mask)


def fire_fn(scene: Scene, table: Optional[PairTable] = None) -> tuple[Callable, Callable]:
    """The authors' FIRE, jax-md style (`minimize.fire_descent`): `(init_fn, step_fn)`.

    FIRE: Bitzek, Koskinen, Gaehler, Moseler and Gumbsch, Phys. Rev. Lett. 97, 170201 (2006), in the
    authors' variant: masses ignored, velocity-Verlet half steps, on `P = v.F <= 0` after the first
    `fire_n_delay` steps the step shrinks (not below `fire_dt_min_ratio*dt0`), alpha resets, positions
    back up by `v*dt/2` and velocities are zeroed; the parameters are the `Scene`'s `fire_*` fields.
    Forces are computed over the pairs of `table` (default `candidate_pairs(scene)`).

    - `init_fn(k: Stiffness, r0=None) -> FireState`: at rest at `r0 [N, 2, *B]` (default the ideal
      lattice, for the batch of `k.pair [N, N, *B]`, `k.wall [N, *B]`). In gecco2022 it builds the
      authors' Verlet list there (pairs closer than `verlet_cutoff*D`, kept for the whole run) over
      `table`, and marks `contacts.unproven` where a pair outside `table` is on it too.
    - `step_fn(state: FireState) -> FireState`: one FIRE step of every material still running
      (`fire_running`); the others come back unchanged, so a batch can be stepped past its end.

    Both are pure and jittable; `relax_fn` is `init_fn`, then `step_fn` in a `jax.lax.while_loop`, then
    `relaxation`. A Python loop of the jitted `step_fn` gives its numbers bit for bit; inside another
    compiled loop (`jax.lax.scan`, to record states) XLA fuses the step differently: the same to rounding.
    """
    dtype = jnp.dtype(scene.dtype)
    table = candidate_pairs(scene) if table is None else table
    others = unlisted_pairs(scene, table)
    forces = force_fn(scene, table)
    dt0 = scene.fire_dt_initial
    dt_max, dt_min = dt0 * scene.fire_dt_max_ratio, dt0 * scene.fire_dt_min_ratio
    tol = scene.fire_tol
    l1 = lambda f: jnp.sum(jnp.abs(f), axis=(0, 1))
    norm = lambda a: jnp.sqrt(jnp.sum(a * a, axis=(0, 1)))

    def init_fn(k: Stiffness, r0: Optional[Array] = None) -> FireState:
        batch = k.wall.shape[1:]
        r0, contacts, k_pairs, k_wall, f0 = _relaxation_start(scene, k, r0, table, others, forces)
        zero = jnp.zeros(batch, jnp.int32)
        full = lambda v: jnp.full(batch, v, dtype)
        return FireState(r0, jnp.zeros_like(r0), f0, full(dt0), full(scene.fire_alpha_start), zero, zero, zero,
                         l1(f0), k_pairs, k_wall, contacts)

    def step_fn(s: FireState) -> FireState:
        x, v, f, dt, alpha = s.position, s.velocity, s.force, s.dt, s.alpha
        downhill = jnp.sum(v * f, axis=(0, 1)) > 0
        positive_run = jnp.where(downhill, s.positive_run + 1, 0)
        uphill_run = jnp.where(downhill, 0, s.uphill_run + 1)
        speed_up = downhill & (positive_run > scene.fire_n_delay)
        restart = ~downhill & (s.step >= scene.fire_n_delay)
        shrink = restart & (dt * scene.fire_f_dec >= dt_min)
        dt = jnp.where(speed_up, jnp.minimum(dt * scene.fire_f_inc, dt_max),
                       jnp.where(shrink, dt * scene.fire_f_dec, dt))
        alpha = jnp.where(speed_up, alpha * scene.fire_f_alpha, jnp.where(restart, scene.fire_alpha_start, alpha))
        x = jnp.where(restart, x - v * dt / 2, x)
        v = jnp.where(restart, 0.0, v)
        v = v + f * dt / 2
        f_norm = norm(f)
        mix = jnp.where(f_norm > 0, norm(v) / jnp.where(f_norm > 0, f_norm, 1), 0)
        v = (1 - alpha) * v + alpha * mix * f
        x = x + v * dt
        f = forces(x, s.k_pairs, s.k_wall, s.contacts.mask)
        residual = l1(f)
        v = jnp.where(residual < tol, v, v + f * dt / 2)
        c = s.contacts
        moved = c._replace(max_move2=jnp.maximum(c.max_move2, jnp.sum((x - c.reference) ** 2, axis=1)))
        new = s._replace(position=x, velocity=v, force=f, dt=dt, alpha=alpha, positive_run=positive_run,
                         uphill_run=uphill_run, step=s.step + 1, residual=residual, contacts=moved)
        go = fire_running(scene, s)
        return jax.tree.map(lambda a, b: jnp.where(go, a, b), new, s)

    return init_fn, step_fn


def fire_running(scene: Scene, state: FireState) -> Array:
    """bool `[*B]`: the materials FIRE still steps (not converged, fewer than `fire_max_uphill` steps
    with `P <= 0` in a row, fewer than `fire_max_steps` steps)."""
    return ((state.residual >= scene.fire_tol) & (state.uphill_run < scene.fire_max_uphill)
            & (state.step < scene.fire_max_steps))


class DescentState(NamedTuple):
    """State of steepest-descent relaxations of a batch (`descent_fn`): `position`, `force` at it
    `[N, 2, *B]`; `step`, int `[*B]`, the moves so far; `residual`, the L1 norm of `force`; `done`,
    bool `[*B]`, the last move started below `Scene.fire_tol`; `k_pairs`, `k_wall`, `mass` `[N, *B]`
    (each disk's) the material; `contacts` as in `FireState`."""

    position: Array
    force: Array
    step: Array
    residual: Array
    done: Array
    k_pairs: Array
    k_wall: Array
    mass: Array
    contacts: Contacts


def descent_fn(scene: Scene, table: Optional[PairTable] = None) -> tuple[Callable, Callable]:
    """The EvoApplications 2022 mass model's steepest descent (`MD_YFixed_ConstV_SP_SD_2`), jax-md style:
    `(init_fn, step_fn)`. Each step moves every disk by `descent_rate * F/m * dt`, `dt = D/40`, `F` the
    forces at the start of the step, and stops after the move whose forces' L1 norm was below
    `Scene.fire_tol` (their 1e-11), or after `Scene.descent_steps` moves (their 1e5), as theirs does.

    - `init_fn(k: Stiffness, mass [N, *B] | None = None, r0=None) -> DescentState`: at `r0` (default
      the ideal lattice), each disk of mass `mass` (default `Scene.mass`); contacts as `fire_fn`'s.
    - `step_fn(state) -> DescentState`: one move of every material still running (`descent_running`).
    """
    dtype = jnp.dtype(scene.dtype)
    table = candidate_pairs(scene) if table is None else table
    others = unlisted_pairs(scene, table)
    forces = force_fn(scene, table)
    rate = scene.descent_rate * (scene.diameter / 40)
    l1 = lambda f: jnp.sum(jnp.abs(f), axis=(0, 1))

    def init_fn(k: Stiffness, mass: Optional[Array] = None, r0: Optional[Array] = None) -> DescentState:
        batch = k.wall.shape[1:]
        r0, contacts, k_pairs, k_wall, f0 = _relaxation_start(scene, k, r0, table, others, forces)
        mass = jnp.full(k.wall.shape, scene.mass, dtype) if mass is None else jnp.asarray(mass, dtype)
        return DescentState(r0, f0, jnp.zeros(batch, jnp.int32), l1(f0), jnp.zeros(batch, bool), k_pairs, k_wall,
                            mass, contacts)

    def step_fn(s: DescentState) -> DescentState:
        x = s.position + rate * s.force / s.mass[:, None]
        f = forces(x, s.k_pairs, s.k_wall, s.contacts.mask)
        c = s.contacts
        moved = c._replace(max_move2=jnp.maximum(c.max_move2, jnp.sum((x - c.reference) ** 2, axis=1)))
        new = s._replace(position=x, force=f, step=s.step + 1, residual=l1(f), done=s.residual < scene.fire_tol,
                         contacts=moved)
        go = descent_running(scene, s)
        return jax.tree.map(lambda a, b: jnp.where(go, a, b), new, s)

    return init_fn, step_fn


def descent_running(scene: Scene, state: DescentState) -> Array:
    """bool `[*B]`: the materials the steepest descent still moves (not done, fewer than
    `Scene.descent_steps` moves)."""
    return ~state.done & (state.step < scene.descent_steps)


def relaxation(scene: Scene, state, table: Optional[PairTable] = None) -> Relaxation:
    """The `Relaxation` of a FIRE or steepest-descent state (`fire_fn` or `descent_fn` over `table`,
    default `candidate_pairs(scene)`).

    Converged: FIRE's residual below `Scene.fire_tol`, or the descent stopped on it (`done`). Unproven:
    in gecco2022, a pair outside `table` was on the authors' list; in the physical model, the largest
    moves from the start do not prove that no such pair came within reach (`close_segment`).
    """
    table = candidate_pairs(scene) if table is None else table
    others = unlisted_pairs(scene, table)
    unproven = state.contacts.unproven
    if scene.contact_model == "physical" and len(others.i):
        unproven = close_segment(scene, others, state.contacts, state.contacts.reference).unproven
    converged = state.done if isinstance(state, DescentState) else state.residual < scene.fire_tol
    return Relaxation(state.position, converged, state.step, state.residual, unproven)


def relax_fn(scene: Scene) -> Callable[..., Relaxation]:
    """The scene's relaxation (`Scene.relaxation`: FIRE, `fire_fn`, which ignores masses as the authors'
    does; or the steepest descent, `descent_fn`) from the ideal lattice to the end:
    `relax(Stiffness, mass [N, *B] | None = None) -> Relaxation`.

    Contacts: in gecco2022 the authors' list, built once at the lattice and never rebuilt. In the
    physical model every pair touches if it overlaps; the forces are computed over
    `candidate_pairs(scene)` only, and at the end the largest moves from the lattice prove that no other
    pair came within reach (`unproven` where they do not; `candidate_shells=None` computes all pairs).
    Each material stops on its own (`fire_running`: converged, `fire_max_uphill` uphill steps in a row,
    or `fire_max_steps`; `descent_running`); the loop ends when all have stopped.
    """
    if scene.relaxation == "fire":
        init_fn, step_fn = fire_fn(scene)
        start, running = (lambda k, mass: init_fn(k)), fire_running
    else:
        start, step_fn = descent_fn(scene)
        running = descent_running

    def relax(k: Stiffness, mass: Optional[Array] = None) -> Relaxation:
        final = jax.lax.while_loop(lambda s: jnp.any(running(scene, s)), step_fn, start(k, mass))
        return relaxation(scene, final)

    return relax


# ---- driven run ----------------------------------------------------------------------------------
RESOLUTION = 10.0  # `DriveResult.resolved`: the output's spectrum spans this many roundings eps*D


class DriveState(NamedTuple):
    """Driven runs after a step (`drive`): `position`, each disk's offset (displacement) from its rest
    position `r0`, velocity and acceleration, `[N, 2, *B]` in `Scene.dtype`, and the contact record (its
    positions as the force computation sees them: offsets in a `Frame`, else absolute)."""

    position: Array
    velocity: Array
    acceleration: Array
    contacts: Contacts


class DriveCheckpoint(NamedTuple):
    """Driven runs at the end of their last guard segment that the proof covered (`drive_fn`), to resume
    from over a wider table: the same numbers as running that table from the start, in fewer steps.

    step: int `[*B]`, the next step to run (a segment's start; 0: the run's start).
    position, velocity, acceleration: `[N, 2, *B]`, `DriveState`'s.
    sums: `[F, 2, 2, *B]`, the DFT sums so far (`DriveLoopState.sums`).
    rebuilds: int `[*B]`, gecco2022's list rebuilds so far; built: `[N, 2, *B]`, the positions (as the
      forces see them) of the list's last build (None in the physical model).
    """

    step: Array
    position: Array
    velocity: Array
    acceleration: Array
    sums: Array
    rebuilds: Array
    built: Optional[Array]


class DriveFns(NamedTuple):
    """The functions of a driven run (`drive`): `init_fn, step_fn, close_fn = drive(...)`."""

    init_fn: Callable
    step_fn: Callable
    close_fn: Callable


def drive(scene: Scene, r0: Array, k: Stiffness, amplitudes: Array, offsets: Optional[bool] = None,
          ports: Optional[Array] = None, mass: Optional[Array] = None) -> DriveFns:
    """Driven velocity-Verlet runs (docs/protocol.md, section 4) of materials `k` at rest at `r0 [N, 2, *B]`.

    jax-md style (`simulate.nve`): pure, jittable functions of a `DriveState`.
    - `init_fn(u0=None, checkpoint=None) -> DriveState`: at rest, displaced from `r0` by `u0 [N, 2, *B]`
      (default none; the input disks stay at `r0`), with a fresh contact record; or at a
      `DriveCheckpoint`'s state, with a record over this table as its run had it there (gecco2022: the
      list over this table at the checkpoint's last build).
    - `step_fn(state, signal [*B]) -> DriveState`: one step: `x += v*dt + a_old*dt^2/2`; the driven
      disks `ports [P, *B]` (default the scene's `input_disks + source_disks`, the same for every run) to
      `r0 + amplitudes*signal` along `Scene.drive_axis` and to `r0` in the other axis (`amplitudes
      [P, *B]`, one per port; 0 holds the disk at rest);
      forces at `x` over `candidate_pairs(scene)`, `a = (F - s*u - drag*v_old)/m` (`m`: each disk's
      `mass [N, *B]`, default `Scene.mass`; `s*u`: the on-site springs, `s = 4*Scene.tether/D^2` times
      each disk's displacement `u` from `r0`, none at tether 0); `v += (a_old + a)*dt/2`.
      Step `n` driven by `sum_f sin(w_f*n*dt)` is the paper's protocol (`drive_fn`).
    - `close_fn(state) -> DriveState`: ends a segment of the contact guard (`close_segment`, with a
      partial table; else the identity): in both contact models it proves that no pair outside the table
      touched, so none could feel a force (in gecco2022 a pair feels one if it touches and is on the
      authors' list; over all pairs, the same sums with zeros between). `contacts.unproven` covers the
      steps up to the last close: `drive_fn` closes one every `Scene.guard_interval` steps and at the end.

    offsets: compute forces from the displacements and the rest separations and wall overlaps of `r0`,
    exact (a `Frame`: float64, then cast), so that float32 resolves displacements far below its
    resolution of the positions; False: from the absolute positions `r0 + displacement` in the working
    dtype (the plain path). Default: offsets in float32 only. In float64 the two agree to about 1e-13 on
    regular runs at the paper's amplitude, and the plain path reads a third of the memory per pair: as
    fast on the paper's sheet, 1.5x faster on 20x24 (benchmarks/profile_drive.py).
    """
    dtype = jnp.dtype(scene.dtype)
    offsets = dtype != jnp.float64 if offsets is None else offsets
    table = candidate_pairs(scene)
    others = unlisted_pairs(scene, table)
    forces = force_fn(scene, table, once=True)
    guarded = len(others.i) > 0
    dt, drag = scene.time_step, scene.drag
    spring = 4 * scene.tether / scene.diameter ** 2
    origin = jnp.asarray(r0, precise_dtype(dtype))
    frame = offset_frame(scene, origin, table, others, dtype) if offsets else None
    base = None if offsets else origin.astype(dtype)
    seen = (lambda u: u) if offsets else (lambda u: base + u)  # the positions the forces see
    amplitudes = jnp.asarray(amplitudes, dtype)
    pattern = jnp.zeros(origin.shape, dtype)  # each port's amplitude along the drive axis, zero elsewhere
    if ports is None:  # static ports: a constant mask
        is_input = np.zeros((scene.n_disks, 2) + (1,) * (origin.ndim - 2), bool)
        is_input[list(scene.input_disks + scene.source_disks)] = True
        for j, i in enumerate(scene.input_disks + scene.source_disks):
            pattern = pattern.at[i, scene.axis].set(amplitudes[j])
    else:  # one port list per run: one-hot over the disks, [N, P, *B]
        disks = jnp.arange(scene.n_disks).reshape((-1, 1) + (1,) * (origin.ndim - 2))
        hot = disks == jnp.asarray(ports)[None]
        is_input = jnp.broadcast_to(jnp.any(hot, axis=1)[:, None], origin.shape)
        pattern = pattern.at[:, scene.axis].set(jnp.sum(jnp.where(hot, amplitudes[None], 0), axis=1))
    k_pairs, k_wall = pair_stiffness(k, table).astype(dtype), k.wall.astype(dtype)
    mass = scene.mass if mass is None else jnp.asarray(mass, dtype)[:, None]

    def init_fn(u0: Optional[Array] = None, checkpoint: Optional[DriveCheckpoint] = None) -> DriveState:
        if checkpoint is not None:  # a record as at the segment's close: reference here, no move since
            built = seen(checkpoint.position) if checkpoint.built is None else checkpoint.built
            c = contacts_at(scene, built, table, frame=frame)
            c = c._replace(reference=seen(checkpoint.position), rebuilds=checkpoint.rebuilds)
            return DriveState(checkpoint.position, checkpoint.velocity, checkpoint.acceleration, c)
        u = jnp.zeros(origin.shape, dtype) if u0 is None else jnp.where(is_input, 0, jnp.asarray(u0, dtype))
        zero = jnp.zeros_like(u)
        return DriveState(u, zero, zero, contacts_at(scene, seen(u), table, frame=frame))

    def step_fn(state: DriveState, signal: Array) -> DriveState:
        u, v, a_old, c = state
        u = u + v * dt + a_old * (dt * dt / 2)
        u = jnp.where(is_input, pattern * signal, u)
        x = seen(u)
        c = track(scene, c, x, table, frame)
        f = forces(x, k_pairs, k_wall, c.mask, frame)
        a = ((f - spring * u if scene.tether else f) - drag * v) / mass
        return DriveState(u, v + (a_old + a) * (dt / 2), a, c)

    def close_fn(state: DriveState) -> DriveState:
        if not guarded:
            return state
        c = close_segment(scene, others, state.contacts, seen(state.position), frame)
        return state._replace(contacts=c)

    return DriveFns(init_fn, step_fn, close_fn)


class DriveLoopState(NamedTuple):
    """Driven runs at the end of a guard segment (`drive_loop`'s `segment_fn` maps it to the next).

    state: the `DriveState` after the segment's last step, its guard closed.
    sums: `[F, 2, 2, *B]`, the output's DFT over the recorded steps so far at each tone's two bins:
      the real and imaginary parts of `sum_n x_n exp(-i*phase_n)` (in float64 where enabled).
    proven: with a partial table, the `DriveCheckpoint` at the end of the last segment the proof covered
      (the run's start before any); None over all pairs.
    """

    state: DriveState
    sums: Array
    proven: Optional[DriveCheckpoint]


class Phases(NamedTuple):
    """The drive's phases at `M` steps `n` (`phases_at`): `tone_sin`, `tone_cos` `[M, F, *B]`, sine and
    cosine of each tone's `w*n*dt`; `dft_cos`, `dft_sin` `[M, F, 2, *B]`, cosine and sine of the DFT's
    `2*pi*b*(n - record_start)/window` at each tone's two bins `b`. Without the leading axis: one step's."""

    tone_sin: Array
    tone_cos: Array
    dft_cos: Array
    dft_sin: Array


def phases_at(scene: Scene, w: Array, bins: Array, n: Array) -> Phases:
    """`Phases` at the steps `n [M]` of tones `w [F, *B]` and DFT bins `bins [F, 2, *B]`, in float64
    where enabled (the DFT's phase reduced modulo the window first, exactly, in integers)."""
    precise = precise_dtype(jnp.dtype(scene.dtype))
    tone = w * n.reshape((-1,) + (1,) * w.ndim).astype(precise) * scene.time_step
    dft = (2 * math.pi / scene.window) * ((bins * (n.reshape((-1,) + (1,) * bins.ndim) - scene.record_start))
                                          % scene.window)
    dft = dft.astype(precise)
    return Phases(jnp.sin(tone), jnp.cos(tone), jnp.cos(dft), jnp.sin(dft))


def drive_loop(scene: Scene, r0: Array, k: Stiffness, w: Array, amplitudes: Array, bin0: Array,
               ports: Optional[Array] = None, mass: Optional[Array] = None, record: bool = False,
               direct_phases: bool = False, offsets: Optional[bool] = None) -> tuple[Callable, Callable]:
    """The driven runs of `drive_fn` as guard segments over a `DriveLoopState`: `(init_fn, segment_fn)`.

    Arguments as `drive_fn`'s run's and `drive`'s: rest positions `r0 [N, 2, *B]`, materials `k`, tones
    `w [F, *B]`, `amplitudes [P, *B]`, the tones' lower DFT bins `bin0 [F, *B]`, driven disks `ports [P, *B]`
    and masses `mass [N, *B]` (None: the scene's).

    - `init_fn(u0=None, resume=None) -> DriveLoopState`: `drive`'s state displaced by `u0 [N, 2, *B]`
      (default none), no sums, and with a partial table a checkpoint at step 0; or the state, sums and
      checkpoint of a `DriveCheckpoint` `resume` (in the scene's dtypes: `checkpoint_of`).
    - `segment_fn(loop, n0, length, recording) -> (loop, trace)`: the `length` (static) steps from step
      `n0` (an int array scalar) of `drive`'s `step_fn`, step `n` driven by `sum_f sin(w_f*n*dt)`; where
      `recording` (static), each step's output coordinate along the drive axis `x_n` (the displacement
      of `Scene.output_disk`) is added into the sums with the DFT phase `2*pi*b*(n - record_start)/window`
      of each bin `b` of `bin0, bin0 + 1`. Then the guard's `close_fn`, and with a partial table the
      checkpoint moves to the segment's end in each run the proof still covers. `trace [length, *B]`:
      the output disk's position along the drive axis at each step where `record` and `recording`,
      else None.

    Phases: every phase at step `n0 + j` is the one at `n0` (sin and cos once per segment) advanced by
    the one of the offset `j` (sin and cos tabulated once, for `j < guard_interval`), by
    `sin(a + b) = sin a cos b + cos a sin b`: a few roundings from the direct value at every step, with
    no recurrence to drift. The segment's DFT sums are taken at the offsets' phases and rotated by the
    anchor's into the totals at its end. `direct_phases=True` takes sin and cos of every step's phases
    instead (anchors at phase zero; the reference path).
    """
    dtype = jnp.dtype(scene.dtype)
    precise = precise_dtype(dtype)
    out, axis, start = scene.output_disk, scene.axis, scene.record_start
    guarded = scene.candidate_shells is not None  # a partial table: checkpoints where its proof holds
    init_state, step_fn, close_fn = drive(scene, r0, k, amplitudes, offsets, ports, mass)
    origin_out = jnp.asarray(r0, precise)[out, axis]
    w = jnp.asarray(w, precise)
    bins = jnp.stack([bin0, bin0 + 1], axis=1)  # [F, 2, *B]
    offset = jnp.arange(scene.guard_interval)  # tones from step 0, the DFT from record_start: the offsets' phases
    table = None if direct_phases else Phases(*(phases_at(scene, w, bins, offset)[:2]
                                                + phases_at(scene, w, bins, offset + start)[2:]))

    def segment_phases(n0: Array, length: int) -> tuple[Phases, Phases]:
        """`(anchor, rows)`: the phases at step `n0` and of the offsets of the segment's `length` steps."""
        if direct_phases:  # anchors at phase zero, the rows every step's own
            tone, dft = jnp.zeros(w.shape, precise), jnp.zeros(bins.shape, precise)
            return Phases(tone, tone + 1, dft + 1, dft), phases_at(scene, w, bins, n0 + jnp.arange(length))
        return Phases(*(a[0] for a in phases_at(scene, w, bins, n0[None]))), Phases(*(a[:length] for a in table))

    def init_fn(u0: Optional[Array] = None, resume: Optional[DriveCheckpoint] = None) -> DriveLoopState:
        if resume is not None:
            return DriveLoopState(init_state(checkpoint=resume), jnp.asarray(resume.sums, precise),
                                  resume if guarded else None)
        state, sums = init_state(u0), jnp.zeros(bins.shape[:2] + (2,) + w.shape[1:], precise)
        return DriveLoopState(state, sums, _checkpoint(state, sums, 0) if guarded else None)

    def segment_fn(loop: DriveLoopState, n0: Array, length: int, recording: bool):
        anchor, rows = segment_phases(n0, length)

        def step(inner: tuple[DriveState, Array], row: Phases):
            """One step, and its output's term in the segment's sums `part [F, 2, 2, *B]` (offsets' phases)."""
            state, part = inner
            signal = jnp.sum(anchor.tone_sin * row.tone_cos + anchor.tone_cos * row.tone_sin, axis=0)
            state = step_fn(state, signal.astype(dtype))
            x_out = state.position[out, axis]
            if recording:
                part = part + x_out.astype(precise) * jnp.stack([row.dft_cos, row.dft_sin], axis=2)
            trace = (origin_out + x_out).astype(dtype) if record and recording else None
            return (state, part), trace

        (state, part), trace = jax.lax.scan(step, (loop.state, jnp.zeros_like(loop.sums)), rows)
        sums = loop.sums
        if recording:  # sum x cos(a + b) = cos a sum x cos b - sin a sum x sin b, and sin likewise
            cos_sum, sin_sum = part[:, :, 0], part[:, :, 1]
            sums = sums + jnp.stack([anchor.dft_cos * cos_sum - anchor.dft_sin * sin_sum,
                                     -(anchor.dft_sin * cos_sum + anchor.dft_cos * sin_sum)], axis=2)
        state = close_fn(state)
        proven = loop.proven
        if guarded:  # the proof holds so far (`unproven` stays set once set): a checkpoint here
            here = _checkpoint(state, sums, n0 + length)
            proven = jax.tree.map(lambda a, b: jnp.where(state.contacts.unproven, b, a), here, proven)
        return DriveLoopState(state, sums, proven), trace

    return init_fn, segment_fn


def _checkpoint(state: DriveState, sums: Array, step) -> DriveCheckpoint:
    """The `DriveCheckpoint` of runs in `state` with DFT sums `sums [F, 2, 2, *B]` before step `step`."""
    c = state.contacts
    return DriveCheckpoint(jnp.full(sums.shape[3:], step, jnp.int32), state.position, state.velocity,
                           state.acceleration, sums, c.rebuilds, c.built)


def checkpoint_of(resume: DriveCheckpoint, scene: Scene) -> DriveCheckpoint:
    """`resume`'s arrays in the dtypes of `scene`'s runs (steps and rebuilds int32, sums in float64 where
    enabled, the state in `Scene.dtype`)."""
    dtype = jnp.dtype(scene.dtype)
    types = (jnp.int32, dtype, dtype, dtype, precise_dtype(dtype), jnp.int32, dtype)
    return DriveCheckpoint(*(None if a is None else jnp.asarray(a, d) for a, d in zip(resume, types)))


def resumed(segment_fn: Callable, step: Array) -> Callable:
    """`segment_fn` for runs resumed at `step [*B]` (their checkpoints'): each run advances in the
    segments from its step on and stays as it is in those before; a segment no run needs is skipped
    (`jax.lax.cond`). No trace."""

    def segment_from(loop: DriveLoopState, n0: Array, length: int, recording: bool):
        active = n0 >= step

        def advance(loop):
            new, _ = segment_fn(loop, n0, length, recording)
            return jax.tree.map(lambda a, b: jnp.where(active, a, b), new, loop)

        return jax.lax.cond(jnp.any(active), advance, lambda loop: loop, loop), None

    return segment_from


def scan_segments(segment_fn: Callable, loop: DriveLoopState, first: int, last: int, recording: bool, seg: int,
                  remat: Optional[int] = None) -> tuple[DriveLoopState, Optional[Array]]:
    """Steps `first` to `last` (static) of `segment_fn` in `jax.lax.scan`, in segments of `seg` steps from
    `first` and one of the `(last - first) % seg` left. `remat`: scan groups of `remat // seg` segments,
    each a `jax.checkpoint` (the backward pass keeps one state per group). Returns `(loop, trace)`, the
    segments' traces joined `[last - first, *B]` (None where they are None)."""
    full, tail = divmod(last - first, seg)
    body = lambda loop, n0: segment_fn(loop, n0, seg, recording)
    starts = first + seg * jnp.arange(full)
    if remat is None:
        loop, trace = jax.lax.scan(body, loop, starts)
    else:
        group = jax.checkpoint(lambda loop, n0s: jax.lax.scan(body, loop, n0s))
        loop, trace = jax.lax.scan(group, loop, starts.reshape(-1, remat // seg))
    traces = [] if trace is None else [trace.reshape((-1,) + loop.sums.shape[3:])]
    if tail:
        loop, last_trace = segment_fn(loop, jnp.asarray(first + full * seg), tail, recording)
        traces += [] if last_trace is None else [last_trace]
    return loop, jnp.concatenate(traces) if traces else None


class DriveResult(NamedTuple):
    """Driven runs: the two DFT bins around each drive frequency (complex `[F, 2, *B]`), the contact
    record (positions as `DriveState`'s), positions and velocities (`[N, 2, *B]`) at the end, whether
    each run stayed finite and whether its dtype resolved its output (`[*B]`), and the output disk's x
    over the recorded window (`[window, *B]`, when asked for), and with a partial table the
    `DriveCheckpoint` at the end of the last segment the proof covered (the end, for a proven run).

    Resolved: the output's spectrum at the larger bin is at least `RESOLUTION` roundings `eps*D` of a
    separation near contact, 1.3e-7 in float32 (float64: any nonzero output). Measured on the paper's
    sheet, float32 against float64 from the same rest state: gains within 1.5e-3 (worst) and 1e-4
    (median) just above it, 3e-5 and 4e-6 ten to a hundred times above it; drives below about 1e-6 D leave
    most float32 outputs unresolved, with errors of percent."""

    bins: Array
    contacts: Contacts
    position: Array
    velocity: Array
    finite: Array
    resolved: Array
    record: Optional[Array]
    proven: Optional[DriveCheckpoint]


def drive_result(scene: Scene, r0: Array, loop: DriveLoopState, record: Optional[Array] = None) -> DriveResult:
    """The `DriveResult` of runs from rest positions `r0 [N, 2, *B]` at their end `loop`, with the output
    disk's `record [window, *B]` (or None)."""
    dtype = jnp.dtype(scene.dtype)
    x, v, sums = loop.state.position, loop.state.velocity, loop.sums
    finite = (jnp.all(jnp.isfinite(x), axis=(0, 1)) & jnp.all(jnp.isfinite(v), axis=(0, 1))
              & jnp.all(jnp.isfinite(sums), axis=(0, 1, 2)))
    spectrum = jnp.max(jnp.hypot(sums[:, :, 0], sums[:, :, 1]), axis=(0, 1)) / scene.window
    resolved = spectrum >= RESOLUTION * jnp.finfo(dtype).eps * scene.diameter
    position = (jnp.asarray(r0, precise_dtype(dtype)) + x).astype(dtype)
    bins = (sums[:, :, 0] + 1j * sums[:, :, 1]).astype(jnp.result_type(dtype, jnp.complex64))
    return DriveResult(bins, loop.state.contacts, position, v, finite, resolved, record, loop.proven)


def drive_fn(scene: Scene, record: bool = False, remat: Optional[int] = None, direct_phases: bool = False,
             offsets: Optional[bool] = None) -> Callable:
    """Driven velocity-Verlet runs exactly as docs/protocol.md section 4, with `F` superposed tones:
    `drive_loop`'s guard segments, scanned over the transient and then the recorded window.

    Returns `run(r0 [N,2,*B], k: Stiffness, w [F,*B], amplitudes [P,*B], bin0 [F,*B], u0=None,
    ports=None, mass=None, resume=None) -> DriveResult` (`mass [N, *B]`: each disk's, see `drive`). The driven disks
    (`ports [P, *B]`, default the scene's, see `drive`) follow `r0 + amplitudes * sum_f sin(w_f*n*dt)` along the drive axis (clamped in the other):
    `F = 1` is the paper's single-frequency drive, `F > 1` the superposed drive of the half adder. The
    DFT of the output disk's coordinate along the drive axis is accumulated over the recorded window at integer bins `bin0` and
    `bin0 + 1` of each tone. `u0 [N, 2, *B]` starts the disks that far from `r0` (the input disks
    excepted); None and zeros give the same numbers, bit for bit. Forces come from
    `candidate_pairs(scene)` (and the authors' Verlet list in gecco2022); with a partial table,
    `contacts.unproven` says where `close_segment` could not prove it complete.

    The steps run in segments of `Scene.guard_interval` (`drive_loop`), each ended by the guard's proof.
    Every phase (tone `w*n*dt`, DFT `2*pi*b*(n - record_start)/window`) is the one at its segment's start
    advanced by the tabulated one of the step's offset in it, by `sin(a + b)`: a few roundings from the
    direct value at every step, with no recurrence to drift; each segment's DFT sums are rotated into
    the totals at its end, in float64 where enabled. `direct_phases=True` takes sin and cos of every
    step's phases instead (the reference path). `offsets`: see `drive`.

    `resume`: a `DriveCheckpoint` of these runs (`DriveResult.proven` over a narrower table): each run
    continues from its checkpoint's step, over this scene's table (no record, no remat). A segment
    that no run of the batch needs is skipped. The runs' steps up to there are the checkpoint run's,
    which its proof showed felt no force from a pair outside its table, so the same as over this one;
    the state is carried over, bit for bit (tests/test_drive.py).

    `remat`: for reverse-mode gradients, scan over groups of `remat` steps, each a `jax.checkpoint`:
    the backward pass keeps one state per group and recomputes one group at a time (memory per run
    ~ `steps/remat + remat` states instead of `steps`; one extra forward pass of compute).
    """
    seg = scene.guard_interval
    if remat is not None and (remat < 1 or remat % seg or scene.record_start % remat or scene.window % remat):
        raise ValueError(f"remat must be a positive divisor of record_start ({scene.record_start}) and of the "
                         f"window ({scene.window}), and a multiple of guard_interval ({seg}), got {remat!r}")

    def run(r0, k: Stiffness, w, amplitudes, bin0, u0=None, ports=None, mass=None, resume=None) -> DriveResult:
        if resume is not None and (record or remat is not None):
            raise ValueError("resume: a resumed run keeps no record and no remat; build drive_fn without them")
        resume = None if resume is None else checkpoint_of(resume, scene)
        init_fn, segment_fn = drive_loop(scene, r0, k, w, amplitudes, bin0, ports, mass, record, direct_phases,
                                         offsets)
        loop = init_fn(u0, resume)
        segment_fn = segment_fn if resume is None else resumed(segment_fn, resume.step)
        loop, _ = scan_segments(segment_fn, loop, 0, scene.record_start, False, seg, remat)  # the transient
        loop, trace = scan_segments(segment_fn, loop, scene.record_start, scene.steps, True, seg, remat)
        return drive_result(scene, r0, loop, trace)

    return run
