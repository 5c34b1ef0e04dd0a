"""The vibrational spectrum of a relaxed sheet: dynamical matrix, eigenfrequencies and the band gap.

(Gains, the driven runs' measurement, are in `jaxgran.measurement`.) The vibrational spectrum is the
signed square root `sign(eig) * sqrt(|eig|)` of the eigenvalues of the mass-weighted Hessian of the
energy (and of the on-site springs, `Scene.tether`), assembled from pair blocks at the relaxed state: a negative frequency is a direction
of negative curvature, so the state is a saddle, not a minimum (`stable`).
"""

from __future__ import annotations

from typing import Callable, NamedTuple, Optional

import jax
import jax.numpy as jnp
import numpy as np

from jaxgran.measurement import array_module
from jaxgran.contacts import PairTable, all_pairs, candidate_pairs, separation_x
from jaxgran.physics import Stiffness, softening
from jaxgran.scene import Scene

Array = jax.Array


class BandGap(NamedTuple):
    """Largest gap between consecutive eigenfrequencies above the cutoff (angular, same units as `w`).

    No gap, when fewer than two frequencies are above the cutoff: `width` is `-inf`, `start` and `end`
    are NaN. Not computed (every frequency NaN, `Scene.spectrum="minimum"`): all three NaN.
    """

    start: Array
    end: Array
    width: Array


def dynamical_matrix_fn(scene: Scene, table: Optional[PairTable] = None) -> Callable[..., Array]:
    """`matrix(R [N, 2], Stiffness, mass [N] | None = None) -> [2N, 2N]`: the dynamical matrix
    `M^-1/2 H M^-1/2`, `H` the Hessian of the energy and of the on-site springs (`4*tether/D^2` on each
    disk's diagonal), `M` each disk's mass (default `Scene.mass` for all), assembled from the 2x2 blocks
    of the touching pairs of `table` and the walls.

    A pair at distance `r < D` (the x separation as the scene's space has it: minimum image when periodic)
    along the unit vector `n` has the block `U'' n n^T + (U'/r)(1 - n n^T)`, with overlap `o = 1 - r/D`
    and exponent `alpha = Scene.contact_exponent`: `U' = -k o^(alpha-1)/D`, `U'' = (alpha-1) k o^(alpha-2)/D^2`
    (harmonic, alpha 2: `-k o/D` and `k/D^2`), added to the blocks `(i, i)` and `(j, j)` and subtracted
    from `(i, j)` and `(j, i)`; a wall a disk touches (overlap `o = 1 - d/(D/2)`, on every axis of
    `Scene.wall_axes`) adds `4 (alpha-1) k_w o^(alpha-2)/D^2` to that axis' diagonal term. `table` defaults to
    `contacts.candidate_pairs(scene)` in the physical model: complete at a state where FIRE proved that
    no other pair touched (`evaluation.relax` relaxes the others with all pairs, whose table is then all
    pairs); in gecco2022 to all pairs, the total potential's, since the authors' FIRE minimises over its
    list only and an unlisted pair may overlap at its end. Work and
    memory beyond the matrix grow with the pairs, not as autodiff of the all-pairs energy does (which
    asked for 56 GB at 20x24); the tests compare it with `jax.hessian` of `physics.energy_fn`.
    """
    if table is None:
        table = all_pairs(scene.n_disks) if scene.contact_model == "gecco2022" else candidate_pairs(scene)
    n, diameter = scene.n_disks, scene.diameter
    i, j, sites = table.i, table.j, np.arange(n)
    alpha, soften = scene.contact_exponent, softening(scene.contact_exponent)  # o -> o^(alpha-2); None at 2
    # U'' and U' per unit k at overlap o (harmonic: 1/D^2 and -o/D, as before)
    bend = (lambda o: 1.0) if soften is None else (lambda o: (alpha - 1) * soften(o))

    def matrix(r: Array, k: Stiffness, mass: Optional[Array] = None) -> Array:
        d = r[i] - r[j]
        dx, dy = separation_x(scene, d[:, 0]), d[:, 1]
        dist = jnp.hypot(dx, dy)
        touching = dist < diameter
        kp = k.pair[i, j]
        overlap = 1 - dist / diameter
        curvature = kp * bend(overlap) / diameter ** 2  # U''
        tension = -(kp if soften is None else kp * soften(overlap)) * overlap / (diameter * dist)  # U'/r
        nx, ny = dx / dist, dy / dist
        xx = curvature * nx * nx + tension * (1 - nx * nx)
        xy = (curvature - tension) * nx * ny
        yy = curvature * ny * ny + tension * (1 - ny * ny)
        block = jnp.where(touching[:, None, None], jnp.stack([jnp.stack([xx, xy], -1), jnp.stack([xy, yy], -1)], -2), 0.0)
        h = jnp.zeros((n, 2, n, 2), r.dtype)
        h = h.at[i, :, i, :].add(block).at[j, :, j, :].add(block).at[i, :, j, :].add(-block).at[j, :, i, :].add(-block)
        for axis in scene.wall_axes:
            c = r[:, axis]
            if soften is None:  # harmonic: the curvature does not depend on the overlap
                walls = 4 * k.wall / diameter ** 2 * ((2 * c < diameter).astype(r.dtype) + (2 * (scene.box[axis] - c) < diameter))
            else:
                low, high = 1 - 2 * c / diameter, 1 - 2 * (scene.box[axis] - c) / diameter
                walls = 4 * k.wall / diameter ** 2 * (bend(low) + bend(high))  # bend is 0 where apart
            h = h.at[sites, axis, sites, axis].add(walls)
        if scene.tether:
            h = h.at[sites, :, sites, :].add(4 * scene.tether / diameter ** 2 * jnp.eye(2, dtype=r.dtype))
        h = h.reshape(2 * n, 2 * n)
        if mass is None:
            return h / scene.mass
        m = jnp.repeat(jnp.asarray(mass, r.dtype), 2)
        return h / jnp.sqrt(m[:, None] * m[None, :])

    return matrix


