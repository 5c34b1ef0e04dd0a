"""The sheet's pairs: lattice sites and minimum-image separations, the static pair tables forces are
computed over, the contact records a run carries, and the proofs that no pair left out of a table touched.

Like jax-md's `partition` (neighbour lists beside the space and the energy), this is the bookkeeping of
which pairs can interact; `jaxgran.physics` computes forces and steps over it. `candidate_pairs` is the
table a run computes (every pair, or the lattice pairs within `Scene.candidate_shells` shells);
`unlisted_pairs` are the pairs it leaves out, which `close_segment` proves apart over each guard segment
from the disks' largest moves, linear in the disks. `Contacts` is the record a run carries (the
gecco2022 Verlet list over the table, the moves since its reference, `unproven`), `contacts_at` builds
it, `track` updates it after a move; a `Frame` (`offset_frame`) holds what the offsets of a batch from an
origin need of the origin, exactly.

Layout as `jaxgran.physics`'s: trailing batch axes `*B`, positions `[N, 2, *B]`, per-pair values
`[P, *B]`; the tables are static numpy arrays.
"""

from __future__ import annotations

import math
from typing import NamedTuple, Optional

import jax
import jax.numpy as jnp
import numpy as np

from jaxgran.scene import Scene

Array = jax.Array


# ---- lattice and separations ---------------------------------------------------------------------
def lattice(scene: Scene) -> np.ndarray:
    """Ideal hexagonal lattice, float64 `[N, 2]`, numbered row by row, row 0 at the bottom at `y = d0/2`,
    rows `sqrt(3)/2*d0` apart. Periodic: disk `i = row*cols + col` at `x = col*d0`, plus `d0/2` on odd
    rows. Boxed (CGM-Torch's `XY_init`): even rows of `cols` disks at `x = col*d0 + d0/2`, odd rows of
    `cols - 1` at `x = col*d0 + d0`, so every disk is `d0/2` from the x walls at the ends of its row."""
    rows, cols = np.divmod(np.arange(scene.rows * scene.cols), scene.cols)
    if not scene.periodic:  # the last site of every odd row is left out
        keep = (rows % 2 == 0) | (cols < scene.cols - 1)
        rows, cols = rows[keep], cols[keep]
    x = cols * scene.d0 + np.where(rows % 2 == 1, scene.d0 / 2, 0.0) + (0.0 if scene.periodic else scene.d0 / 2)
    y = rows * math.sqrt(3) / 2 * scene.d0 + scene.d0 / 2
    return np.stack([x, y], axis=-1)


def _image_shift(dx: Array, lx: float, xp=jnp) -> Array:
    """The multiple of the period `lx` that the minimum image takes off an x separation `dx`: `round(dx/lx)*lx`."""
    return xp.round(dx / lx) * lx


def minimum_image(dx: Array, lx: float, xp=jnp) -> Array:
    """Periodic x separation, the authors' way: `dx - round(dx/lx)*lx`. `xp`: the array module (`numpy` for
    the static tables, built on the host in float64)."""
    return dx - _image_shift(dx, lx, xp)


def separation_x(scene: Scene, dx: Array, xp=jnp) -> Array:
    """The x separation `dx` as the scene's space has it: its minimum image when periodic in x, else itself."""
    return minimum_image(dx, scene.box[0], xp) if scene.periodic else dx


def pair_separations(scene: Scene, r: Array, table: PairTable, rest: Optional[Array] = None) -> tuple[Array, Array]:
    """`(dx, dy)` `[P, *B]` from each pair's `j` to its `i`: of positions `r [N, 2, *B]`, or, given the
    pairs' separations `rest [P, >=2, *B]` at an origin, of offsets `r` from that origin."""
    d = r[table.i] - r[table.j]
    if rest is None:
        return separation_x(scene, d[:, 0]), d[:, 1]
    return offset_x(scene, rest[:, 0], d[:, 0])[0], rest[:, 1] + d[:, 1]


