"""The soft-disk sheet: lattice, space, energy, contacts, FIRE relaxation and the driven run.

Every builder here takes a static `Scene` and returns pure functions over arrays, the way jax-md builds
physics from a space: `periodic_x` returns `(displacement_fn, shift_fn)`, `energy_fn` turns
stiffnesses into the total energy (jax-md's `soft_sphere`, alpha 2, walls as mirror images),
`force_fn` gives its forces over a static `PairTable`, `relax_fn` returns a FIRE program
(`jax.lax.while_loop`) and `drive_fn` the driven velocity-Verlet run (`jax.lax.scan`).

Layout: the simulation functions take any number of trailing batch axes `*B` (one per material or
run), positions `[N, 2, *B]`, per-pair values `[P, *B]`. With the batch innermost, every operation of a
step is vectorised over the whole population, and pairs are gathered with static indices:
this is several times faster on a CPU than `vmap` over batch-first arrays. `energy_fn` works on one
material `[N, 2]` (it is differentiated, not stepped).
"""

from __future__ import annotations

import math
from typing import Callable, NamedTuple, Optional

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


def minimum_image(dx: Array, lx: float) -> Array:
    """Periodic x separation, the authors' way: `dx - round(dx/lx)*lx`."""
    return dx - jnp.round(dx / lx) * lx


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
    """Stiffness table of materials with per-disk stiffness fraction `s [N, *B]` (1 stiff, 0 soft).

    Pairs follow the bilinear extension of the 2x2 table (soft-soft `k_soft`, stiff-stiff `k_stiff`,
    mixed `k_mix`), walls the linear one: exact at binary `s`, smooth and symmetric in between.
    """
    s = jnp.asarray(s)
    soft = 1 - s
    si, sj, ti, tj = s[:, None], s[None, :], soft[:, None], soft[None, :]
    pair = scene.k_soft * ti * tj + scene.k_mix * (si * tj + ti * sj) + scene.k_stiff * si * sj
    return Stiffness(pair, scene.k_soft * soft + scene.k_stiff * s)


# ---- pair tables ---------------------------------------------------------------------------------
class PairTable(NamedTuple):
    """A static set of `P` disk pairs and, for each disk, the pairs it belongs to.

    i, j: int `[P]`, the two disks of each pair (`i < j`).
    incidence: int `[N, M]`, the pairs of each disk (padded with `P`, a pair that feels nothing).
    sign: `[N, M]`, +1 where the disk is the pair's `i`, -1 where it is `j`, 0 for padding.
    """

    i: np.ndarray
    j: np.ndarray
    incidence: np.ndarray
    sign: np.ndarray


def pair_table(pairs: np.ndarray, n: int) -> PairTable:
    """The `PairTable` of pairs `[P, 2]` among `n` disks (each disk lists the pairs where it is `i`,
    then those where it is `j`, in pair order)."""
    pairs = np.sort(np.asarray(pairs, dtype=int).reshape(-1, 2), axis=1)
    p = len(pairs)
    disk = np.concatenate([pairs[:, 0], pairs[:, 1]])
    order = np.argsort(disk, kind="stable")
    counts = np.bincount(disk, minlength=n)
    slot = np.arange(2 * p) - (np.cumsum(counts) - counts)[disk[order]]
    incidence = np.full((n, max(1, counts.max(initial=0))), p)
    sign = np.zeros(incidence.shape)
    incidence[disk[order], slot] = np.tile(np.arange(p), 2)[order]
    sign[disk[order], slot] = np.repeat([1.0, -1.0], p)[order]
    return PairTable(pairs[:, 0], pairs[:, 1], incidence, sign)


def all_pairs(n: int) -> PairTable:
    """Every pair of `n` disks."""
    return pair_table(np.stack(np.triu_indices(n, 1), axis=1), n)


def lattice_shells(scene: Scene, shells: int) -> np.ndarray:
    """Pairs `[P, 2]` of lattice sites at most `shells` neighbour shells apart (1: the 78 contacts
    of the ideal lattice; 2: also the second neighbours, at `sqrt(3)*d0`)."""
    r = lattice(scene)
    i, j = np.triu_indices(scene.n_disks, 1)
    d = r[i] - r[j]
    d[:, 0] -= np.round(d[:, 0] / scene.box[0]) * scene.box[0]
    dist = np.round(np.hypot(d[:, 0], d[:, 1]) / scene.d0, 6)
    radius = np.unique(dist)[min(shells, len(np.unique(dist))) - 1]
    return np.stack([i, j], axis=1)[dist <= radius]


