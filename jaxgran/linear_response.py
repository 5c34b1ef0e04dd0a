"""Gains of small drives from the sheet linearised at its relaxed state: one complex solve per tone.

At a drive amplitude small enough that no contact opens or closes, a driven run is linear about the FIRE
minimum `R*`: the free disks' displacements `u_f` of a drive that holds the driven disks' displacements
at `u_d` (the amplitude along `Scene.drive_axis` for the disks on, 0 for the other axis and for the disks
off) obey `M u_f'' + C u_f' + H_ff u_f = -H_fd u_d`, `H [2N, 2N]` the Hessian of the energy and of the
on-site springs (`spectra.dynamical_matrix_fn` times the masses: that function returns the mass-scaled
`M^-1/2 H M^-1/2`; `Scene.tether` is a spring, so it is in `H`), `M` each disk's mass, `C = Scene.drag`
on every disk. The steady state of a tone `w`, `u(t) = Im(U e^{iwt})` against the drive's
`Im(A e^{iwt}) = A sin(wt)`, is one complex solve
`(H_ff - w^2 M_f + i w C) U_f = -H_fd U_d` (`dynamic_stiffness`, `imposed_response`), and the output
disk's `U` along the drive axis is the gain's numerator: `G = |U_out| / (n A)` over the `n` disks the
case drives (`n` as `measurement.gains` counts them). The gradient in the stiffness is exact: reverse
mode through `jnp.linalg.solve` is its adjoint (one more solve with the same LU factors), through the
Hessian's assembly, and through the relaxed state by its implicit gradient at the minimum
(`adjoint.relaxed_positions`).

Two readings of the same solve (`gains_fn(measured=...)`):

- `measured=True` (the default): the gain the time-domain protocol measures of that steady state, the
  one `evaluate` converges to as the amplitude falls. The driven runs step velocity Verlet at
  `Scene.dt` with the drag on the previous step's velocity; their exact steady state at `w` is the
  solve above with `w^2` replaced by `(2/dt)^2 sin^2(w dt/2)` and `i w` by `i e^{-i w dt} sin(w dt)/dt`
  (derived from the step in docs/linear_response.md; `w^2 dt` of added stiffness per unit drag, 0.3 %
  of the mass at the paper's `dt`). The output `Im(U e^{iwn dt})` is then read as `measurement.gains`
  reads a record: `|DFT|/window` over steps `record_start..steps-1`, interpolated between the two bins
  around `w`, over the input's own signal read alike. That reading depends on the output's phase (the
  image at `-w` leaks into the bins by up to 0.9 % at `w = 7` in the paper's 5000-sample window).
- `measured=False`: the continuous equations' steady-state amplitude ratio `|U_out| / (n A)`, the
  paper's gain in the limit of a small time step and a long window.

With the paper's gain a linear sheet of two inputs (no sources) has AND-ness <= 1: `G11 = |T1 + T2|/2 <=
(|T1| + |T2|)/2 = (G01 + G10)/2`, `T_j` the output's response to input `j` alone (the windowed reading
of `measured=True` is a seminorm of `U` interpolated with weights in [0, 1], so the bound holds for it
too); its XOR-ness is unbounded, where the two inputs' responses interfere (`T1 ~ -T2`).
"""

from __future__ import annotations

import math
from typing import Callable, NamedTuple, Optional

import jax
import jax.numpy as jnp
import numpy as np

from jaxgran import adjoint, measurement, physics, spectra
from jaxgran.scene import Scene

Array = jax.Array


class LinearGains(NamedTuple):
    """Linear-response gains `[B, F, C]` (tones `F`, cases `measurement.measured_cases`) and `ok [B]`:
    FIRE converged to a stable minimum with its contact search proven (`measurement.sound` of the
    relaxation: a material whose lattice-bond FIRE is unproven may have missed a contact), gains finite."""

    gains: Array
    ok: Array


