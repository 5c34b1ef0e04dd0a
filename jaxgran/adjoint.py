"""Hand-written adjoints: the driven runs' (`drive_fn(scene)` is `physics.drive_fn(scene)` with a
`jax.custom_vjp` for the DFT bins, in the materials (stiffness) and the rest positions) and the
relaxation's (`relaxed_positions`: FIRE's minimum with the implicit gradient).

Reverse mode through `physics.drive_fn(remat=...)` replays every step and differentiates it with
autodiff: the transposes of the pair gathers are scatters, the contact guard's bookkeeping is carried,
and each rematerialised group keeps every intermediate of its steps. The adjoint here does less:

- Forward: the runs of `physics.drive_loop`, the same guard segments and steps, keeping only each
  segment's starting state (`u, v, a`, `Scene.guard_interval` steps apart). Without a gradient the
  primal is `physics.drive_fn(scene)` itself, bit for bit `evaluate`'s runs.
- Backward, segment by segment from the end: the segment's steps again from its state (`physics.drive`'s
  `step_fn`, tones `phases_at` of each step), then the adjoint of velocity Verlet step by step back
  (`step_adjoint`). The one costly term, the transpose of the force's Jacobian applied to a cotangent,
  is again a pair sum (`force_vjp`): each pair's 2x2 block `m I + (m'/|d|) d d^T` (the Hessian's, in
  closed form) times the difference of its two disks' cotangents, summed per disk over the same
  incidence table as the forces; no scatter.
- Only what the objective reads carries a gradient: the bins (`DriveResult.bins`). The other fields
  (end state, flags, contact records) are the runs' values with no gradient.

Layout as `jaxgran.physics`'s: positions `[N, 2, *B]`, per-pair values `[P, *B]`. Float64, the physical
contact model, the scene's own ports and masses (the gradient objectives' runs).
"""

from __future__ import annotations

from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np

from jaxgran import physics, spectra
from jaxgran.contacts import PairTable, candidate_pairs, pair_separations
from jaxgran.physics import Stiffness
from jaxgran.scene import Scene

Array = jax.Array


def force_vjp(scene: Scene, table: PairTable) -> Callable:
    """`vjp(x [N,2,*B], k_pairs [P,*B], k_wall [N,*B], g [N,2,*B]) -> (x_bar [N,2,*B], k_pairs_bar, k_wall_bar)`:
    the cotangents of the positions and stiffnesses for a cotangent `g` of `physics.force_fn(scene, table)`'s
    forces at `x` (absolute positions, every pair of `table` that overlaps touching; no mask, no frame).

    A touching pair at separation `d` (from `j` to `i`, `|d| < D`) pushes `i` by `f = m d`, `m = k (1 -
    |d|/D) / (D |d|)`, so `df/dd = m I + (m'/|d|) d d^T` with `m' = -k / (D |d|^2)`, symmetric; `i`
    gets `+f`, `j` gets `-f`. So `x_bar` is the pair sum of `c = df/dd (g_i - g_j)`, signed as the
    forces are, and `k_pairs_bar = (1 - |d|/D) / (D |d|) d . (g_i - g_j)`. A disk in a wall (bottom
    overlap `b = 1 - 2y/D`, top `t`) feels `2 k_w (b^+ - t^+) / D` along y: `y_bar = -4 k_w / D^2 ([b > 0]
    + [t > 0]) g_y`, `k_wall_bar = 2 (b^+ - t^+) g_y / D`.
    """
    diameter, ly = scene.diameter, scene.box[1]
    incidence, sign = table.incidence, table.sign

    def vjp(x, k_pairs, k_wall, g):
        dx, dy = pair_separations(scene, x, table)
        dist = jnp.sqrt(dx * dx + dy * dy)
        touching = dist < diameter
        gp = g[table.i] - g[table.j]  # [P, 2, *B]
        dot = dx * gp[:, 0] + dy * gp[:, 1]
        inv = 1 / jnp.where(touching, dist, 1.0)
        m = jnp.where(touching, k_pairs * (inv - 1 / diameter) / diameter, 0.0)
        curve = jnp.where(touching, -k_pairs * inv ** 3 / diameter, 0.0) * dot  # (m'/|d|) d.g
        c = jnp.stack([m * gp[:, 0] + curve * dx, m * gp[:, 1] + curve * dy], axis=1)
        c = physics._computed_once(c, x)  # once per pair, not once per disk that gathers it
        c = jnp.concatenate([c, jnp.zeros_like(c[:1])])
        s = sign.reshape(sign.shape + (1,) * (c.ndim - 1)).astype(c.dtype)
        x_bar = jnp.sum(c[incidence] * s, axis=1)
        k_pairs_bar = jnp.where(touching, (inv - 1 / diameter) / diameter, 0.0) * dot
        y = x[:, 1]
        bottom, top = 1 - 2 * y / diameter, 1 - 2 * (ly - y) / diameter
        gy = g[:, 1]
        wall_curve = -4 * k_wall / diameter ** 2 * ((bottom > 0).astype(x.dtype) + (top > 0).astype(x.dtype))
        k_wall_bar = 2 / diameter * (jnp.maximum(bottom, 0) - jnp.maximum(top, 0)) * gy
        return x_bar.at[:, 1].add(wall_curve * gy), k_pairs_bar, k_wall_bar

    return vjp


