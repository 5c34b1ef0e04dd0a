"""Gradient-relaxed design: objectives as a differentiable function of a continuous stiffness fraction
per disk, `s [N]` in [0, 1] (0 soft, 1 stiff), and an optax optimiser that drives `s` to a buildable
binary material.

Differentiable objectives (`objective_fn`), for the physical contact model:

- Stiffness: `physics.stiffness`, the bilinear extension of the pair table, exact at binary `s`, so at
  0/1 the objectives equal `evaluate`'s (tested).
- Relaxation: FIRE runs forward without a tape; its gradient is the implicit one at the minimum,
  `dR*/ds = H^+ dF/ds` (`H` the Hessian of the energy, pseudo-inverse over its nonzero modes, the x
  translation of the periodic sheet being a zero mode). It is applied as a zero-valued Newton
  correction `R* + (H^+ F(R*, s) - stop_gradient(...))`: exact for a converged minimum, no FIRE tape.
  So a material is unsound (`ok` False) where FIRE did not converge, where it stopped at a saddle
  (`spectra.stable`), or where its contact search is unproven (it may have missed a contact, so
  `F(R*, s)` over all pairs is not zero and `R*` need not be `evaluate`'s minimum).
- Driven runs: `evaluate`'s runs (`physics.drive_fn`), with the hand-written adjoint of
  `jaxgran.adjoint` (`adjoint="pairs"`, the default: one state kept per guard segment, each segment
  recomputed once backward, the force's transpose a pair sum), or reverse-mode autodiff through the
  scans rematerialised in groups of `remat` steps (`adjoint="autodiff"`, `physics.drive_fn(remat=...)`,
  ~`steps/remat + remat` states per run). The two agree to rounding (tests/test_adjoint.py);
  `benchmarks/gradient_cost.py` measures their cost. The guarded lattice-shell contact search is kept;
  where its proof fails (`unproven`), the value and gradient miss a contact and the optimiser is told
  (the final designs are re-evaluated exactly).
- Layout: `evaluate`'s plan (`measurement.drive_plan`), runs material-major, outputs interpolated and
  read as gains as `evaluate` reads them (`[B, F, C]`, `measurement.gains`), validity `measurement.sound`.
- Objectives: the gain ratios of `measurement.gateness` at each tone, as logarithms by default
  (`log=True`): scalarising log-objectives weighs relative changes, and one objective near 0 or very
  large does not swamp the other. Or (`measure="error"`, for scenes with source disks: every case measured)
  minus the mean gate error at each tone, unrounded (`measurement.gate_errors` with `decimals=None`: the
  authors' rounding has no gradient).
"""

from __future__ import annotations

import functools
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxgran import adjoint as adjoints
from jaxgran import measurement, physics
from jaxgran.scene import Scene

Array = jax.Array


class RelaxedObjectives(NamedTuple):
    """Objectives `[B, M]` (logarithms when `log`), and per material `ok [B]` (`measurement.sound`): FIRE
    converged to a minimum (`spectra.stable`), runs finite and resolved, the contact searches of FIRE and
    of every run proven complete."""

    value: Array
    ok: Array


MEASURES = ("ratio", "error")
ADJOINTS = ("pairs", "autodiff")  # the driven runs' gradient: `jaxgran.adjoint`'s, or autodiff with remat