def dynamic_stiffness(h: Array, mass: Array, drag: float, w: Array, dt: Optional[float] = None) -> Array:
    """`H - w^2 M + i w C` of Hessians `h [..., M, M]`, masses `mass [..., M]` per degree of freedom, drag
    `drag` on each, at tones `w [F]` -> complex `[..., F, M, M]`.

    `dt`: the velocity-Verlet scheme's steady state at that time step instead (`jaxgran.physics.drive`:
    the drag on the previous step's velocity): `w^2 -> (2 sin(w dt/2)/dt)^2` and
    `i w -> i e^{-i w dt} sin(w dt)/dt`."""
    w = jnp.asarray(w)
    if dt is None:
        inertia, damping = w ** 2, 1j * w
    else:
        inertia, damping = (2 * jnp.sin(w * dt / 2) / dt) ** 2, 1j * jnp.exp(-1j * w * dt) * jnp.sin(w * dt) / dt
    eye = jnp.eye(h.shape[-1], dtype=h.dtype)
    h, m = h[..., None, :, :], mass[..., None, :, None] * eye
    return h - inertia[:, None, None] * m + damping[:, None, None] * drag * eye


def imposed_response(a: Array, free: np.ndarray, driven: np.ndarray, output: int) -> Array:
    """The output's complex amplitude per unit amplitude of each driven degree of freedom, the others
    held at 0: `a [..., M, M]` (`dynamic_stiffness`), static indices `free [Mf]` (the degrees of freedom
    left to move), `driven [P]` (imposed, each in turn at 1; the imposed ones not in `driven` stay at 0),
    `output` (one of `free`) -> complex `[..., P]`: `U_out` of `A_ff U_f = -A_fd`."""
    position = int(np.nonzero(np.asarray(free) == output)[0][0])
    a_ff = a[..., free[:, None], free[None, :]]
    a_fd = a[..., free[:, None], driven[None, :]]
    return jnp.linalg.solve(a_ff, -a_fd)[..., position, :]


def window_bins(scene: Scene, w: float) -> tuple[np.ndarray, np.ndarray]:
    """`(alpha [2], beta [2])`, complex: the recorded window's DFT, over `Scene.window`, of `e^{+iwn dt}` and
    `e^{-iwn dt}` (`n = record_start..steps-1`) at the two bins around `w` (`measurement.frequency_bins`),
    so that a record `Im(U e^{iwn dt})` reads `|U alpha - conj(U) beta| / 2` there (float64)."""
    bin0, _ = measurement.frequency_bins(scene, w)
    n = np.arange(scene.record_start, scene.steps)
    phase = np.exp(-2j * np.pi * np.outer([bin0, bin0 + 1], n - scene.record_start) / scene.window)
    tone = np.exp(1j * w * n * scene.time_step)
    return phase @ tone / scene.window, phase @ np.conj(tone) / scene.window


def _check_frequencies(scene: Scene, frequencies, measured: bool) -> tuple:
    try:
        w = tuple(float(f) for f in frequencies)
    except (TypeError, ValueError):
        raise ValueError(f"frequencies must be a sequence of angular frequencies > 0, got {frequencies!r}") from None
    low, high = (scene.min_frequency, scene.nyquist) if measured else (0.0, math.inf)
    if not w or not all(math.isfinite(f) and f > 0 and low <= f <= high for f in w):
        allowed = f"in [{low:.4g}, {high:.4g}] (the record's DFT bins)" if measured else "finite and > 0"
        raise ValueError(f"frequencies must be angular frequencies {allowed}, got {frequencies!r}")
    return w


