"""Age-fitness Pareto optimisation (AFPO; Schmidt and Lipson, 2011) in JAX, in evosax's `init / ask /
tell` style, as the same authors ran it for GECCO 2023 (`rules="gecco2023"`, the default; docs/protocol.md,
"GECCO 2023") and for EvoApplications 2022 (`rules="evoapps2022"`, below).

A population of `P` genomes, each with an age and a fitness vector `[K]` (maximised). A generation:
every genome ages by one; `P - 1` children are mutated copies of uniformly drawn parents (a child keeps
its parent's age) and one newcomer is drawn at random (age 0); the `2P` are then reduced back to `P` by
random pairwise tournaments: of two distinct genomes drawn at random, one that dominates the other
(younger or as young, and at least as fit in every objective, better somewhere; full ties go to the
older ID) removes it. When more than `P` genomes were non-dominated at the start of the reduction,
a pair within `close` of each other in genotype removes the one whose `tiebreak` is lexicographically
smaller, and after `2P` draws any undecided pair removes its second genome.

The EvoApplications 2022 rules (AtoosaParsa/AcousticLogicGates, `afpo_seed_binary.py`, after David
Matthews' AFPO): a generation adds `P - 2` mutated copies of uniform parents and one newcomer (their
`Expand` makes `P - 1` mutants, and `Inject` then overwrites the last with the newcomer), so `2P - 1`
genomes; their reduction (`Contract`) draws an aggressor and a distinct defender uniformly among the
first `P` places of the current list (parents in order, then the mutants, the newcomer last; a removed
genome's followers move up one place), and removes the defender when the aggressor dominates it
(`dominates_evoapps2022`), until `P` remain. Their loop has no other end; after `MAX_DRAWS` draws this
one keeps the first `P` remaining. No close-pair rule.

The genome is any pytree with a leading population axis, its operators supplied by the problem
(`Problem`): `random(key) -> genome` draws one, `mutate(key, genome) -> genome` one child, `close(a, b)
-> bool` the genotype test. Shapes are fixed and every verb is jittable; a state holds one run.
"""

from __future__ import annotations

from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp

Array = jax.Array
RULES = ("gecco2023", "evoapps2022")
MAX_DRAWS = 100_000  # draws of the EvoApplications reduction before it keeps the first P (their loop has no end)


class Problem(NamedTuple):
    """The genome's operators (static): `random(key) -> genome`, `mutate(key, genome) -> genome`, and
    `close(a, b) -> bool`, each on one genome (no population axis)."""

    random: Callable
    mutate: Callable
    close: Callable


class State(NamedTuple):
    """One run: `genomes` (pytree, leading axis `P`), `fitness [P, K]` (maximised; `-inf` where invalid),
    `tiebreak [P, K]` (the close-pair rule's values), `age [P]`, `ids [P]` (int32, the order genomes were
    made in), `next_id` and `generation` (int32; 0 until the first population is told)."""

    genomes: object
    fitness: Array
    tiebreak: Array
    age: Array
    ids: Array
    next_id: Array
    generation: Array


class Offspring(NamedTuple):
    """What `ask` proposes: `genomes` (leading axis `P`), their `age [P]` and `ids [P]`."""

    genomes: object
    age: Array
    ids: Array


def init(key: Array, size: int, problem: Problem, objectives: int) -> State:
    """A state whose `P = size` genomes are drawn at random, not yet evaluated (`ask` proposes them)."""
    genomes = jax.vmap(problem.random)(jax.random.split(key, size))
    empty = jnp.full((size, objectives), -jnp.inf)
    ids = jnp.arange(size, dtype=jnp.int32)
    return State(genomes, empty, empty, jnp.zeros(size, jnp.int32), ids, jnp.int32(size), jnp.int32(0))


def _rules(rules: str) -> str:
    if rules not in RULES:
        raise ValueError(f"rules must be one of {RULES}, got {rules!r}")
    return rules