def candidate_pairs(scene: Scene) -> PairTable:
    """The pairs whose forces the driven runs compute.

    `candidate_shells=None`: every pair. Otherwise the lattice pairs within `candidate_shells`
    neighbour shells, a shortcut proven complete during every run: in the physical model by
    `close_segment`, in gecco2022 at every build of the authors' list (no other pair was listed).
    """
    if scene.candidate_shells is None:
        return all_pairs(scene.n_disks)
    return pair_table(lattice_shells(scene, scene.candidate_shells), scene.n_disks)


def pair_stiffness(k: Stiffness, table: PairTable) -> Array:
    """Stiffness of each pair of `table`, `[P, *B]`."""
    return k.pair[table.i, table.j]


# ---- energy and forces ---------------------------------------------------------------------------
def _pair_energy(distance: Array, k: Array, diameter: float) -> Array:
    return energy.soft_sphere(distance, sigma=diameter, epsilon=k, alpha=2)


def energy_fn(scene: Scene) -> Callable[[Array, Stiffness], Array]:
    """Total potential energy `U(R [N, 2], Stiffness) -> scalar` of one material.

    Disk pairs: jax-md `soft_sphere` (alpha 2) over every pair, minimum image in x. Walls: each disk
    against its mirror image in each wall (same law, so `U = 0.5*k_i*(1 - d/(D/2))^2`).
    """
    displacement, _ = periodic_x(scene.box[0])
    table = all_pairs(scene.n_disks)
    diameter, ly = scene.diameter, scene.box[1]

    def total_energy(r: Array, k: Stiffness) -> Array:
        dist = space.distance(displacement(r[table.i], r[table.j]))
        y = r[:, 1]
        walls = _pair_energy(2 * y, k.wall, diameter) + _pair_energy(2 * (ly - y), k.wall, diameter)
        return jnp.sum(_pair_energy(dist, pair_stiffness(k, table), diameter)) + jnp.sum(walls)

    return total_energy


def _separations(scene: Scene, r: Array, table: PairTable) -> tuple[Array, Array]:
    """`(dx, dy)` `[P, *B]` from each pair's `j` to its `i`, positions `r [N, 2, *B]`."""
    d = r[table.i] - r[table.j]
    return minimum_image(d[:, 0], scene.box[0]), d[:, 1]


def pair_distances(scene: Scene, r: Array, table: PairTable) -> Array:
    """Minimum-image distance of each pair of `table`, `[P, *B]`, positions `r [N, 2, *B]`."""
    return jnp.hypot(*_separations(scene, r, table))


def force_fn(scene: Scene, table: PairTable) -> Callable:
    """Forces `F(R [N,2,*B], k_pairs [P,*B], k_wall [N,*B], mask [P,*B]|None) -> [N,2,*B]`.

    `-grad` of `energy_fn` restricted to the pairs of `table` (where `mask`), written out: each pair
    is computed once, and each disk sums its pairs through the static `table.incidence`.
    """
    ly, diameter = scene.box[1], scene.diameter
    incidence, sign = table.incidence, table.sign

    def forces(r, k_pairs, k_wall, mask=None):
        dx, dy = _separations(scene, r, table)
        dist = jnp.sqrt(dx * dx + dy * dy)
        overlap = 1 - dist / diameter
        touching = overlap > 0 if mask is None else (overlap > 0) & mask
        magnitude = jnp.where(touching, k_pairs * overlap / (diameter * dist), 0.0)
        f = jnp.stack([magnitude * dx, magnitude * dy], axis=1)  # on i, from j: [P, 2, *B]
        f = jnp.concatenate([f, jnp.zeros_like(f[:1])])
        s = sign.reshape(sign.shape + (1,) * (f.ndim - 1)).astype(f.dtype)
        total = jnp.sum(f[incidence] * s, axis=1)
        y = r[:, 1]
        bottom, top = 1 - 2 * y / diameter, 1 - 2 * (ly - y) / diameter
        wall = 2 * k_wall / diameter * (jnp.maximum(bottom, 0) - jnp.maximum(top, 0))
        return total.at[:, 1].add(wall)

    return forces


# ---- contact records -----------------------------------------------------------------------------
class Contacts(NamedTuple):
    """Which candidate pairs feel forces, and what proves the others stayed apart.

    mask: bool `[P, *B]`, the gecco2022 Verlet list over the candidate pairs (None: every candidate).
    reference: `[N, 2, *B]`, positions when the record was built.
    max_move: `[N, *B]`, the largest displacement of each disk since that build (physical model:
      relative to the mean displacement of all disks, which no distance depends on).
    rebuilds: int `[*B]`, Verlet-list rebuilds (gecco2022).
    unproven: bool `[*B]`, a pair outside the candidate table may have touched (physical model) or
      entered the Verlet list (gecco2022).
    """

    mask: Optional[Array]
    reference: Array
    max_move: Array
    rebuilds: Array
    unproven: Array


