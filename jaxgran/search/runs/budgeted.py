"""Searches over continuous materials for a budget of wall time, and the confirmation of their bests.

The equal-wall-time comparisons of gradient design against black-box search (`cgm2024`, `large_sheet`)
share these. Every method maximises a positive objective `f(K [G, N]) -> [G]` of stiffness fractions `K`
in `[0, 1]^N` (`-inf` where a material is invalid), on logits `K = sigmoid(theta)` where it moves freely:

- `blackbox`: evosax's CMA-ES (`cmaes`), a real-coded GA (`real_coded_ga`: `real_coded.ask`'s SBX and
  polynomial mutation, (mu + lambda) survival by `nsga2.tell` on one objective) or uniform random search
  (`random`), `population` materials per generation;
- `adam`: optax's Adam on the logits of one design, along the gradient of `log f`;
- `feasible_ascent`: for a ratio `f = exp(a) / c` whose denominator `c` can vanish, a projected gradient
  method on one design's logits: Polyak steps to `c = 0`, then `a`'s ascent along that set.

Each runs steps for as long as the mean step's time fits in `budget_s` (at least one step), its first two
steps run once and undone before the clock starts, so that no compilation is timed: `Found.wall_s` is
the time of its steps alone.
`confirmed` measures a best on fresh replicas of the time-domain protocol (`evaluate`), with chaos flags.
"""

from __future__ import annotations

import math
import time
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxgran import measurement
from jaxgran.materials import Materials
from jaxgran.scene import Scene
from jaxgran.search import confirm
from jaxgran.search.algorithms import nsga2, real_coded
from jaxgran.search.objectives import Objective

BLACK_BOX = ("cmaes", "real_coded_ga", "random")


class Found(NamedTuple):
    """A search's best `K [N]` by its own measure, that measure, the objective's evaluations (for `adam`:
    value-and-gradient evaluations), its steps (generations or Adam steps) and their wall time (s)."""

    k_fraction: np.ndarray
    value: float
    evaluations: int
    steps: int
    wall_s: float


def _for_budget(budget_s: float, step: Callable[[int], None], carry: dict, rng=None) -> tuple[int, float]:
    """`step(g)` for g = 0, 1, ... while the mean step's time fits in `budget_s` (one at least):
    `(steps, wall s)`. Steps 0 and 1 run once before the clock and are undone (`carry`, the dict the
    steps update, and `rng`'s state restored), so that the clock times no compilation."""
    saved, drawn = dict(carry), None if rng is None else rng.bit_generator.state
    step(0)
    step(1)
    carry.clear()
    carry.update(saved)
    if rng is not None:
        rng.bit_generator.state = drawn
    wall, g = 0.0, 0
    while g == 0 or wall + wall / g <= budget_s:
        began = time.perf_counter()
        step(g)
        wall += time.perf_counter() - began
        g += 1
    return g, wall


def blackbox(method: str, seed: int, budget_s: float, f: Callable, n: int, population: int) -> Found:
    """`method` of `BLACK_BOX` on `f` over `n` fractions for `budget_s` s: `cmaes` from `theta = 0` (K = 0.5)
    with std 1 on `-log f` (1e9 where invalid), `real_coded_ga` and `random` from uniform `K`."""
    if method not in BLACK_BOX:
        raise ValueError(f"method must be one of {BLACK_BOX}, got {method!r}")
    key, rng = jax.random.PRNGKey(seed), np.random.default_rng(seed)
    if method == "cmaes":
        from evosax.algorithms import CMA_ES

        strategy = CMA_ES(population_size=population, solution=jnp.zeros(n))
        params = strategy.default_params.replace(std_init=1.0)
        state = strategy.init(key, jnp.zeros(n), params)
        ask, tell = jax.jit(strategy.ask), jax.jit(strategy.tell)

        def generation(k_g, es):
            theta, es = ask(k_g, es, params)
            k = np.asarray(jax.nn.sigmoid(theta))
            value = f(k)
            valid = np.isfinite(value)
            es, _ = tell(k_g, theta, jnp.asarray(np.where(valid, -np.log(np.where(valid, value, 1.0)), 1e9)), es, params)
            return k, value, es
    elif method == "real_coded_ga":
        low, high = jnp.zeros(n), jnp.ones(n)
        ask = jax.jit(lambda k, p: real_coded.ask(k, p, low, high))
        tell = jax.jit(lambda k, x, v, s: nsga2.tell(k, x, v, s, None))
        state = None

        def generation(k_g, ga):
            k = rng.uniform(0, 1, (population, n)) if ga is None else np.asarray(ask(k_g, ga.population))
            value = f(k)
            objectives = jnp.asarray(value[:, None])
            ga = nsga2.State(jnp.asarray(k), objectives, jnp.int32(0)) if ga is None else tell(k_g, jnp.asarray(k),
                                                                                                  objectives, ga)
            return k, value, ga
    else:
        state = None

        def generation(k_g, s):
            k = rng.uniform(0, 1, (population, n))
            return k, f(k), s
    best = {"k": np.full(n, 0.5), "value": -np.inf, "state": state}

    def step(g):
        k, value, best["state"] = generation(jax.random.fold_in(key, g), best["state"])
        if value.max() > best["value"]:
            best["k"], best["value"] = k[int(np.argmax(value))], float(value.max())

    steps, wall = _for_budget(budget_s, step, best, rng)
    return Found(best["k"], best["value"], steps * population, steps, wall)


