"""Measurements on the simulated sheet: gains from two DFT bins, eigenfrequencies and the band gap.

Gains follow SPEC.md section 5: the spectrum of the recorded window is `|DFT|/window`, and the value at
an angular frequency `w` is the linear interpolation of the two bins around it, for the output and for
each input's prescribed signal alike. The driven run accumulates only those two bins.
The vibrational spectrum is the square root of the eigenvalues of the energy's Hessian (unit masses
scaled by `Scene.mass`), taken by autodiff at the relaxed state.
"""

from __future__ import annotations

import math
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxgran.physics import Stiffness, energy_fn
from jaxgran.scene import Scene

Array = jax.Array


def frequency_bins(scene: Scene, w: float) -> tuple[int, float]:
    """`(bin0, fraction)`: `w` lies between DFT bins `bin0` and `bin0 + 1`, `fraction` of the way."""
    f = scene.frequency_bin(w)
    bin0 = int(math.floor(f))
    return bin0, f - bin0


def interpolate(bins: Array, fraction: Array, window: int) -> Array:
    """Spectrum magnitude at the drive frequency from the two complex bins `[..., 2]`."""
    magnitude = jnp.abs(bins) / window
    return magnitude[..., 0] + (magnitude[..., 1] - magnitude[..., 0]) * fraction


def input_magnitude(scene: Scene, w: float) -> float:
    """Interpolated spectrum of a driven input's own signal `amplitude*sin(w*n*dt)` (float64)."""
    n = np.arange(scene.record_start, scene.steps)
    spectrum = np.abs(np.fft.rfft(scene.amplitude * np.sin(w * n * scene.time_step))) / scene.window
    bin0, fraction = frequency_bins(scene, w)
    return float(spectrum[bin0] + (spectrum[bin0 + 1] - spectrum[bin0]) * fraction)


class BandGap(NamedTuple):
    """Largest gap between consecutive nonzero eigenfrequencies (angular, same units as `w`)."""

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
    """Sorted `sqrt(|eig|)` of symmetric matrices `[..., M, M]` -> `[..., M]`.

    Run on one device: LAPACK's eigensolver inside a program split over CPU devices deadlocks in
    jax 0.10.1 when there are as many devices as cores.
    """
    return jnp.sort(jnp.sqrt(jnp.abs(jnp.linalg.eigvalsh(matrices))), axis=-1)


def band_gap(frequencies: Array, cutoff: float) -> BandGap:
    """Largest gap between consecutive sorted frequencies `[M]` above `cutoff` (zero modes dropped)."""
    valid = frequencies > cutoff
    lower, upper = frequencies[:-1], frequencies[1:]
    gaps = jnp.where(valid[:-1] & valid[1:], upper - lower, -jnp.inf)
    i = jnp.argmax(gaps)
    return BandGap(lower[i], upper[i], gaps[i])