def contacts_at(scene: Scene, r: Array, table: PairTable, others: Optional[PairTable] = None) -> Contacts:
    """A fresh record at `r [N, 2, *B]` for the pairs of `table`: in gecco2022 the authors' list (pairs
    closer than `verlet_cutoff*D`), and `unproven` where a pair of `others` (outside `table`) is that
    close too; every pair of `table` in the physical model."""
    batch = r.shape[2:]
    mask, unproven = None, jnp.zeros(batch, bool)
    if scene.contact_model == "gecco2022":
        cutoff = scene.verlet_cutoff * scene.diameter
        mask = pair_distances(scene, r, table) < cutoff
        if others is not None and len(others.i):
            unproven = jnp.any(pair_distances(scene, r, others) < cutoff, axis=0)
    return Contacts(mask, r, jnp.zeros(r.shape[:1] + batch, r.dtype), jnp.zeros(batch, jnp.int32), unproven)


def track(scene: Scene, c: Contacts, r: Array, table: PairTable, others: PairTable) -> Contacts:
    """Update the record after a move to `r`; the gecco2022 list rebuilds after a whole skin's move
    (computed only in the steps where some run of the batch rebuilds)."""
    u = r - c.reference
    if scene.contact_model != "gecco2022":
        move = jnp.linalg.norm(u - jnp.mean(u, axis=0), axis=1)
        return c._replace(max_move=jnp.maximum(c.max_move, move))
    move = jnp.linalg.norm(u, axis=1)
    rebuild = jnp.max(move, axis=0) >= scene.verlet_skin * scene.diameter

    def rebuilt(c: Contacts) -> Contacts:
        fresh = contacts_at(scene, r, table, others)
        return Contacts(jnp.where(rebuild, fresh.mask, c.mask), jnp.where(rebuild, r, c.reference),
                        c.max_move, c.rebuilds + rebuild, c.unproven | (rebuild & fresh.unproven))

    return jax.lax.cond(jnp.any(rebuild), rebuilt, lambda c: c, c)


def unlisted_pairs(scene: Scene, table: PairTable) -> PairTable:
    """Every pair that `table` leaves out."""
    listed = set(zip(table.i.tolist(), table.j.tolist()))
    everyone = all_pairs(scene.n_disks)
    rest = [(a, b) for a, b in zip(everyone.i.tolist(), everyone.j.tolist()) if (a, b) not in listed]
    return pair_table(np.array(rest, dtype=int).reshape(-1, 2), scene.n_disks)


def close_segment(scene: Scene, others: PairTable, c: Contacts, r: Array) -> Contacts:
    """End a guard segment at positions `r`: prove that no pair of `others` (those the force
    computation leaves out) touched since `c.reference`, and start the next segment at `r`.

    With `u_i(t)` a disk's displacement and `m(t)` the mean displacement, `|r_ij(t)| >= |r_ij(ref)|
    - |u_i - m| - |u_j - m|` (triangle inequality), so a pair stayed apart if
    `|r_ij(ref)| - max_move_i - max_move_j > D`. Short segments (`Scene.guard_interval` steps) keep
    `max_move` small, so the proof rarely fails where no contact was missed.
    """
    gap = pair_distances(scene, c.reference, others) - c.max_move[others.i] - c.max_move[others.j]
    missed = jnp.any(gap <= scene.diameter * (1 + 1e-9), axis=0)
    return Contacts(c.mask, r, jnp.zeros_like(c.max_move), c.rebuilds, c.unproven | missed)


# ---- FIRE relaxation -----------------------------------------------------------------------------
class FireState(NamedTuple):
    """State of FIRE minimisations: positions, velocities, forces `[N, 2, *B]`, each disk's largest
    move from the lattice `[N, *B]`, the rest `[*B]`."""

    position: Array
    velocity: Array
    force: Array
    max_move: Array
    dt: Array
    alpha: Array
    positive_run: Array
    uphill_run: Array
    step: Array
    residual: Array


class Relaxation(NamedTuple):
    """Result of FIRE: positions `[N, 2, *B]`; converged, steps, L1 force residual and `unproven` (a pair
    outside the computed table may have touched: re-run with all pairs) `[*B]`."""

    position: Array
    converged: Array
    steps: Array
    residual: Array
    unproven: Array


