"""Real-coded variation for NSGA-II in JAX, as pymoo defines it: simulated binary crossover (SBX) and
polynomial mutation (PM) over variables bounded by `[low, high]`, with pymoo's NSGA-II defaults.

pymoo's `cross_sbx` and `mut_pm` are reproduced number for number from the same uniform draws
(`sbx_from`, `pm_from`; tested against pymoo's functions fed the same draws). Around them, as pymoo's
operators do: a mating is crossed with probability `crossover` (0.9) else its parents are copied, and
a child is mutated with probability `mutation` (0.9), each variable with probability
`min(0.5, 1/n)`. `ask` pairs uniform parents; survival is `nsga2.tell`'s.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

Array = jax.Array


class Params(NamedTuple):
    """pymoo's NSGA-II defaults: SBX (`eta_c` 15, per-mating `crossover` 0.9, per-variable 0.5, exchange
    0.5), PM (`eta_m` 20, per-child `mutation` 0.9, per-variable `None`: `min(0.5, 1/n)`)."""

    eta_c: float = 15.0
    crossover: float = 0.9
    variable_crossover: float = 0.5
    exchange: float = 0.5
    eta_m: float = 20.0
    mutation: float = 0.9
    variable_mutation: float | None = None


def sbx_from(u_cross: Array, u_beta: Array, u_swap: Array, x0: Array, x1: Array, low: Array, high: Array,
             params: Params = Params(), eps: float = 1e-14) -> tuple[Array, Array]:
    """pymoo's `cross_sbx` of parents `x0, x1 [..., n]` from uniforms `[..., n]` each: which variables
    cross, the spread `beta`, and the exchange between the two children. Returns the two children."""
    cross = (u_cross < params.variable_crossover) & (jnp.abs(x0 - x1) > eps) & (low != high)
    smaller = x0 < x1
    y1, y2 = jnp.where(smaller, x0, x1), jnp.where(smaller, x1, x0)
    delta = jnp.where(cross, y2 - y1, 1.0)
    power = 1.0 / (params.eta_c + 1.0)

    def beta_q(beta):
        alpha = 2.0 - beta ** -(params.eta_c + 1.0)
        return jnp.where(u_beta <= 1.0 / alpha, (u_beta * alpha) ** power, (1.0 / (2.0 - u_beta * alpha)) ** power)

    c1 = 0.5 * ((y1 + y2) - beta_q(1.0 + 2.0 * (y1 - low) / delta) * delta)
    c2 = 0.5 * ((y1 + y2) + beta_q(1.0 + 2.0 * (high - y2) / delta) * delta)
    child1, child2 = jnp.where(smaller, c1, c2), jnp.where(smaller, c2, c1)
    swap = (u_swap < params.exchange) ^ (x0 > x1)
    child1, child2 = jnp.where(swap, child2, child1), jnp.where(swap, child1, child2)
    clamp = lambda c, x: jnp.clip(jnp.where(cross, c, x), low, high)
    return clamp(child1, x0), clamp(child2, x1)


def pm_from(u_mutate: Array, u_delta: Array, x: Array, low: Array, high: Array, params: Params = Params()) -> Array:
    """pymoo's `mut_pm` of `x [..., n]` from uniforms `[..., n]`: which variables mutate, and by how much."""
    n = x.shape[-1]
    prob = min(0.5, 1.0 / n) if params.variable_mutation is None else params.variable_mutation
    mutate = (u_mutate < prob) & (low != high)
    span = jnp.where(low != high, high - low, 1.0)
    d1, d2 = (x - low) / span, (high - x) / span
    power = 1.0 / (params.eta_m + 1.0)
    below = 2.0 * u_delta + (1.0 - 2.0 * u_delta) * (1.0 - d1) ** (params.eta_m + 1.0)
    above = 2.0 * (1.0 - u_delta) + 2.0 * (u_delta - 0.5) * (1.0 - d2) ** (params.eta_m + 1.0)
    delta_q = jnp.where(u_delta <= 0.5, below ** power - 1.0, 1.0 - above ** power)
    return jnp.where(mutate, jnp.clip(x + delta_q * span, low, high), x)


def ask(key: Array, population: Array, low: Array, high: Array, params: Params = Params()) -> Array:
    """Offspring `[mu, n]` of a population `[mu, n]`: `ceil(mu / 2)` matings of uniform parents, each
    crossed (SBX) with probability `params.crossover`, then each child mutated (PM) with probability
    `params.mutation`; for odd `mu` the last mating's second child is dropped, as pymoo does."""
    mu, n = population.shape
    pairs = (mu + 1) // 2
    keys = jax.random.split(key, 8)
    a = population[jax.random.randint(keys[0], (pairs,), 0, mu)]
    b = population[jax.random.randint(keys[1], (pairs,), 0, mu)]
    u = lambda k: jax.random.uniform(k, (pairs, n), population.dtype)
    c1, c2 = sbx_from(u(keys[2]), u(keys[3]), u(keys[4]), a, b, low, high, params)
    crossed = jax.random.uniform(keys[5], (pairs, 1)) < params.crossover
    children = jnp.concatenate([jnp.where(crossed, c1, a), jnp.where(crossed, c2, b)])[:mu]
    k_var, k_delta = jax.random.split(keys[6])
    uniforms = lambda k: jax.random.uniform(k, (mu, n), population.dtype)
    mutants = pm_from(uniforms(k_var), uniforms(k_delta), children, low, high, params)
    mutated = jax.random.uniform(keys[7], (mu, 1)) <= params.mutation
    return jnp.where(mutated, mutants, children)