def _check(scene: Scene) -> int:
    """The guard interval of a scene this adjoint covers; refuses the others in one line."""
    seg = scene.guard_interval
    if scene.contact_model != "physical" or scene.dtype != "float64":
        raise ValueError(f"the driven runs' adjoint is for the physical contact model in float64, got "
                         f"contact_model={scene.contact_model!r}, dtype={scene.dtype!r}")
    # `force_vjp` is the harmonic law (alpha 2) in a sheet periodic in x between y walls
    law = (scene.contact_exponent, scene.periodic, tuple(scene.wall_axes))
    if law != (2, True, (1,)):
        raise ValueError(f"the driven runs' adjoint is for harmonic contacts (contact_exponent 2) in a sheet periodic "
                         f"in x with y walls, got (contact_exponent, periodic, wall_axes) = {law}")
    if scene.record_start % seg or scene.window % seg:
        raise ValueError(f"the driven runs' adjoint needs record_start ({scene.record_start}) and the window "
                         f"({scene.window}) in whole guard segments of guard_interval ({seg}) steps")
    return seg


def drive_fn(scene: Scene) -> Callable:
    """`run(r0 [N,2,*B], k: Stiffness, w [F,*B], amplitudes [P,*B], bin0 [F,*B]) -> physics.DriveResult`:
    `physics.drive_fn(scene)`'s runs, whose `bins` have the adjoint of this module as their gradient in
    `r0` and `k` (none in the tones, amplitudes or bins; the other fields carry none)."""
    seg = _check(scene)
    table = candidate_pairs(scene)
    vjp_forces = force_vjp(scene, table)
    plain = physics.drive_fn(scene)
    start, steps = scene.record_start, scene.steps
    dt, drag, spring = scene.time_step, scene.drag, 4 * scene.tether / scene.diameter ** 2
    out, axis = scene.output_disk, scene.axis
    inputs = np.zeros((scene.n_disks, 2), bool)
    inputs[list(scene.input_disks + scene.source_disks)] = True

    def split(result: physics.DriveResult):
        """The bins as real sums `[F, 2, 2, *B]` (the gradient's output), and the result without them."""
        return jnp.stack([result.bins.real, result.bins.imag], axis=2), result._replace(bins=None)

    @jax.custom_vjp
    def core(r0, k, w, amplitudes, bin0):
        return split(plain(r0, k, w, amplitudes, bin0))

    def forward(r0, k, w, amplitudes, bin0):
        init_fn, segment_fn = physics.drive_loop(scene, r0, k, w, amplitudes, bin0)

        def body(recording):
            def one(loop, n0):
                state = loop.state
                return segment_fn(loop, n0, seg, recording)[0], (state.position, state.velocity, state.acceleration)
            return one

        loop, early = jax.lax.scan(body(False), init_fn(), jnp.arange(0, start, seg))
        loop, late = jax.lax.scan(body(True), loop, jnp.arange(start, steps, seg))
        saved = jax.tree.map(lambda a, b: jnp.concatenate([a, b]), early, late)  # [S, N, 2, *B] each
        return split(physics.drive_result(scene, r0, loop)), (saved, r0, k, w, amplitudes, bin0)

    def backward(residuals, cotangents):
        saved, r0, k, w, amplitudes, bin0 = residuals
        sums_bar = cotangents[0]  # [F, 2, 2, *B]
        fns = physics.drive(scene, r0, k, amplitudes)
        k_pairs, k_wall = physics.pair_stiffness(k, table), k.wall
        bins = jnp.stack([bin0, bin0 + 1], axis=1)
        contacts = fns.init_fn().contacts

        def segment(carry, item):
            """The adjoint of one guard segment from its saved state, its steps recomputed first."""
            (u, v, a), n0 = item
            n = n0 + jnp.arange(seg)
            phases = physics.phases_at(scene, w, bins, n)
            signal = jnp.sum(phases.tone_sin, axis=1)  # [seg, *B]

            def step(state, sig):
                state = fns.step_fn(state, sig)
                return state, state.position

            _, us = jax.lax.scan(step, physics.DriveState(u, v, a, contacts), signal)
            # the output's weight at each step: d(sums)/d(x_out) . sums_bar, zero before the record
            weight = jnp.sum(sums_bar[:, :, 0] * phases.dft_cos - sums_bar[:, :, 1] * phases.dft_sin, axis=(1, 2))
            weight = jnp.where((n >= start).reshape((-1,) + (1,) * (weight.ndim - 1)), weight, 0.0)

            def back(adj, item):
                u_bar, v_bar, a_bar, r0_bar, kp_bar, kw_bar = adj
                u_n, w_n = item
                u_bar = u_bar.at[out, axis].add(w_n)
                a_tot = a_bar + v_bar * (dt / 2)
                f_bar = a_tot / scene.mass
                x_bar, kp, kw = vjp_forces(r0 + u_n, k_pairs, k_wall, f_bar)
                u_tot = u_bar + x_bar - (spring * f_bar if scene.tether else 0.0)
                u1 = jnp.where(inputs.reshape(inputs.shape + (1,) * (u_n.ndim - 2)), 0.0, u_tot)
                v_prev = v_bar - drag * f_bar + u1 * dt
                a_prev = v_bar * (dt / 2) + u1 * (dt * dt / 2)
                return (u1, v_prev, a_prev, r0_bar + x_bar, kp_bar + kp, kw_bar + kw), None

            carry, _ = jax.lax.scan(back, carry, (us, weight), reverse=True)
            return carry, None

        zeros = jnp.zeros_like(r0)
        carry = (zeros, zeros, zeros, zeros, jnp.zeros_like(k_pairs), jnp.zeros_like(k_wall))
        (_, _, _, r0_bar, kp_bar, kw_bar), _ = jax.lax.scan(segment, carry, (saved, jnp.arange(0, steps, seg)),
                                                            reverse=True)
        pair_bar = jnp.zeros_like(k.pair).at[table.i, table.j].add(kp_bar)
        return r0_bar, Stiffness(pair_bar, kw_bar), None, None, None

    core.defvjp(forward, backward)

    def run(r0, k: Stiffness, w, amplitudes, bin0) -> physics.DriveResult:
        sums, rest = core(r0, k, w, amplitudes, bin0)
        rest = jax.lax.stop_gradient(rest)
        dtype = jnp.result_type(scene.dtype, jnp.complex64)
        return rest._replace(bins=(sums[:, :, 0] + 1j * sums[:, :, 1]).astype(dtype))

    return run