def objective_fn(scene: Scene, functions=("AND", "XOR"), log: bool = True, remat: int = 100,
                 measure: str = "ratio", adjoint: str = "pairs") -> Callable[[Array], RelaxedObjectives]:
    """`f(s [B, N]) -> RelaxedObjectives`: the objectives of `functions` (one per tone of
    `Scene.frequencies`) of continuous materials at the scene's ports, differentiable in `s` (`jax.grad`
    of a scalar of it): gain ratios (`measure="ratio"`, logarithms when `log`), or minus the mean gate
    error over every case (`"error"`, which needs source disks; `log` unused). `functions` are gates of the
    scene's inputs (`Objective.check`); a ratio reads the driven cases (`measurement.driven`).
    `adjoint` (`ADJOINTS`): the driven runs' gradient, `"pairs"` (`jaxgran.adjoint`) or `"autodiff"`
    through groups of `remat` steps (None: no rematerialisation, every step's intermediates kept).
    The value is the same either way, and without a gradient it is `evaluate`'s arithmetic.
    """
    if measure not in MEASURES:
        raise ValueError(f"measure must be one of {MEASURES}, got {measure!r}")
    if adjoint not in ADJOINTS:
        raise ValueError(f"adjoint must be one of {ADJOINTS}, got {adjoint!r}")
    if measure == "error" and not scene.source_disks:
        raise ValueError("measure='error' reads every case, 00 included: the scene needs source disks (gecco2023)")
    if scene.contact_model != "physical":
        raise ValueError("gradients are defined for the physical contact model (gecco2022's Verlet lists "
                         f"are discrete events), got contact_model={scene.contact_model!r}")
    from jaxgran.search.objectives import Objective

    Objective(tuple(functions), "error" if measure == "error" else "gain").check(scene)  # gates of the scene's inputs
    plan = measurement.drive_plan(scene)  # evaluate's runs, ordered (tone, case)
    run = adjoints.drive_fn(scene) if adjoint == "pairs" else physics.drive_fn(scene, remat=remat)
    n_runs = len(plan.w)

    def f(s: Array) -> RelaxedObjectives:
        s = physics.batch_last(jnp.asarray(s, scene.dtype))  # [N, B]
        b = s.shape[1]
        r, converged, minimum, proven = adjoints.relaxed_positions(s, scene)
        rep = lambda a: jnp.repeat(a, n_runs, axis=-1)  # [..., B] -> [..., B*T], material-major as evaluate's
        tile = lambda a: jnp.tile(physics.batch_last(jnp.asarray(a)), (1, b))  # [T, X] -> [X, B*T]
        out = run(rep(r), physics.stiffness(rep(s), scene), tile(plan.w), tile(plan.amplitudes), tile(plan.bin0))
        bins = physics.batch_first(out.bins).reshape((b, n_runs) + out.bins.shape[:2])  # [B, T, F, 2]
        magnitude = measurement.interpolate(bins, plan.fraction, scene.window)  # [B, T, F]
        per_run = lambda a: a.reshape(b, n_runs)
        gains = measurement.gains(magnitude.reshape(b, len(scene.frequencies), -1), scene)
        ok = measurement.sound(converged, minimum, per_run(out.finite).all(-1), per_run(out.resolved).all(-1),
                               proven & ~per_run(out.contacts.unproven).any(-1))
        if measure == "error":
            value = jnp.stack([-measurement.gate_errors(gains[:, i], g, None).mean for i, g in enumerate(functions)], -1)
            return RelaxedObjectives(value, ok)
        driven = measurement.driven(gains)
        value = jnp.stack([measurement.gateness(driven[:, i], g) for i, g in enumerate(functions)], axis=-1)
        return RelaxedObjectives(jnp.log(value) if log else value, ok)

    return f


def scalarised_grad_fn(scene: Scene, functions=("AND", "XOR"), log: bool = True, remat: int = 100,
                       measure: str = "ratio", adjoint: str = "pairs"):
    """Jitted `(s [B, N], weights [B, M]) -> (objectives RelaxedObjectives, d(sum_b w_b . f_b)/ds [B, N])`
    (`objective_fn` for the arguments)."""
    f = objective_fn(scene, functions, log, remat, measure, adjoint)

    def total(s, weights):
        out = f(s)
        return jnp.sum(weights * out.value), out

    @jax.jit
    def value_and_grad(s, weights):
        (_, out), grad = jax.value_and_grad(total, has_aux=True)(s, weights)
        return out, grad

    return value_and_grad


@functools.partial(jax.jit, static_argnums=(1, 2, 3, 4))
def _objectives(s, scene, functions, log, measure):
    return objective_fn(scene, functions, log, remat=None, measure=measure, adjoint="autodiff")(s)  # no tape


def objectives(s, scene: Scene, functions=("AND", "XOR"), log: bool = True, measure: str = "ratio") -> RelaxedObjectives:
    """Forward-only relaxed objectives of `s [B, N]` (no tape), jitted."""
    return _objectives(jnp.asarray(s), scene, tuple(functions), log, measure)


# ---- the optimiser -------------------------------------------------------------------------------
class DesignState(NamedTuple):
    """`B` designs at once: logits `theta [B, N]` (`s = sigmoid(theta)`), each design's optax state (every
    leaf `[B, ...]`: Adam's count `[B]`, its moments `[B, N]`), the step."""

    theta: Array
    opt_state: tuple
    step: Array


