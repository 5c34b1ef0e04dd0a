"""NSGA-II pieces against pymoo (non-dominated sorting) and DEAP (crowding distance).

Provenance of the constants: seeds and sizes are arbitrary and fixed; statistical bounds are a number
of binomial standard deviations (worked out where used); hypervolumes of small sets are worked out by
hand; rtol 1e-12 against pymoo/DEAP is float64 rounding of sums of a few terms.
"""

import jax
import numpy as np
import pytest
from deap import base, creator, tools
from pymoo.util.nds.non_dominated_sorting import NonDominatedSorting

from jaxgran.search.algorithms import nsga2
from jaxgran.search.algorithms.hypervolume import hypervolume


def objective_sets():
    rng = np.random.default_rng(3)
    for m in (2, 3):
        for n in (1, 2, 17, 60):
            yield rng.integers(0, 6, (n, m)).astype(float)  # many ties and duplicates
            yield rng.normal(size=(n, m))


def pymoo_rank(f):
    rank = np.empty(len(f), int)
    for r, front in enumerate(NonDominatedSorting().do(-f)):
        rank[front] = r
    return rank


def deap_crowding(f, rank):
    m = f.shape[1]
    if not hasattr(creator, f"Max{m}"):
        creator.create(f"Max{m}", base.Fitness, weights=(1.0,) * m)
        creator.create(f"Individual{m}", list, fitness=getattr(creator, f"Max{m}"))
    distance = np.empty(len(f))
    for r in np.unique(rank):
        members = np.flatnonzero(rank == r)
        front = []
        for i in members:
            individual = getattr(creator, f"Individual{m}")([])
            individual.fitness.values = tuple(f[i])
            front.append(individual)
        tools.emo.assignCrowdingDist(front)
        distance[members] = [ind.fitness.crowding_dist for ind in front]
    return distance


@pytest.mark.parametrize("f", list(objective_sets()))
def test_rank_and_crowding_match_references(f):
    rank = np.asarray(jax.jit(nsga2.non_dominated_rank)(f))
    np.testing.assert_array_equal(rank, pymoo_rank(f))
    crowd = np.asarray(jax.jit(nsga2.crowding_distance)(f, rank))
    np.testing.assert_allclose(crowd, deap_crowding(f, rank), rtol=1e-12)


@pytest.mark.parametrize("f", [f for f in objective_sets() if len(f) > 2])
def test_survivors_are_a_valid_selection(f):
    k = len(f) // 2
    keep = np.asarray(nsga2.survive(f, k))
    assert len(set(keep.tolist())) == k
    rank = pymoo_rank(f)
    crowd = deap_crowding(f, rank)
    cut = rank[keep].max()
    assert (np.isin(np.flatnonzero(rank < cut), keep)).all()  # every better front whole
    dropped = np.setdiff1d(np.flatnonzero(rank == cut), keep)
    if len(dropped):
        assert crowd[keep[rank[keep] == cut]].min() >= crowd[dropped].max()


def test_invalid_individuals_rank_last():
    f = np.array([[1.0, 2.0], [-np.inf, -np.inf], [0.1, 0.1], [3.0, 0.5]])
    rank = np.asarray(nsga2.non_dominated_rank(f))
    assert rank[1] == rank.max() and (rank[[0, 2, 3]] < rank[1]).all()
    assert 1 not in np.asarray(nsga2.survive(f, 3)).tolist()


def test_variation_statistics():
    key = jax.random.PRNGKey(0)
    zeros = np.zeros((50, 30), np.int8)
    state = nsga2.State(zeros, np.zeros((50, 2)), 0)
    ask = jax.jit(lambda k, s, p: jax.vmap(lambda kk: nsga2.ask(kk, s, p))(jax.random.split(k, 400)))
    mutants = np.asarray(ask(key, state, nsga2.Params(crossover=0.0, bit_flip=0.05)))
    assert abs(mutants.mean() - 0.05) < 0.003  # 600000 bits: binomial std 2.8e-4, so ~11 sigma
    half = np.concatenate([zeros[:25], 1 - zeros[25:]])
    children = np.asarray(ask(key, nsga2.State(half, np.zeros((50, 2)), 0), nsga2.Params(0.2, 0.0)))
    mixed = (children.min(-1) != children.max(-1)).mean()  # only a crossover of unlike parents mixes
    # crossover 0.2 x unlike parents 0.5, over 20000 children: binomial std 2.1e-3, so ~5 sigma
    assert abs(mixed - 0.2 * 0.5) < 0.01


def test_hypervolume():
    assert hypervolume(np.array([[1.0, 1.0]])) == 1.0
    # [0,2]x[0,1] and [0,1]x[0,2] overlap in [0,1]^2: 2 + 2 - 1; (0.5, 0.5) is dominated
    np.testing.assert_allclose(hypervolume(np.array([[2.0, 1.0], [1.0, 2.0], [0.5, 0.5]])), 3.0)
    assert hypervolume(np.array([[np.inf, 1.0], [-1.0, 2.0]])) == 0.0


@pytest.mark.parametrize("m", [2, 3, 4])
def test_hypervolume_equals_pymoo(m):
    from pymoo.indicators.hv import HV

    f = np.random.default_rng(m).random((40, m))
    f[:6] = f[6:12]  # duplicates
    f[12:15, 0] = f[15, 0]  # ties in one objective
    np.testing.assert_allclose(hypervolume(f, 0.1), HV(ref_point=np.full(m, -0.1))(-f), rtol=1e-12)


@pytest.mark.slow
def test_distinct_offspring():
    population = np.array(nsga2.init(jax.random.PRNGKey(1), 50, 30))
    population[25:] = population[:25]  # a population full of duplicates, as the paper's loop makes
    state = nsga2.State(population, np.zeros((50, 2)), 0)
    plain = np.asarray(nsga2.ask(jax.random.PRNGKey(2), state, nsga2.Params()))
    distinct = np.asarray(jax.jit(nsga2.ask_distinct)(jax.random.PRNGKey(2), state, nsga2.Params()))
    known = {g.tobytes() for g in population}
    assert len({g.tobytes() for g in distinct}) == 50
    assert not known & {g.tobytes() for g in distinct}
    assert len({g.tobytes() for g in plain} - known) < 50  # plain variation repeats parents


def test_tell_keeps_the_best_of_parents_and_offspring():
    """`tell(key, offspring, objectives, state, params)`, evosax's order, vmapped over runs as the
    experiment does: (mu + lambda) survival."""
    parents = np.array([[[0.0, 3.0], [1.0, 1.0], [3.0, 0.0]]])
    state = nsga2.State(np.zeros((1, 3, 4), np.int8), parents, np.zeros(1, np.int32))
    offspring = np.ones((1, 3, 4), np.int8)
    f = np.array([[[2.0, 2.0], [0.5, 0.5], [0.0, 0.0]]])  # the first dominates parent 1, the others are dominated
    tell = jax.jit(jax.vmap(nsga2.tell, (0, 0, 0, 0, None)))
    state = tell(jax.random.split(jax.random.PRNGKey(0), 1), offspring, f, state, nsga2.Params())
    assert {tuple(o) for o in np.asarray(state.objectives[0]).tolist()} == {(0.0, 3.0), (3.0, 0.0), (2.0, 2.0)}
    assert int(state.generation[0]) == 1