def adam(seed: int, budget_s: float, value_and_grad: Callable, n: int, learning_rate: float,
         start: np.ndarray | None = None) -> Found:
    """Adam (optax, `learning_rate`) on the logits `theta [n]` of one design for `budget_s` s, from
    `logit(start)` (K clipped to [1e-6, 1 - 1e-6]) or from `0.1 * normal(seed)` (K near 0.5).
    `value_and_grad(theta) -> ((log f, ok), d log f / d theta)` (`jax.value_and_grad(..., has_aux=True)`'s
    shape), jitted. A step whose design is not `ok` or whose value or gradient is not finite is undone and
    the step size halved from then on; the best design is the best `ok` one visited."""
    import optax

    if start is None:
        theta = 0.1 * jax.random.normal(jax.random.PRNGKey(seed), (n,), jnp.float64)
    else:
        k = np.clip(np.asarray(start, np.float64), 1e-6, 1 - 1e-6)
        theta = jnp.asarray(np.log(k) - np.log1p(-k))
    optimiser = optax.adam(learning_rate)
    update = jax.jit(optimiser.update)
    carry = {"theta": theta, "opt": optimiser.init(theta), "scale": 1.0, "previous": None,
             "k": np.asarray(jax.nn.sigmoid(theta)), "value": -np.inf}

    def step(g):
        (value, ok), grad = value_and_grad(carry["theta"])
        value = float(value)
        if not (bool(ok) and np.isfinite(value) and bool(jnp.all(jnp.isfinite(grad)))):
            if carry["previous"] is None:  # the start itself is invalid: nowhere to go back to
                raise RuntimeError("adam: the starting design is not valid")
            carry["theta"], carry["opt"] = carry["previous"]
            carry["scale"] /= 2
            return
        if value > carry["value"]:
            carry["k"], carry["value"] = np.asarray(jax.nn.sigmoid(carry["theta"])), value
        updates, opt = update(-grad, carry["opt"])
        carry["previous"] = carry["theta"], carry["opt"]
        carry["theta"], carry["opt"] = carry["theta"] + carry["scale"] * updates, opt

    steps, wall = _for_budget(budget_s, step, carry)
    return Found(carry["k"], float(np.exp(carry["value"])), steps, steps, wall)