def relax_fn(scene: Scene) -> Callable[[Stiffness], Relaxation]:
    """The authors' FIRE (SPEC.md section 3) from the ideal lattice: `relax(Stiffness) -> Relaxation`.

    Contacts: in gecco2022 the authors' list, the lattice bonds, built once and never rebuilt. In the
    physical model every pair touches if it overlaps; the forces are computed over
    `candidate_pairs(scene)` only, and at the end the largest moves from the lattice prove that no other
    pair came within reach (`unproven` where they do not; `candidate_shells=None` computes all pairs).
    Each material stops on its own (converged, 2000 uphill steps in a row, or `fire_max_steps`); the
    loop ends when all have stopped.
    """
    dtype = jnp.dtype(scene.dtype)
    table = candidate_pairs(scene)
    others = unlisted_pairs(scene, table)
    forces = force_fn(scene, table)
    dt0 = scene.fire_dt_initial
    dt_max, dt_min = dt0 * scene.fire_dt_max_ratio, dt0 * scene.fire_dt_min_ratio
    tol = scene.fire_tol

    def relax(k: Stiffness) -> Relaxation:
        batch = k.wall.shape[1:]
        r0 = jnp.broadcast_to(jnp.asarray(lattice(scene), dtype).reshape((-1, 2) + (1,) * len(batch)),
                              k.wall.shape[:1] + (2,) + batch)
        mask = contacts_at(scene, r0, table).mask
        k_pairs, k_wall = pair_stiffness(k, table).astype(dtype), k.wall.astype(dtype)
        f_of = lambda r: forces(r, k_pairs, k_wall, mask)
        l1 = lambda f: jnp.sum(jnp.abs(f), axis=(0, 1))
        norm = lambda a: jnp.sqrt(jnp.sum(a * a, axis=(0, 1)))
        f0 = f_of(r0)
        zero = jnp.zeros(batch, jnp.int32)
        full = lambda v: jnp.full(batch, v, dtype)
        state = FireState(r0, jnp.zeros_like(r0), f0, jnp.zeros_like(r0[:, 0]), full(dt0),
                          full(scene.fire_alpha_start), zero, zero, zero, l1(f0))

        def running(s: FireState) -> Array:
            return ((s.residual >= tol) & (s.uphill_run < scene.fire_max_uphill)
                    & (s.step < scene.fire_max_steps))

        def fire_step(s: FireState) -> FireState:
            x, v, f, dt, alpha = s.position, s.velocity, s.force, s.dt, s.alpha
            downhill = jnp.sum(v * f, axis=(0, 1)) > 0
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
            f_norm = norm(f)
            mix = jnp.where(f_norm > 0, norm(v) / jnp.where(f_norm > 0, f_norm, 1), 0)
            v = (1 - alpha) * v + alpha * mix * f
            x = x + v * dt
            f = f_of(x)
            residual = l1(f)
            v = jnp.where(residual < tol, v, v + f * dt / 2)
            max_move = jnp.maximum(s.max_move, jnp.linalg.norm(x - r0, axis=1))
            new = FireState(x, v, f, max_move, dt, alpha, positive_run, uphill_run, s.step + 1, residual)
            go = running(s)
            return jax.tree.map(lambda a, b: jnp.where(go, a, b), new, s)

        final = jax.lax.while_loop(lambda s: jnp.any(running(s)), fire_step, state)
        unproven = jnp.zeros(batch, bool)
        if scene.contact_model == "physical" and len(others.i):
            missed = Contacts(None, r0, final.max_move, None, unproven)
            unproven = close_segment(scene, others, missed, r0).unproven
        return Relaxation(final.position, final.residual < tol, final.step, final.residual, unproven)

    return relax


# ---- driven run ----------------------------------------------------------------------------------
class DriveResult(NamedTuple):
    """Driven runs: the two DFT bins around each drive frequency (complex `[F, 2, *B]`), the contact
    record, positions and velocities (`[N, 2, *B]`) at the end, whether each run stayed finite
    (`[*B]`), and the output disk's x over the recorded window (`[window, *B]`, when asked for)."""

    bins: Array
    contacts: Contacts
    position: Array
    velocity: Array
    finite: Array
    record: Optional[Array]