def ask(key: Array, state: State, problem: Problem, rules: str = "gecco2023") -> Offspring:
    """The genomes to evaluate: at generation 0 the initial population; after it `P - 1` (gecco2023) or
    `P - 2` (evoapps2022) mutated copies of uniform parents, aged with their parents (this generation's
    ageing included), then one newcomer. Under evoapps2022 the children only: generation 0 is `start`."""
    size = state.age.shape[0]
    mutants_made = size - 1 if _rules(rules) == "gecco2023" else size - 2

    def children():
        k_parent, k_mutate, k_new = jax.random.split(key, 3)
        parents = jax.random.randint(k_parent, (mutants_made,), 0, size)
        picked = jax.tree.map(lambda a: a[parents], state.genomes)
        mutants = jax.vmap(problem.mutate)(jax.random.split(k_mutate, mutants_made), picked)
        newcomer = problem.random(k_new)
        genomes = jax.tree.map(lambda m, n: jnp.concatenate([m, n[None]]), mutants, newcomer)
        age = jnp.concatenate([state.age[parents] + 1, jnp.zeros(1, jnp.int32)])
        return Offspring(genomes, age, state.next_id + jnp.arange(mutants_made + 1, dtype=jnp.int32))

    if rules == "evoapps2022":  # P - 1 offspring, not P: generation 0 is `start`'s
        return children()
    first = Offspring(state.genomes, state.age, state.ids)
    return jax.lax.cond(state.generation == 0, lambda: first, children)


def dominates(age: Array, fitness: Array, ids: Array) -> Array:
    """`[n, n]`: genome `i` dominates `j` (AFPO's relation: age minimised, fitness `[n, K]` maximised,
    full ties to the older ID)."""
    a = (age[:, None] <= age[None, :]) & jnp.all(fitness[:, None] >= fitness[None, :], axis=-1)
    strictly = (age[:, None] < age[None, :]) | jnp.any(fitness[:, None] > fitness[None, :], axis=-1)
    return a & (strictly | (ids[:, None] < ids[None, :]))


def dominates_evoapps2022(age: Array, fitness: Array, ids: Array) -> Array:
    """`[n, n]`: genome `i` dominates `j` by the EvoApplications 2022 rule (their `GENOME.Dominates`, on
    a fitness `[n]` maximised): at least as fit and at most as old, and then either fitter at the same
    age, or newer (a larger ID)."""
    ge = (fitness[:, None] >= fitness[None, :]) & (age[:, None] <= age[None, :])
    fitter_same_age = (fitness[:, None] != fitness[None, :]) & (age[:, None] == age[None, :])
    return ge & (fitter_same_age | (ids[:, None] > ids[None, :]))


def reduce_evoapps2022(key: Array, fitness: Array, age: Array, ids: Array, size: int) -> Array:
    """Indices `[size]` of the survivors of `n >= size` genomes (in list order), by the EvoApplications
    2022 `Contract` (module docstring) on fitness `[n]` (maximised)."""
    n = age.shape[0]
    dom = dominates_evoapps2022(age, fitness, ids)
    place = lambda alive, r: jnp.argmax(jnp.cumsum(alive) == r + 1)  # the genome at place r of the list

    def body(carry):
        alive, draws, k = carry
        k, k_a, k_d = jax.random.split(k, 3)
        a = jax.random.randint(k_a, (), 0, size)
        d = jax.random.randint(k_d, (), 0, size - 1)
        d = d + (d >= a)  # uniform among the other places, as their redraw is
        i, j = place(alive, a), place(alive, d)
        return jnp.where(dom[i, j], alive & (jnp.arange(n) != j), alive), draws + 1, k

    alive, _, _ = jax.lax.while_loop(lambda c: (jnp.sum(c[0]) > size) & (c[1] < MAX_DRAWS), body,
                                     (jnp.ones(n, bool), jnp.int32(0), key))
    return jnp.argsort(~alive, stable=True)[:size]


def _lexicographic_ge(a: Array, b: Array) -> Array:
    """`a >= b` compared as Python compares lists: at the first place they differ, or equal."""
    differ = a != b
    first = jnp.argmax(differ)
    return ~jnp.any(differ) | (a[first] > b[first])


