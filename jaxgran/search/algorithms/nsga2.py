"""NSGA-II over bit strings, in JAX: fixed shapes, jittable, in evosax's `init / ask / tell` style.

Objectives are maximised. The selection pieces follow the references exactly: `non_dominated_rank` is
Deb's non-dominated sorting (pymoo's fronts), `crowding_distance` is DEAP's `assignCrowdingDist`
(per front, each objective normalised by its range on that front times the number of objectives,
infinite at the front's ends, ties kept in input order), `survive` takes whole fronts in rank order and
cuts the last one by descending crowding. Variation is the paper's (docs/protocol.md, section 8):
uniform parents; each offspring is either a one-point-crossover child or a bit-flip mutant. The score
of a population is `jaxgran.search.algorithms.hypervolume`.

Every verb takes the PRNG key first; a state holds one run, and `jax.vmap` advances several runs at once.
Individuals that could not be evaluated (FIRE did not converge, a run blew up) get `-inf` objectives, so
they rank below every valid one.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

Array = jax.Array


class Params(NamedTuple):
    """Search parameters: offspring share made by crossover, per-bit flip probability of a mutant."""

    crossover: float = 0.2
    bit_flip: float = 0.05


class State(NamedTuple):
    """One run: the population `[mu, L]` (int8 bits), its objectives `[mu, M]` and the generations told
    so far (int32; a run starts as `State(population, objectives, 0)` from `init`'s evaluated population)."""

    population: Array
    objectives: Array
    generation: Array


@jax.jit  # called on the host too (`first_front`, a search's loop): unjitted, its scan compiled anew each call
def non_dominated_rank(f: Array) -> Array:
    """Front index of each point of `f [n, M]` (0 = non-dominated; maximised; equal points share a front)."""
    n = f.shape[0]
    ge = jnp.all(f[None, :, :] >= f[:, None, :], axis=-1)
    gt = jnp.any(f[None, :, :] > f[:, None, :], axis=-1)
    dominated_by = ge & gt  # [i, j]: j dominates i

    def peel(carry):  # the next front: the remaining points no remaining point dominates (one at least)
        rank, remaining, front = carry
        free = remaining & ~jnp.any(dominated_by & remaining[None, :], axis=1)
        return jnp.where(free, front, rank), remaining & ~free, front + 1

    # as many peels as fronts, not n (5000 random materials: 133 fronts, 0.7 s instead of 26)
    start = (jnp.full(n, n, jnp.int32), jnp.ones(n, bool), jnp.int32(0))
    rank, _, _ = jax.lax.while_loop(lambda carry: jnp.any(carry[1]), peel, start)
    return rank


def first_front(f) -> np.ndarray:
    """Indices of the valid (finite) non-dominated points of `f [n, M]`, in order, on the host: the
    front a search reports (invalid individuals carry `-inf` and never dominate a valid one)."""
    valid = np.flatnonzero(np.isfinite(np.asarray(f)).all(-1))
    if len(valid) == 0:
        return valid
    return valid[np.asarray(non_dominated_rank(jnp.asarray(f)[valid])) == 0]


def crowding_distance(f: Array, rank: Array) -> Array:
    """DEAP's crowding distance of each point of `f [n, M]` within its front `rank [n]`."""
    n, m = f.shape
    order = jnp.arange(n)
    distance = jnp.zeros(n, f.dtype)
    for i in range(m):  # each objective re-sorts the previous order stably, as DEAP does
        order = order[jnp.argsort(f[order, i], stable=True)]
        order = order[jnp.argsort(rank[order], stable=True)]
        value, front = f[order, i], rank[order]
        first = jnp.concatenate([jnp.array([True]), front[1:] != front[:-1]])
        last = jnp.concatenate([front[1:] != front[:-1], jnp.array([True])])
        low = jax.ops.segment_min(value, front, num_segments=n)[front]
        high = jax.ops.segment_max(value, front, num_segments=n)[front]
        span = m * (high - low)
        step = (jnp.roll(value, -1) - jnp.roll(value, 1)) / jnp.where(span > 0, span, 1)
        add = jnp.where(first | last, jnp.inf, jnp.where(span > 0, step, 0.0))
        distance = distance.at[order].add(add)
    return distance


def survive(f: Array, k: int) -> Array:
    """Indices `[k]` of the NSGA-II survivors of `f [n, M]`: fronts in order, the cut front by crowding."""
    rank = non_dominated_rank(f)
    crowd = crowding_distance(f, rank)
    order = jnp.argsort(-crowd, stable=True)
    order = order[jnp.argsort(rank[order], stable=True)]
    return order[:k]


def init(key: Array, mu: int, length: int) -> Array:
    """A uniform random population `[mu, length]` (int8 bits); evaluate it, then build its `State`."""
    return jax.random.bernoulli(key, 0.5, (mu, length)).astype(jnp.int8)


def ask(key: Array, state: State, params: Params) -> Array:
    """Offspring `[mu, L]`: each a one-point crossover child (prob. `params.crossover`) of two uniform
    parents, or else a bit-flip mutant (each bit with prob. `params.bit_flip`) of one uniform parent."""
    mu, length = state.population.shape
    k_kind, k_a, k_b, k_cut, k_flip = jax.random.split(key, 5)
    a = state.population[jax.random.randint(k_a, (mu,), 0, mu)]
    b = state.population[jax.random.randint(k_b, (mu,), 0, mu)]
    cut = jax.random.randint(k_cut, (mu, 1), 1, length)
    child = jnp.where(jnp.arange(length)[None, :] < cut, a, b)
    mutant = a ^ jax.random.bernoulli(k_flip, params.bit_flip, (mu, length)).astype(jnp.int8)
    crossover = jax.random.bernoulli(k_kind, params.crossover, (mu, 1))
    return jnp.where(crossover, child, mutant)


def ask_distinct(key: Array, state: State, params: Params, attempts: int = 4) -> Array:
    """Offspring as `ask`, with duplicates eliminated as pymoo does: `attempts` batches are drawn and
    the first `mu` that repeat neither a parent nor an earlier offspring are kept (topped up with
    repeats only when fewer are distinct)."""
    mu = state.population.shape[0]
    draws = jax.vmap(lambda k: ask(k, state, params))(jax.random.split(key, attempts)).reshape(attempts * mu, -1)
    same = jnp.all(draws[:, None, :] == draws[None, :, :], axis=-1)
    earlier = jnp.any(jnp.tril(same, k=-1), axis=1)
    known = jnp.any(jnp.all(draws[:, None, :] == state.population[None, :, :], axis=-1), axis=1)
    order = jnp.argsort(earlier | known, stable=True)
    return draws[order[:mu]]


def tell(key: Array, offspring: Array, objectives: Array, state: State, params: Params) -> State:
    """(mu + lambda) survival over the parents and their evaluated `offspring [lambda, L]` (`objectives
    [lambda, M]`). evosax's `tell(key, population, fitness, state, params)`; survival is deterministic, so
    `key` and `params` go unused."""
    del key, params
    pool = jnp.concatenate([state.population, offspring])
    f = jnp.concatenate([state.objectives, objectives])
    keep = survive(f, state.population.shape[0])
    return State(pool[keep], f[keep], state.generation + 1)