BANDED_FROM = 512  # numpy matrices of at least this size whose band is under a quarter of it: LAPACK's banded solver


class Spectrum(NamedTuple):
    """At each relaxed state: the eigenfrequencies `[G, 2N]` (`eigenfrequencies`; NaN where the scene did
    not ask for them, `Scene.spectrum`) and whether it is a minimum `[G]` (`stable`'s rule: from the
    frequencies, or from `is_minimum` without them)."""

    frequencies: np.ndarray
    minimum: np.ndarray


def full(scene: Scene) -> bool:
    """Whether `Scene.spectrum` asks for the eigenfrequencies (`"full"`, or `"auto"` below `BANDED_FROM`
    degrees of freedom, where they cost little), not only the minimum check (`"minimum"`, or `"auto"` from it)."""
    return scene.spectrum == "full" or (scene.spectrum == "auto" and 2 * scene.n_disks < BANDED_FROM)


def spectrum(matrices: np.ndarray, scene: Scene) -> Spectrum:
    """`Spectrum` of dynamical matrices `[G, M, M]` (numpy) as `Scene.spectrum` asks."""
    if full(scene):
        f = np.asarray(eigenfrequencies(matrices))
        return Spectrum(f, np.asarray(stable(f)))
    return Spectrum(np.full(matrices.shape[:-1], np.nan, matrices.dtype), is_minimum(matrices))


def eigenfrequencies(matrices: Array, banded_from: Optional[int] = BANDED_FROM) -> Array:
    """Frequencies (`signed_sqrt` of the eigenvalues), ascending, of symmetric matrices `[..., M, M]` -> `[..., M]`.

    numpy arrays go to numpy's LAPACK on the host: no compile for each population size, and no LAPACK
    inside a program split over CPU devices (that deadlocks in jax 0.10.1 with as many devices as
    cores); JAX arrays to `jax.numpy` (`measurement.array_module`). A sheet's dynamical matrix is banded
    in the disks' order (half-bandwidth `b` about 4 columns' degrees of freedom): numpy matrices of size
    `M >= banded_from` with `b < M/4` over the whole batch go to `scipy.linalg.eigvals_banded`, the same
    eigenvalues (to 2.3e-14 of the largest at 40x48, measured) in `O(M^2 b)` instead of `O(M^3)`;
    `banded_from=None` is the dense path everywhere. The paper's sheet (`M = 60`) is always dense.
    """
    xp = array_module(matrices)
    if xp is np and banded_from is not None and matrices.shape[-1] >= banded_from:
        return signed_sqrt(_banded_eigenvalues(matrices))
    return signed_sqrt(xp.linalg.eigvalsh(matrices))  # ascending eigenvalues and roots


def _band(flat: np.ndarray) -> int:
    """The common half-bandwidth of matrices `[G, M, M]`: the largest `|i - j|` of a nonzero entry."""
    rows, cols = np.nonzero(np.any(flat != 0, axis=0))
    return int(np.max(np.abs(rows - cols))) if rows.size else 0


def _lower(a: np.ndarray, b: int) -> np.ndarray:
    """LAPACK's lower band form `[b + 1, M]` of a symmetric matrix `[M, M]`: `a[j + k, j]` at `[k, j]`."""
    return np.stack([np.pad(np.diagonal(a, -k), (0, k)) for k in range(b + 1)])


def _banded_eigenvalues(matrices: np.ndarray) -> np.ndarray:
    """Ascending eigenvalues `[..., M]` of symmetric numpy matrices `[..., M, M]`: by their common band where
    it is under `M/4` (`scipy.linalg.eigvals_banded` on the lower form), else `np.linalg.eigvalsh`."""
    from scipy.linalg import eigvals_banded

    m = matrices.shape[-1]
    flat = matrices.reshape(-1, m, m)
    b = _band(flat)
    if 4 * b >= m:
        return np.linalg.eigvalsh(matrices)
    return np.stack([eigvals_banded(_lower(a, b), lower=True) for a in flat]).reshape(matrices.shape[:-1])