def reduce(key: Array, genomes, fitness: Array, tiebreak: Array, age: Array, ids: Array, size: int,
           problem: Problem) -> Array:
    """Indices `[size]` of the survivors of `n >= size` genomes, in their order, by AFPO's random
    pairwise tournaments (module docstring)."""
    n = age.shape[0]
    dom = dominates(age, fitness, ids)
    crowded = jnp.sum(~jnp.any(dom, axis=0)) > size  # more non-dominated genomes than places
    slots = jnp.arange(n)

    def body(carry):
        alive, count, k = carry
        k, k_i, k_j = jax.random.split(k, 3)
        i = jax.random.categorical(k_i, jnp.where(alive, 0.0, -jnp.inf))
        j = jax.random.categorical(k_j, jnp.where(alive & (slots != i), 0.0, -jnp.inf))
        count = count + 1
        take = lambda x: jax.tree.map(lambda a: a[x], genomes)
        close = problem.close(take(i), take(j))
        keep_i = _lexicographic_ge(tiebreak[i], tiebreak[j])
        loser = jnp.where(dom[i, j], j, jnp.where(dom[j, i], i, jnp.where(
            crowded & close, jnp.where(keep_i, j, i), jnp.where(crowded & (count > 2 * size), j, -1))))
        alive = jnp.where(loser >= 0, alive & (slots != loser), alive)
        return alive, count, k

    alive, _, _ = jax.lax.while_loop(lambda c: jnp.sum(c[0]) > size, body, (jnp.ones(n, bool), jnp.int32(0), key))
    return jnp.argsort(~alive, stable=True)[:size]


def tell(key: Array, offspring: Offspring, fitness: Array, state: State, problem: Problem,
         tiebreak: Array | None = None, rules: str = "gecco2023") -> State:
    """Record the evaluated `offspring` (`fitness [P, K]`, maximised; `tiebreak [P, K]`, default the
    fitness). Generation 0: they are the population. After it: parents (aged) and offspring, reduced
    to `P` (`reduce`; under evoapps2022, `reduce_evoapps2022` on the first objective, and generation 0
    is `start`'s)."""
    tiebreak = fitness if tiebreak is None else tiebreak
    size = state.age.shape[0]
    evoapps = _rules(rules) == "evoapps2022"

    def first():
        return State(offspring.genomes, fitness, tiebreak, offspring.age, offspring.ids, state.next_id,
                     state.generation + 1)

    def later():
        genomes = jax.tree.map(lambda a, b: jnp.concatenate([a, b]), state.genomes, offspring.genomes)
        f = jnp.concatenate([state.fitness, fitness])
        t = jnp.concatenate([state.tiebreak, tiebreak])
        age = jnp.concatenate([state.age + 1, offspring.age])
        ids = jnp.concatenate([state.ids, offspring.ids])
        keep = (reduce_evoapps2022(key, f[:, 0], age, ids, size) if evoapps else
                reduce(key, genomes, f, t, age, ids, size, problem))
        return State(jax.tree.map(lambda a: a[keep], genomes), f[keep], t[keep], age[keep], ids[keep],
                     state.next_id + size, state.generation + 1)

    if evoapps:  # generation 0 is `start`'s
        return later()
    return jax.lax.cond(state.generation == 0, first, later)


def start(state: State, fitness: Array, tiebreak: Array | None = None) -> State:
    """Generation 0 under evoapps2022 (whose `ask` proposes `P - 1` children, not the initial `P`): the
    initial genomes `state.genomes`, evaluated (`fitness [P, K]`), are the population."""
    tiebreak = fitness if tiebreak is None else tiebreak
    return state._replace(fitness=fitness, tiebreak=tiebreak, generation=state.generation + 1)


def best(state: State) -> Array:
    """Index of the authors' reported best: scanning the population in order, the current best is
    replaced by a genome strictly fitter in every objective (`findBestGenome`)."""

    def step(b, i):
        better = jnp.all(state.fitness[i] > state.fitness[b])
        return jnp.where(better, i, b), None

    index, _ = jax.lax.scan(step, jnp.int32(0), jnp.arange(state.age.shape[0], dtype=jnp.int32))
    return index