def feasible_ascent(seed: int, budget_s: float, jacobian: Callable, n: int, learning_rate: float,
                    tolerance: float) -> Found:
    """Maximise `a(theta)` on the set where a sharp constraint `c(theta) >= 0` vanishes, for `budget_s` s,
    on the logits `theta [n]` of one design from `0.1 * normal(seed)` (K near 0.5): a feasibility-first
    projected gradient method. `jacobian(theta) -> ((a, c), ok, their gradients [2, n])`, jitted.

    Each step is a Polyak step toward `c = 0`, `-c grad c / |grad c|^2` (Polyak's step for a minimum
    value known to be 0; it converges linearly where `c` is sharp, as the modulus of a residual is), and,
    only where the design is feasible (`c <= tolerance`), plus an ascent of `learning_rate` along `grad a`
    projected off `grad c` and normalised; the step's norm is capped at 1. A step to a design that is not
    `ok` or not finite is undone and the step size halved from then on. The best design is the feasible
    one of largest `a`, or while none is feasible the one of largest `exp(a) / c`; `Found.value` is its
    `exp(a) / c` (the gain ratio, for `a` a log numerator and `c` its denominator)."""
    theta = 0.1 * jax.random.normal(jax.random.PRNGKey(seed), (n,), jnp.float64)
    carry = {"theta": theta, "scale": 1.0, "previous": None, "k": np.asarray(jax.nn.sigmoid(theta)),
             "feasible": False, "best": -np.inf, "value": -np.inf}

    def step(g):
        (a, c), ok, jac = jacobian(carry["theta"])
        a, c, jac = float(a), float(c), np.asarray(jac)  # the step's arithmetic on the host, not eager JAX ops
        if not (bool(ok) and np.isfinite(a) and np.isfinite(c) and np.isfinite(jac).all()):
            if carry["previous"] is None:
                raise RuntimeError("feasible_ascent: the starting design is not valid")
            carry["theta"] = carry["previous"]
            carry["scale"] /= 2
            return
        feasible = c <= tolerance
        ratio = math.exp(a) / c if c > 0 else math.inf
        if (feasible and (not carry["feasible"] or a > carry["best"])) or (not carry["feasible"] and ratio > carry["value"]):
            carry.update(k=np.asarray(jax.nn.sigmoid(carry["theta"])), feasible=feasible, best=a, value=ratio)
        ga, gc = jac[0], jac[1]
        norm_c = max(gc @ gc, 1e-300)
        update = -(c / norm_c) * gc
        if feasible:
            along = ga - (ga @ gc / norm_c) * gc
            update = update + learning_rate * along / max(np.linalg.norm(along), 1e-300)
        update = update / max(np.linalg.norm(update), 1.0)
        carry["previous"] = carry["theta"]
        carry["theta"] = carry["theta"] + carry["scale"] * update

    steps, wall = _for_budget(budget_s, step, carry)
    return Found(carry["k"], carry["value"], steps, steps, wall)


def stiffness_of(k_fraction: np.ndarray, scene: Scene) -> np.ndarray:
    """Each disk's stiffness `[..., N]` of fractions `K` of the scene's range (`1 + 9 K` at 1 and 10)."""
    return scene.k_soft + (scene.k_stiff - scene.k_soft) * np.asarray(k_fraction, np.float64)


def confirmed(k_fraction: np.ndarray, scene: Scene, gate: str, replicas: int, seed: int) -> list[dict]:
    """The confirmed record (`confirm.record`) of each material of fractions `K [G, N]`: the gate's
    gain-ratio (`"andness"` for AND, `"xorness"` for XOR, ...) at the scene's first tone on `replicas`
    fresh replicas (from replica 1, seed `seed`), its standard error, `valid`, the chaos flags per case,
    and the replica-mean gains of the driven cases (`gains`) beside it. (`confirm.confirm` takes binary
    genomes only; this is its non-adaptive path for `Materials`.)"""
    goal, name = Objective((gate,)), f"{gate.lower()}ness"
    m = Materials(stiffness_of(np.atleast_2d(k_fraction), scene))
    values, sound = goal.sample(m, scene, replicas, first_replica=1, seed=seed)
    f, sem = goal.score(values, sound)
    chaotic = measurement.replica_summary(values, 1, measurement.chaos_floor(scene)).chaotic
    gains = measurement.driven(values).mean(1)[:, 0]  # [G, cases]
    out = []
    for fi, si, ci, gi in zip(f, sem, chaotic, gains):
        valid = bool(np.isfinite(fi).all())
        rec = confirm.record({name: fi[0]}, {name: si[0]}, valid, ci, replicas, seed)
        rec["gains"] = dict(zip(measurement.case_names(len(gi)), (float(g) if valid else None for g in gi)))
        out.append(rec)
    return out


def entry(found: Found, scene: Scene, gate: str, replicas: int, seed: int) -> dict:
    """One (method, seed)'s results entry: the search's best `found` confirmed (`confirmed`, fresh
    replicas from seed `seed`), its wall time, its own value of the gate's ratio (`search_<gate>ness`,
    None where not finite), its evaluations and steps, and its design `k_fraction`."""
    name = f"{gate.lower()}ness"
    return {"confirmed": confirmed(found.k_fraction[None], scene, gate, replicas, seed)[0], "wall_s": found.wall_s,
            f"search_{name}": float(found.value) if np.isfinite(found.value) else None,
            "evaluations": found.evaluations, "steps": found.steps, "k_fraction": np.asarray(found.k_fraction).tolist()}