def is_minimum(matrices: np.ndarray) -> np.ndarray:
    """Whether each symmetric numpy matrix `[..., M, M]` is the Hessian of a minimum -> bool `[...]`: `stable`'s
    rule (no eigenvalue below `-STABLE_EPS` machine epsilons times the largest |eigenvalue|) without the
    spectrum, in `O(M b^2)` for the matrices' common half-bandwidth `b` instead of `O(M^2 b)`.

    The largest eigenvalue `L` by Lanczos (ARPACK's `eigsh` over the band's matrix-vector product, BLAS
    `sbmv`, to 1e-6: it sets the rule's scale, not its decision), then whether `H + delta I`, `delta =
    STABLE_EPS eps L`, is positive definite: its banded Cholesky factorisation (LAPACK `pbtrf`) succeeds
    exactly where the lowest eigenvalue is above `-delta`. (An eigenvalue below `-L` makes the rule's
    scale larger than `L`, but it fails either way.) The factorisation rounds by about `b` machine
    epsilons of `L`, a tenth of `delta` or less here: only a lowest eigenvalue that close to `-delta` may
    be judged otherwise than by the eigenvalues.
    """
    from scipy.linalg import blas, lapack
    from scipy.sparse.linalg import LinearOperator, eigsh

    m = matrices.shape[-1]
    flat = matrices.reshape(-1, m, m)
    b = _band(flat)
    sbmv, pbtrf = blas.get_blas_funcs("sbmv", (flat,)), lapack.get_lapack_funcs("pbtrf", (flat,))
    start = np.random.default_rng(0).standard_normal(m)  # a fixed start: the same answer every call
    delta_per_l = STABLE_EPS * np.finfo(flat.dtype).eps
    out = []
    for a in flat:
        band = _lower(a, b)
        if not np.any(band):  # every eigenvalue 0
            out.append(True)
            continue
        product = LinearOperator((m, m), matvec=lambda v: sbmv(b, 1.0, band, np.ravel(v), lower=1), dtype=flat.dtype)
        largest = eigsh(product, k=1, which="LA", tol=1e-6, v0=start, return_eigenvectors=False)[0]
        if largest <= 0:  # no positive eigenvalue, and a negative one
            out.append(False)
            continue
        shifted = band.copy()
        shifted[0] += delta_per_l * largest
        out.append(pbtrf(shifted, lower=1)[1] == 0)
    return np.array(out, bool).reshape(matrices.shape[:-2])


def signed_sqrt(eigenvalues: Array) -> Array:
    """`sign(eig) * sqrt(|eig|)`: the frequencies of eigenvalues `[..., M]`, negative where unstable."""
    xp = array_module(eigenvalues)
    return xp.sign(eigenvalues) * xp.sqrt(xp.abs(eigenvalues))


STABLE_EPS = 1000  # rounding allowance of `stable`, in machine epsilons of the largest |eigenvalue|


def stable(frequencies: Array) -> Array:
    """Whether each spectrum `[..., M]` of `eigenfrequencies` is that of a minimum -> bool `[...]`.

    Unstable: an eigenvalue below `-STABLE_EPS` machine epsilons (of the spectrum's dtype) times the
    largest |eigenvalue|. The zero modes (the periodic sheet's x translation, disks out of contact)
    round to within 1e-16 of the largest eigenvalue in float64 and 1e-7 in float32 (measured), a
    thousandth of the allowance; a relaxed state that is a saddle has a clearly negative one.
    """
    xp = array_module(frequencies)
    f = xp.asarray(frequencies)
    lowest = f[..., 0] * xp.abs(f[..., 0])
    largest = xp.maximum(f[..., 0] ** 2, f[..., -1] ** 2)
    return lowest >= -STABLE_EPS * np.finfo(f.dtype).eps * largest


def band_gap(frequencies: Array, cutoff: float) -> BandGap:
    """Largest gap between consecutive sorted frequencies `[..., M]` above `cutoff` (zero modes, and the
    negative frequencies of unstable modes, dropped), `BandGap` of `[...]`; it says what no gap reads as."""
    xp = array_module(frequencies)
    valid = frequencies > cutoff
    lower, upper = frequencies[..., :-1], frequencies[..., 1:]
    gaps = xp.where(valid[..., :-1] & valid[..., 1:], upper - lower, -np.inf)
    i = xp.argmax(gaps, axis=-1)[..., None]
    at = lambda a: xp.take_along_axis(a, i, axis=-1)[..., 0]
    width = at(gaps)
    none = width == -np.inf
    width = xp.where(xp.all(xp.isnan(frequencies), axis=-1), np.nan, width)
    return BandGap(xp.where(none, np.nan, at(lower)), xp.where(none, np.nan, at(upper)), width)