class DesignParams(NamedTuple):
    """Adam's learning rate, elementwise gradient clip, the binarising penalty `penalty * 4 s (1 - s)`
    (ramped linearly from 0 to `penalty` over `steps`) and the number of steps."""

    learning_rate: float = 0.1
    clip: float = 1.0
    penalty: float = 1.0
    steps: int = 60


def optimiser(params: DesignParams):
    """Clip, then Adam, over one design's logits `[N]` (`design_init` and `design_step` map it over the designs)."""
    import optax

    return optax.chain(optax.clip(params.clip), optax.adam(params.learning_rate))


def design_init(key: Array, n_designs: int, scene: Scene, params: DesignParams) -> DesignState:
    """Designs started near `s = 0.5` (small random logits), one per weight vector."""
    theta = 0.1 * jax.random.normal(key, (n_designs, scene.n_disks), jnp.float64)
    return DesignState(theta, jax.vmap(optimiser(params).init)(theta), jnp.array(0))


def design_step(state: DesignState, grad_fn, weights: Array, params: DesignParams):
    """One Adam step on `-(weights . f(s)) + penalty_t * sum 4 s (1 - s)` for every design.

    `grad_fn` is `scalarised_grad_fn(...)`. A design whose runs were not sound (`RelaxedObjectives.ok`
    False) or whose gradient is not finite is frozen this step: its logits and its Adam state (count and
    moments) stay as they were. Returns `(state, RelaxedObjectives, moved [B])`.
    """
    import optax

    s = jax.nn.sigmoid(state.theta)
    out, grad_s = grad_fn(s, weights)
    ramp = params.penalty * jnp.minimum(1.0, state.step / max(1, params.steps - 1))
    grad_s = -grad_s + ramp * 4 * (1 - 2 * s)
    grad = grad_s * s * (1 - s)  # chain rule through the sigmoid
    moved = out.ok & jnp.all(jnp.isfinite(grad), axis=-1)
    updates, opt_state = jax.vmap(optimiser(params).update)(grad, state.opt_state, state.theta)
    kept = lambda new, old: jnp.where(moved.reshape(moved.shape + (1,) * (new.ndim - 1)), new, old)
    theta = kept(optax.apply_updates(state.theta, updates), state.theta)
    return DesignState(theta, jax.tree.map(kept, opt_state, state.opt_state), state.step + 1), out, moved


def polish(genomes: np.ndarray, weights: np.ndarray, scene: Scene, functions=("AND", "XOR"),
           passes: int = 2, replicas: int | None = None):
    """Local bit-flip search on binary genomes `[B, N]`: each pass evaluates every single-bit flip of
    every design exactly (`Objective` with the gain measure, `replicas` as `evaluate`'s) and keeps the
    best if it improves `weights . log f`; an invalid design scores `-inf`, so it never wins and any
    valid flip beats it. Returns `(genomes, objectives [B, M] (-inf where invalid, as `Objective`'s),
    replica-runs used)`.
    """
    from jaxgran.evaluation import replica_settings
    from jaxgran.search.objectives import Objective

    objective = Objective(tuple(functions))
    replicas, _ = replica_settings(scene, replicas)
    genomes = np.array(genomes, np.int8)
    f = objective(genomes, scene, replicas)
    used = len(genomes) * replicas
    for _ in range(passes):
        b, n = genomes.shape
        flips = np.repeat(genomes[:, None], n, 1)
        flips[:, np.arange(n), np.arange(n)] ^= 1
        fn = objective(flips.reshape(-1, n), scene, replicas).reshape(b, n, -1)
        used += b * n * replicas
        best = np.argmax(_score(fn, weights[:, None]), axis=1)
        better = _score(fn[np.arange(b), best], weights) > _score(f, weights)
        if not better.any():
            break
        genomes[better] = flips[better, best[better]]
        f[better] = fn[better, best[better]]
    return genomes, f, used


def _score(f: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """`weights . log f` of objectives `f [..., M]`, `-inf` where a design is invalid (`-inf` objectives)."""
    valid = np.isfinite(f).all(-1)
    return np.where(valid, np.sum(weights * np.log(np.where(valid[..., None], f, 1.0)), axis=-1), -np.inf)