def gains_fn(scene: Scene, frequencies=None, measured: bool = True) -> Callable[..., LinearGains]:
    """`f(s [B, N], mass [B, N] | None = None) -> LinearGains`: the linear-response gains `[B, F, C]` of
    materials of stiffness fractions `s` (`physics.stiffness`; `materials.fractions` of a population) and
    per-disk masses `mass` (default `Scene.mass`), at the scene's ports (its inputs and sources), at
    `frequencies [F]` (default `Scene.frequencies`), for every case of `measurement.measured_cases`, in
    `measurement.gains`'s normalisation. Pure and jittable (FIRE inside, `jax.lax.while_loop`), batched
    over materials, differentiable in `s` (`jax.grad` of a scalar of `gains`).

    `measured`: the gain the driven runs' protocol measures of the linear steady state (velocity Verlet
    at `Scene.dt`, read through the recorded window), else the continuous equations' amplitude ratio
    (module docstring). The physical contact model only (gecco2022's lists are discrete events)."""
    if scene.contact_model != "physical":
        raise ValueError("the linear response is defined for the physical contact model (gecco2022's Verlet "
                         f"lists are discrete events), got contact_model={scene.contact_model!r}")
    w = _check_frequencies(scene, scene.frequencies if frequencies is None else frequencies, measured)

    n, axis = scene.n_disks, scene.axis
    ports = np.array(scene.input_disks + scene.source_disks)
    imposed = np.zeros(2 * n, bool)
    imposed[2 * ports], imposed[2 * ports + 1] = True, True
    free, driven, output = np.nonzero(~imposed)[0], 2 * ports + axis, 2 * scene.output_disk + axis
    cases = measurement.measured_cases(scene)
    on = np.array([[int(b) for b in c] + [1] * len(scene.source_disks) for c in cases], float)  # [C, P]
    counted = len(scene.source_disks) if scene.gain_reference == "driven" else 0
    count = np.array([sum(int(b) for b in c) + counted for c in cases], float)  # [C]
    dt = scene.time_step if measured else None
    if measured:
        bins = [window_bins(scene, f) for f in w]
        alpha, beta = (np.array([b[i] for b in bins]) for i in (0, 1))  # [F, 2]
        fraction = np.array([measurement.frequency_bins(scene, f)[1] for f in w])
        reference = np.array([measurement.input_magnitude(scene, f, 1.0) for f in w])
    matrix = spectra.dynamical_matrix_fn(scene)
    unit = np.ones(n)

    def one(r: Array, k: physics.Stiffness, mass: Array) -> Array:  # [N, 2] -> transfer [F, P]
        h = matrix(r, k, unit)
        a = dynamic_stiffness(h, jnp.repeat(mass, 2), scene.drag, jnp.asarray(w, r.dtype), dt)
        return imposed_response(a, free, driven, output)

    def f(s: Array, mass: Optional[Array] = None) -> LinearGains:
        s = jnp.asarray(s, scene.dtype)
        if s.ndim != 2 or s.shape[1] != n:
            raise ValueError(f"s must be stiffness fractions [B, {n}] (one row per material), got shape {s.shape}")
        if mass is None:
            mass = jnp.full(s.shape, scene.mass, s.dtype)
        mass = jnp.asarray(mass, scene.dtype)
        if mass.shape != s.shape:
            raise ValueError(f"mass must be per-disk masses of the shape of s {s.shape}, got shape {mass.shape}")
        s_last = physics.batch_last(s)
        r, converged, minimum, proven = adjoint.relaxed_positions(s_last, scene)
        k = physics.batch_first(physics.stiffness(s_last, scene))
        transfer = jax.vmap(one)(physics.batch_first(r), k, mass)  # [B, F, P]
        u = jnp.einsum("bfp,cp->bfc", transfer, on.astype(transfer.real.dtype))  # output per unit amplitude
        if measured:
            a_, b_ = (jnp.asarray(c, u.dtype)[:, None] for c in (alpha, beta))  # [F, 1, 2]
            magnitude = jnp.abs(u[..., None] * a_ - jnp.conj(u)[..., None] * b_) / 2
            out = magnitude[..., 0] + (magnitude[..., 1] - magnitude[..., 0]) * fraction[:, None]
            g = out / (reference[:, None] * count)
        else:
            g = jnp.abs(u) / count
        ok = converged & minimum & proven & jnp.all(jnp.isfinite(g), axis=(1, 2))
        return LinearGains(g, ok)

    return f