def relaxed_positions(s: Array, scene: Scene):
    """FIRE minima `[N, 2, B]` of materials `s [N, B]` with the implicit gradient (one Newton step `H^+ F`
    from the minimum, held out of the primal: its value is FIRE's positions, its derivative the implicit
    function theorem's `H^+ dF/ds`, `F = -dE/dr`), and per material `[B]`
    whether FIRE converged, to a minimum (`spectra.stable`), with its contact search proven complete (the
    first, second and last of `measurement.sound`)."""
    k = physics.stiffness(s, scene)
    fire = physics.relax_fn(scene)(jax.lax.stop_gradient(k))
    r_star = jax.lax.stop_gradient(fire.position)
    energy = physics.energy_fn(scene)
    matrix = spectra.dynamical_matrix_fn(scene)

    def newton(r, k_one):  # one material: H^+ F(R*, s), H held fixed; and the eigenvalues of H
        h = jax.lax.stop_gradient(matrix(r, k_one) * scene.mass)
        lam, vec = jnp.linalg.eigh(h)
        keep = jnp.abs(lam) > 1e-9 * jnp.max(jnp.abs(lam))
        inv = jnp.where(keep, 1 / jnp.where(keep, lam, 1), 0.0)
        force = -jax.grad(energy)(r, k_one).reshape(-1)
        return (vec @ (inv * (vec.T @ force))).reshape(r.shape), lam

    step, curvatures = jax.vmap(newton)(physics.batch_first(r_star), physics.batch_first(k))  # [B, N, 2], [B, 2N]
    step = physics.batch_last(step - jax.lax.stop_gradient(step))
    minimum = spectra.stable(spectra.signed_sqrt(curvatures))
    return r_star + step, fire.converged, minimum, ~fire.unproven