def drive_fn(scene: Scene, record: bool = False, remat: Optional[int] = None) -> Callable:
    """Driven velocity-Verlet runs exactly as SPEC.md section 4, with `F` superposed tones.

    Returns `run(r0 [N,2,*B], k: Stiffness, w [F,*B], amplitudes [2,*B], bin0 [F,*B]) -> DriveResult`.
    The input disks follow `r0 + amplitudes * sum_f sin(w_f*n*dt)` in x (clamped in y): `F = 1` is the
    paper's single-frequency drive, `F > 1` the superposed drive of the half adder. The DFT of the
    output disk's x is accumulated over the recorded window at integer bins `bin0` and `bin0 + 1` of
    each tone. Forces come from `candidate_pairs(scene)` (and the authors' Verlet list in gecco2022);
    with a partial table, `contacts.unproven` says where `close_segment` could not prove it complete.

    `remat`: for reverse-mode gradients, scan over segments of `remat` steps, each a `jax.checkpoint`:
    the backward pass keeps one state per segment and recomputes one segment at a time (memory per
    run ~ `steps/remat + remat` states instead of `steps`; one extra forward pass of compute).
    """
    if remat is not None and (remat < 1 or scene.record_start % remat or scene.window % remat):
        raise ValueError(f"remat must be a positive divisor of record_start ({scene.record_start}) and of "
                         f"the window ({scene.window}), got {remat!r}")
    dtype = jnp.dtype(scene.dtype)
    table = candidate_pairs(scene)
    forces = force_fn(scene, table)
    others = unlisted_pairs(scene, table)
    dt, drag, mass = scene.time_step, scene.drag, scene.mass
    out, window, start = scene.output_disk, scene.window, scene.record_start
    guarded = len(others.i) > 0 and scene.contact_model != "gecco2022"

    def run(r0, k: Stiffness, w, amplitudes, bin0) -> DriveResult:
        r0 = jnp.asarray(r0, dtype)
        k_pairs, k_wall = pair_stiffness(k, table).astype(dtype), k.wall.astype(dtype)
        w, amplitudes = jnp.asarray(w, dtype), jnp.asarray(amplitudes, dtype)
        bin0 = jnp.asarray(bin0)
        bins = jnp.stack([bin0, bin0 + 1], axis=1)  # [F, 2, *B]
        x_out0 = r0[out, 0]

        def step(carry, n, recording):
            x, v, a_old, c, acc = carry
            x = x + v * dt + a_old * (dt * dt / 2)
            drive = jnp.sum(jnp.sin(w * n.astype(dtype) * dt), axis=0)
            for j, i in enumerate(scene.input_disks):
                x = x.at[i].set(r0[i].at[0].add(amplitudes[j] * drive))
            c = track(scene, c, x, table, others)
            if guarded:
                c = jax.lax.cond((n + 1) % scene.guard_interval == 0,
                                 lambda c: close_segment(scene, others, c, x), lambda c: c, c)
            a = (forces(x, k_pairs, k_wall, c.mask) - drag * v) / mass
            v = v + (a_old + a) * (dt / 2)
            if recording:  # the mean only enters bin 0, so the rest position is taken out
                phase = (2 * math.pi / window) * ((bins * (n - start)) % window).astype(dtype)
                acc = acc + (x[out, 0] - x_out0) * jnp.stack([jnp.cos(phase), -jnp.sin(phase)], axis=2)
            return (x, v, a, c, acc), (x[out, 0] if record and recording else None)

        def steps(carry, first: int, last: int, recording: bool):
            body = lambda cr, n: step(cr, n, recording)
            if remat is None:
                return jax.lax.scan(body, carry, jnp.arange(first, last))
            segment = jax.checkpoint(lambda cr, ns: jax.lax.scan(body, cr, ns))
            carry, trace = jax.lax.scan(segment, carry, jnp.arange(first, last).reshape(-1, remat))
            return carry, None if trace is None else trace.reshape((-1,) + trace.shape[2:])

        zero = jnp.zeros_like(r0)
        acc = jnp.zeros(bins.shape[:2] + (2,) + w.shape[1:], dtype)
        carry = (r0, zero, zero, contacts_at(scene, r0, table, others), acc)
        carry, _ = steps(carry, 0, start, False)
        carry, trace = steps(carry, start, scene.steps, True)
        x, v, _, c, acc = carry
        if guarded:
            c = close_segment(scene, others, c, x)
        finite = (jnp.all(jnp.isfinite(x), axis=(0, 1)) & jnp.all(jnp.isfinite(v), axis=(0, 1))
                  & jnp.all(jnp.isfinite(acc), axis=(0, 1, 2)))
        return DriveResult(acc[:, :, 0] + 1j * acc[:, :, 1], c, x, v, finite, trace if record else None)

    return run