def offset_x(scene: Scene, rest_x: Array, du_x: Array) -> tuple[Array, Array]:
    """`(dx, change)`: the minimum-image x separation `rest_x + du_x` and its change from `rest_x`, which is
    `du_x` itself (no rounding) unless the pair crosses half the box (never, when not periodic)."""
    change = du_x - _image_shift(rest_x + du_x, scene.box[0]) if scene.periodic else du_x
    return rest_x + change, change


def pair_distances(scene: Scene, r: Array, table: PairTable) -> Array:
    """Minimum-image distance of each pair of `table`, `[P, *B]`, positions `r [N, 2, *B]`."""
    return jnp.hypot(*pair_separations(scene, r, table))


def _lattice_pairs(scene: Scene) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every pair `i < j` of lattice sites, `[N(N-1)/2]` each, and its minimum-image distance (numpy, float64)."""
    sites = lattice(scene)
    i, j = np.triu_indices(scene.n_disks, 1)
    d = sites[i] - sites[j]
    return i, j, np.hypot(separation_x(scene, d[:, 0], np), d[:, 1])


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
    i, j, distance = _lattice_pairs(scene)
    dist = np.round(distance / scene.d0, 6)
    radius = np.unique(dist)[min(shells, len(np.unique(dist))) - 1]
    return np.stack([i, j], axis=1)[dist <= radius]


def candidate_pairs(scene: Scene) -> PairTable:
    """The pairs whose forces the driven runs compute.

    `candidate_shells=None`: every pair. Otherwise the lattice pairs within `candidate_shells`
    neighbour shells, a shortcut proven complete during every driven run by `close_segment`, in both
    contact models (FIRE in gecco2022: at the build of its one list, no other pair was on it).
    """
    if scene.candidate_shells is None:
        return all_pairs(scene.n_disks)
    return pair_table(lattice_shells(scene, scene.candidate_shells), scene.n_disks)


# ---- contact records -----------------------------------------------------------------------------
class Contacts(NamedTuple):
    """Which candidate pairs feel forces, and what proves the others stayed apart.

    mask: bool `[P, *B]`, the gecco2022 Verlet list over the candidate pairs (None: every candidate).
    reference: `[N, 2, *B]`, positions when the record was built or its guard segment began (offsets, for
      a record in a `Frame`).
    max_move2: `[N, *B]`, the square of each disk's largest displacement since `reference` (squares: no
      square root per step; `sqrt(max(d^2))` is `max(|d|)` bit for bit).
    rebuilds: int `[*B]`, Verlet-list rebuilds (gecco2022).
    unproven: bool `[*B]`, a pair outside the candidate table may have touched (`close_segment`) or, at
      the build `contacts_at` checks, been on the Verlet list (gecco2022).
    built: `[N, 2, *B]`, gecco2022: positions at the list's last build (None in the physical model).
    """

    mask: Optional[Array]
    reference: Array
    max_move2: Array
    rebuilds: Array
    unproven: Array
    built: Optional[Array] = None


class Frame(NamedTuple):
    """Positions of a batch stored as offsets `u = r - origin` (`offset_frame`), with what depends on the
    origin alone computed in float64 and then cast to the working dtype, so that float32 resolves offsets
    far below its resolution of the positions.

    pairs: `[P, 4, *B]`, for each pair of the force table its separation x, y (from `j` to `i`, minimum
      image), distance and overlap `1 - distance/D` at the origin.
    unlisted: `[Q, 2, *B]`, the separations at the origin of the pairs `Unlisted` checks one by one.
    walls: `[N, 2A, *B]`, each disk's overlap with the low and the high wall of each axis of
      `Scene.wall_axes` at the origin (bottom, top; then left, right in a boxed lattice), `wall_overlaps`.
    lattice: `[N, 2, *B]`, the origin less the lattice sites.
    """

    pairs: Array
    unlisted: Array
    walls: Array
    lattice: Array


def offset_frame(scene: Scene, origin: Array, table: PairTable, others: "Unlisted", dtype) -> Frame:
    """The `Frame` of offsets from `origin [N, 2, *B]` (float64 where enabled) in `dtype`, for the force
    table `table` and the unlisted pairs `others`."""
    diameter = scene.diameter
    origin = jnp.asarray(origin, precise_dtype(dtype))
    dx, dy = pair_separations(scene, origin, table)
    distance = jnp.hypot(dx, dy)
    pairs = jnp.stack([dx, dy, distance, 1 - distance / diameter], axis=1)
    unlisted = jnp.stack(pair_separations(scene, origin, others), axis=1)
    walls = jnp.stack(wall_overlaps(scene, origin), axis=1)
    sites = np.asarray(others.lattice).reshape(others.lattice.shape + (1,) * (origin.ndim - 2))
    return Frame(*(a.astype(dtype) for a in (pairs, unlisted, walls, origin - sites)))


def wall_overlaps(scene: Scene, r: Array) -> list:
    """Each disk's overlap `1 - d/(D/2)` with the walls, `d` its distance to one: `[low, high]` `[N, *B]`
    for each axis of `Scene.wall_axes` in turn (bottom, top; then left, right), positions `r [N, 2, *B]`."""
    out = []
    for axis in scene.wall_axes:
        c = r[:, axis]
        out += [1 - 2 * c / scene.diameter, 1 - 2 * (scene.box[axis] - c) / scene.diameter]
    return out


def precise_dtype(dtype) -> np.dtype:
    """float64 where JAX has it enabled, else `dtype`: the type exact references are computed in."""
    return jnp.promote_types(dtype, jax.dtypes.canonicalize_dtype(jnp.float64))


def contacts_at(scene: Scene, r: Array, table: PairTable, others: Optional["Unlisted"] = None,
                frame: Optional[Frame] = None) -> Contacts:
    """A fresh record at `r [N, 2, *B]` (offsets, in `frame`) for the pairs of `table`: in gecco2022 the
    authors' list (pairs closer than `verlet_cutoff*D`), and, given `others` (the pairs outside `table`),
    `unproven` where one of them may be that close too; every pair of `table` in the physical model."""
    batch = r.shape[2:]
    zeros = jnp.zeros(r.shape[:1] + batch, r.dtype)
    mask, unproven, built = None, jnp.zeros(batch, bool), None
    if scene.contact_model == "gecco2022":
        mask, built = _listed(scene, r, table, frame), r
        if others is not None and len(others.i):
            unproven = ~_apart(scene, others, r, zeros, scene.verlet_cutoff * scene.diameter, frame)
    return Contacts(mask, r, zeros, jnp.zeros(batch, jnp.int32), unproven, built)


def _listed(scene: Scene, r: Array, table: PairTable, frame: Optional[Frame]) -> Array:
    """bool `[P, *B]`: the authors' list over `table` at `r`: pairs closer than `verlet_cutoff*D`, compared in
    squares as the authors compare them."""
    dx, dy = pair_separations(scene, r, table, None if frame is None else frame.pairs)
    return dx * dx + dy * dy < (scene.verlet_cutoff * scene.diameter) ** 2


def track(scene: Scene, c: Contacts, r: Array, table: PairTable, frame: Optional[Frame] = None) -> Contacts:
    """Update the record after a move to `r` (offsets, in `frame`): each disk's largest move since
    `reference`; in gecco2022 the list rebuilds after a whole skin's move since `built` (computed only in
    the steps where some run of the batch rebuilds)."""
    c = c._replace(max_move2=jnp.maximum(c.max_move2, jnp.sum((r - c.reference) ** 2, axis=1)))
    if scene.contact_model != "gecco2022":
        return c
    rebuild = jnp.sqrt(jnp.max(jnp.sum((r - c.built) ** 2, axis=1), axis=0)) >= scene.verlet_skin * scene.diameter

    def rebuilt(c: Contacts) -> Contacts:
        return c._replace(mask=jnp.where(rebuild, _listed(scene, r, table, frame), c.mask),
                          built=jnp.where(rebuild, r, c.built), rebuilds=c.rebuilds + rebuild)

    return jax.lax.cond(jnp.any(rebuild), rebuilt, lambda c: c, c)


# ---- proofs --------------------------------------------------------------------------------------
PROOF_RADIUS = 2.0  # unlisted pairs of lattice sites closer than this many diameters are checked one by one


class Unlisted(NamedTuple):
    """The pairs a force table leaves out, as `close_segment` proves them apart (`unlisted_pairs`).

    i, j: int `[Q]`, the pairs checked one by one (`i < j`).
    lattice: `[N, 2]`, the lattice sites.
    reach: every other unlisted pair is at least this far apart on the lattice (`inf`: there is none).
    """

    i: np.ndarray
    j: np.ndarray
    lattice: np.ndarray
    reach: float


def unlisted_pairs(scene: Scene, table: PairTable, exact: bool = False) -> Unlisted:
    """The pairs that `table` leaves out, for the proofs of `close_segment` and gecco2022's list checks.

    The unlisted pairs of lattice sites within `PROOF_RADIUS` diameters (at least the nearest of them)
    are listed; all farther pairs are proven together from each disk's distance from its lattice site
    (`reach`), so a proof costs O(N), not O(N^2). `exact=True` lists every unlisted pair instead.
    """
    i, j, distance = _lattice_pairs(scene)
    listed = np.zeros((scene.n_disks,) * 2, bool)
    listed[table.i, table.j] = True
    unlisted = ~listed[i, j]
    near = unlisted
    if not exact and unlisted.any():
        radius = max(PROOF_RADIUS * scene.diameter, distance[unlisted].min())
        near = unlisted & (distance <= radius * (1 + 1e-9))
    far = distance[unlisted & ~near]
    return Unlisted(i[near], j[near], lattice(scene), float(far.min()) if len(far) else math.inf)


def _apart(scene: Scene, others: Unlisted, r: Array, max_move: Array, distance: float,
           frame: Optional[Frame] = None) -> Array:
    """bool `[*B]`: every pair of `others` stays farther apart than `distance` while each disk stays within
    `max_move [N, *B]` of `r [N, 2, *B]` (`r` offsets, in `frame`).

    A listed pair by its distance at `r` less both moves (triangle inequality). Any other pair is at
    least `others.reach` apart on the lattice, and `|r_ij| >= reach - |w_i| - |w_j|` with `w_i` a disk's
    displacement from its site less the mean one (no distance depends on a common translation): every
    such pair stays apart if the two largest `|w_i| + max_move_i` sum to less than `reach - distance`.
    """
    dx, dy = pair_separations(scene, r, others, None if frame is None else frame.unlisted)
    apart = jnp.all(dx * dx + dy * dy > (distance + max_move[others.i] + max_move[others.j]) ** 2, axis=0)
    if math.isinf(others.reach):
        return apart
    sites = np.asarray(others.lattice).reshape(others.lattice.shape + (1,) * (r.ndim - 2))
    w = r - sites if frame is None else frame.lattice + r
    bound = jnp.linalg.norm(w - jnp.mean(w, axis=0), axis=1) + max_move
    first = jnp.max(bound, axis=0)
    tied = jnp.sum(bound == first, axis=0) > 1
    second = jnp.where(tied, first, jnp.max(jnp.where(bound == first, -jnp.inf, bound), axis=0))
    return apart & (others.reach - first - second > distance)


def close_segment(scene: Scene, others: Unlisted, c: Contacts, r: Array, frame: Optional[Frame] = None) -> Contacts:
    """End a guard segment at positions `r` (offsets, in `frame`): prove that no pair of `others` (those
    the force computation leaves out) touched since `c.reference`, and start the next segment at `r`.

    With `u_i(t)` a disk's displacement since `c.reference`, `|r_ij(t)| >= |r_ij(ref)| - |u_i| - |u_j|`
    (triangle inequality), so a pair stayed apart if `|r_ij(ref)| - max_move_i - max_move_j > D`
    (`_apart`: the pairs beyond `others.reach` all at once).
    Short segments (`Scene.guard_interval` steps) keep the moves small, so the proof rarely fails
    where no contact was missed.
    """
    apart = _apart(scene, others, c.reference, jnp.sqrt(c.max_move2), scene.diameter * (1 + 1e-9), frame)
    return c._replace(reference=r, max_move2=jnp.zeros_like(c.max_move2), unproven=c.unproven | ~apart)
