"""A chaos flag from one tangent run per driven case, instead of replicas (docs/tangent.md).

`flags(population, scene)` runs the drive plan of `evaluation.evaluate` (`measurement.drive_plan`, from
the relaxed states of `evaluation.relax`) once per material and case, forward-mode differentiated
(`jax.jvp`) with respect to the starting displacement `u0` of the free disks along one seeded random
direction `xi`: the noise of one replica (`measurement.jitter`, std `D` per component, replica 1 of
`seed`), so `jitter * xi` is a replica's start. Two numbers per case come out of the one run:

- `sensitivity = |dG/de| / |G|`, the relative change of the gain `G` per unit `e` of the start `e*xi`.
  A regular case answers a replica's jitter linearly: its replicas differ by about `jitter *
  |dG/de|`, so `jitter * sensitivity` predicts the replicas' relative spread `std / |mean|`, and the
  case is flagged chaotic by the replica rule's own threshold (`measurement.replica_summary`):
  `jitter * sensitivity > CHAOS_FACTOR * chaos_floor`. A chaotic case's derivative grows exponentially
  over the run, far beyond it (or overflows: counted chaotic, as a NaN spread is).
- `growth = |dx(T)| / |xi|`, how far the tangent of all positions grew by the run's end, so that
  `log(growth) / (steps * dt)` is a finite-time estimate of the largest Lyapunov exponent.

docs/tangent.md measures both against 16 replicas on 300 random materials per contact model: on the
cases whose replica flag is sure, the sensitivity's rule (`chaotic`) agrees on 99.88 %, `lyapunov > 0`
on 93.5 % (it flags regular cases whose tangent grows a little). One tangent run costs 1.4-2.2 plain
forward runs (the jvp of the scan carries a second state).

Runs the lattice-shell table cannot prove complete (`contacts.unproven`) are run again, tangent included,
with all pairs (`evaluation.wider_tables`' last: nothing to prove), so every tangent is of the exact
dynamics. In gecco2022 the tangent follows the primal's Verlet list (its rebuilds are decided by the
positions; a switch of the list is not differentiated): for a regular run it is the derivative of
the same piecewise-smooth flow the replicas sample.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxgran import evaluation, materials, measurement, physics, spectra
from jaxgran.materials import Materials
from jaxgran.scene import Scene

Array = jax.Array


class TangentRuns(NamedTuple):
    """Tangent runs of `G` materials, `T` each (`runs`), numpy: the output (the interpolated spectrum at
    the run's tone, as `evaluation.replica_runs`'s) and its derivative along the direction `[G, T, F]`,
    growth `|dx(T)| / |xi|` `[G, T]`, finite (value and tangent), resolved, retried (re-run with all
    pairs) `[G, T]`."""

    outputs: np.ndarray
    d_outputs: np.ndarray
    growth: np.ndarray
    finite: np.ndarray
    resolved: np.ndarray
    retried: np.ndarray


class TangentResult(NamedTuple):
    """The tangent chaos map of `G` materials (`flags`), numpy, per frequency and case `[G, F, C]`
    (`measurement.measured_cases`), as `Evaluation`'s:

    gains: the unperturbed gains (`Evaluation.replica_gains[:, 0]`, to rounding: the jvp is another program).
    sensitivity: `|dG/de| / |G|` along the direction `xi` (std `D` per free component); `jitter *
      sensitivity` predicts the replicas' relative spread of a regular case. inf/NaN: the tangent overflowed.
    growth: `|dx(T)| / |xi|`, the tangent of all positions at the run's end over its start.
    lyapunov: `log(growth) / (steps * dt)`, the finite-time largest Lyapunov exponent estimate.
    chaotic: bool, `~(jitter * sensitivity <= CHAOS_FACTOR * chaos_floor)` (NaN counts as chaotic).
    retried: bool, the run was re-run with all pairs (its lattice-shell table unproven).
    sound: bool `[G]`, `measurement.sound` (FIRE converged to a stable minimum, every run finite and
      resolved): where False, the flags say nothing.
    """

    gains: np.ndarray
    sensitivity: np.ndarray
    growth: np.ndarray
    lyapunov: np.ndarray
    chaotic: np.ndarray
    retried: np.ndarray
    sound: np.ndarray


def _tangent_runs(scene: Scene, s, mass, ports, r, xi, w, amplitudes, bin0, fraction):
    """Tangent runs, one per item, batch-first (`evaluation._runs`' arguments, and the direction
    `xi [M, N, 2]` and the tones' bin fractions `fraction [M, F]`). Returns output and its tangent
    `[M, F]`, growth `|dx(T)| / |xi|`, unproven, finite (the value), resolved `[M]`."""
    r, s, mass, ports, xi, w, amplitudes, bin0 = physics.batch_last((r, s, mass, ports, xi, w, amplitudes, bin0))
    run, k = physics.drive_fn(scene), physics.stiffness(s, scene)

    def output(u0):  # the interpolated output [M, F] and the positions at the end [N, 2, M]
        out = run(r, k, w, amplitudes, bin0, u0=u0, ports=ports, mass=mass)
        return (measurement.interpolate(physics.batch_first(out.bins), fraction, scene.window), out.position), out

    xi = xi.astype(scene.dtype)
    (y, _), (dy, dx), out = jax.jvp(output, (jnp.zeros_like(xi),), (xi,), has_aux=True)
    norm = lambda a: jnp.sqrt(jnp.sum(a * a, axis=(0, 1)))
    return (y, dy) + physics.batch_first((norm(dx) / norm(xi), out.contacts.unproven, out.finite, out.resolved))


@functools.partial(jax.jit, static_argnums=(9, 10))
def _tangent_batch(s, mass, ports, r, xi, w, amplitudes, bin0, fraction, scene: Scene, n_devices: int):
    """`_tangent_runs` split over devices."""
    return evaluation._sharded(lambda *a: _tangent_runs(scene, *a), 9, n_devices)(s, mass, ports, r, xi, w,
                                                                                  amplitudes, bin0, fraction)


def runs(m: Materials, positions: np.ndarray, plan: measurement.DrivePlan, scene: Scene, direction: np.ndarray,
         n_devices: int | None = None) -> TangentRuns:
    """The tangent runs of `plan` (`T` of them) of each of `G` materials (`Materials` validated for
    `scene`), from rest positions `positions [G, N, 2]`, along `direction [G, N, 2]` (the same for every
    run of a material; its driven disks' entries are ignored: they are held by the drive).

    Calls of `evaluation.RUN_CHUNK` runs per device (`evaluation._blocks`); the runs whose lattice-shell
    table is unproven are run again with all pairs (`evaluation.wider_tables`' last), tangent included."""
    n_dev = evaluation._device_count(n_devices)
    g, t = len(materials.require(m, scene).stiffness), len(plan.w)
    per_material = lambda a: np.repeat(a, t, axis=0)
    per_run = lambda a: np.broadcast_to(a, (g,) + a.shape).reshape((g * t,) + a.shape[1:])
    items = [per_material(materials.fractions(m, scene).astype(scene.dtype)),
             per_material(m.mass.astype(scene.dtype)), per_material(materials.ports(m, scene).astype(np.int32)),
             per_material(np.asarray(positions, np.float64)), per_material(np.asarray(direction, np.float64)),
             per_run(plan.w), per_run(plan.amplitudes), per_run(plan.bin0), per_run(plan.fraction)]
    call = lambda sc: (lambda *a: _tangent_batch(*a, sc, n_dev))
    y, dy, growth, unproven, finite, resolved = evaluation._blocks(
        call(scene), items, evaluation.per_device(evaluation.RUN_CHUNK, scene), n_dev)
    (ri,) = np.nonzero(unproven)
    if len(ri):
        out = evaluation._blocks(call(evaluation.wider_tables(scene)[-1]), [a[ri] for a in items],
                                 evaluation.per_device(evaluation.RETRY_RUN_CHUNKS[-1], scene), n_dev)
        for a, b in zip((y, dy, growth, finite, resolved), (out[0], out[1], out[2], out[4], out[5])):
            a[ri] = b
    shaped = lambda a: a.reshape((g, t) + a.shape[1:])
    return TangentRuns(shaped(y), shaped(dy), shaped(growth), shaped(finite), shaped(resolved), shaped(unproven))


def flags(population, scene: Scene | None = None, seed: int = 0, jitter: float | None = None,
          n_devices: int | None = None) -> TangentResult:
    """The tangent chaos map of every material (`Materials`, or binary genomes `[G, N]`): FIRE, then one
    tangent run per frequency and measured case of `evaluate`'s plan; see `TangentResult`.

    seed: seeds the direction `xi` with each material's key (`measurement.jitter`'s replica 1 of this
      seed, std `D` per free component, the same for all cases of a material).
    jitter: the replica jitter whose spread the flag predicts (default `measurement.JITTER` of the
      scene's dtype; the threshold is `replica_summary`'s at that jitter).
    n_devices: how many devices to split over (default all).
    """
    scene = Scene() if scene is None else scene
    evaluation.replica_settings(scene, 1, jitter, seed)  # refused before any work
    m = materials.validate(population, scene)
    evaluation.check_memory(scene, len(m.stiffness), n_devices)
    relaxed, spectrum = evaluation.relax(m, scene, n_devices)
    return flags_at(m, relaxed, spectrum, scene, seed, jitter, n_devices)


def flags_at(m: Materials, relaxed: physics.Relaxation, spectrum: spectra.Spectrum, scene: Scene, seed: int = 0,
             jitter: float | None = None, n_devices: int | None = None) -> TangentResult:
    """`flags` of materials `m` (validated for `scene`) already relaxed: `evaluation.relax`'s
    `(relaxed, spectrum)`, so that `evaluate` can add the map to its own relaxation."""
    _, jitter = evaluation.replica_settings(scene, 1, jitter, seed)
    direction = measurement.jitter(m, scene, 1, 1.0, int(seed), first=1)[:, 0]
    t = runs(m, relaxed.position, measurement.drive_plan(scene), scene, direction, n_devices)
    shape = (len(m.stiffness), len(scene.frequencies), len(measurement.measured_cases(scene)))
    gains = measurement.gains(t.outputs.reshape(shape), scene)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        sensitivity = np.abs(measurement.gains(t.d_outputs.reshape(shape), scene)) / np.abs(gains)
        chaotic = ~(jitter * sensitivity <= measurement.CHAOS_FACTOR * measurement.chaos_floor(scene, jitter))
        lyapunov = np.log(t.growth.reshape(shape)) / (scene.steps * scene.time_step)
    sound = measurement.sound(np.asarray(relaxed.converged), spectrum.minimum,
                              t.finite.all(-1), t.resolved.all(-1))
    return TangentResult(gains, sensitivity, t.growth.reshape(shape), lyapunov, chaotic, t.retried.reshape(shape),
                         sound)
