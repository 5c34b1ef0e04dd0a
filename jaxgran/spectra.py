"""The vibrational spectrum of a relaxed sheet: dynamical matrix, eigenfrequencies and the band gap.

(Gains, the driven runs' measurement, are in `jaxgran.measurement`.) The vibrational spectrum is the
signed square root `sign(eig) * sqrt(|eig|)` of the eigenvalues of the energy's Hessian (unit masses
scaled by `Scene.mass`), taken by autodiff at the relaxed state: a negative frequency is a direction
of negative curvature, so the state is a saddle, not a minimum (`stable`).
"""

from __future__ import annotations

from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp

from jaxgran.physics import Stiffness, energy_fn
from jaxgran.scene import Scene

Array = jax.Array


class BandGap(NamedTuple):
    """Largest gap between consecutive eigenfrequencies above the cutoff (angular, same units as `w`).

    No gap, when fewer than two frequencies are above the cutoff: `width` is `-inf`, `start` and `end`
    are NaN.
    """

    start: Array
    end: Array
    width: Array


def dynamical_matrix_fn(scene: Scene) -> Callable[[Array, Stiffness], Array]:
    """`matrix(R [N, 2], Stiffness) -> [2N, 2N]`: the energy's Hessian over `Scene.mass`, by autodiff."""
    total_energy = energy_fn(scene)

    def matrix(r: Array, k: Stiffness) -> Array:
        flat = lambda q: total_energy(q.reshape(r.shape), k)
        return jax.hessian(flat)(r.reshape(-1)) / scene.mass

    return matrix


@jax.jit
def eigenfrequencies(matrices: Array) -> Array:
    """Frequencies (`signed_sqrt` of the eigenvalues), ascending, of symmetric matrices `[..., M, M]` -> `[..., M]`.

    Run on one device: LAPACK's eigensolver inside a program split over CPU devices deadlocks in
    jax 0.10.1 when there are as many devices as cores.
    """
    return signed_sqrt(jnp.linalg.eigvalsh(matrices))  # ascending eigenvalues, ascending roots


def signed_sqrt(eigenvalues: Array) -> Array:
    """`sign(eig) * sqrt(|eig|)`: the frequencies of eigenvalues `[..., M]`, negative where unstable."""
    return jnp.sign(eigenvalues) * jnp.sqrt(jnp.abs(eigenvalues))


STABLE_EPS = 1000  # rounding allowance of `stable`, in machine epsilons of the largest |eigenvalue|


def stable(frequencies: Array) -> Array:
    """Whether each spectrum `[..., M]` of `eigenfrequencies` is that of a minimum -> bool `[...]`.

    Unstable: an eigenvalue below `-STABLE_EPS` machine epsilons (of the spectrum's dtype) times the
    largest |eigenvalue|. The zero modes (the periodic sheet's x translation, disks out of contact)
    round to within 1e-16 of the largest eigenvalue in float64 and 1e-7 in float32 (measured), a
    thousandth of the allowance; a relaxed state that is a saddle has a clearly negative one.
    """
    f = jnp.asarray(frequencies)
    lowest = f[..., 0] * jnp.abs(f[..., 0])
    largest = jnp.maximum(f[..., 0] ** 2, f[..., -1] ** 2)
    return lowest >= -STABLE_EPS * jnp.finfo(f.dtype).eps * largest


def band_gap(frequencies: Array, cutoff: float) -> BandGap:
    """Largest gap between consecutive sorted frequencies `[M]` above `cutoff` (zero modes, and the
    negative frequencies of unstable modes, dropped); `BandGap` says what no gap reads as."""
    valid = frequencies > cutoff
    lower, upper = frequencies[:-1], frequencies[1:]
    gaps = jnp.where(valid[:-1] & valid[1:], upper - lower, -jnp.inf)
    i = jnp.argmax(gaps)
    none = gaps[i] == -jnp.inf
    return BandGap(jnp.where(none, jnp.nan, lower[i]), jnp.where(none, jnp.nan, upper[i]), gaps[i])
