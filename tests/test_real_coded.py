"""SBX and polynomial mutation against pymoo's own functions, fed the same uniform draws."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from pymoo.operators.crossover.sbx import cross_sbx
from pymoo.operators.mutation.pm import mut_pm

from jaxgran.search.algorithms import real_coded


class Draws:
    """A stand-in for pymoo's `random_state`: each `random(shape)` call returns the next given array."""

    def __init__(self, *arrays):
        self.arrays = list(arrays)

    def random(self, shape):
        out = self.arrays.pop(0)
        assert out.shape == tuple(np.atleast_1d(shape)), (out.shape, shape)
        return out


def test_sbx_matches_pymoo():
    rng = np.random.default_rng(0)
    m, n = 200, 30
    low, high = np.ones(n), np.full(n, 10.0)
    x = rng.uniform(1, 10, (2, m, n))
    x[1, :5] = x[0, :5]  # identical parents do not cross
    x[:, 5:10, 0] = 1.0  # at a bound
    u_cross, u_beta, u_swap = rng.random((3, m, n))
    cross = (u_cross < 0.5) & (np.abs(x[0] - x[1]) > 1e-14)
    theirs = cross_sbx(x.copy(), low, high, np.full((m, 1), 15.0), np.full((m, 1), 0.5), np.full((m, 1), 0.5),
                       random_state=Draws(u_cross, u_beta[cross], u_swap[cross]))
    ours = real_coded.sbx_from(*map(jnp.asarray, (u_cross, u_beta, u_swap, x[0], x[1], low, high)))
    np.testing.assert_allclose(np.stack(ours), theirs, rtol=1e-13, atol=1e-13)
    assert (np.stack(ours) != x).any(axis=0).mean() > 0.3


def test_polynomial_mutation_matches_pymoo():
    rng = np.random.default_rng(1)
    m, n = 300, 30
    low, high = np.ones(n), np.full(n, 10.0)
    x = rng.uniform(1, 10, (m, n))
    x[:10, 3] = 10.0
    u_var, u_delta = rng.random((2, m, n))
    u_var[:, :2] = 0.0  # some variables always mutate, so that enough do
    mutate = u_var < 1 / n
    theirs = mut_pm(x.copy(), low, high, np.full(m, 20.0), np.full(m, 1 / n), False,
                    random_state=Draws(u_var, u_delta[mutate]))
    ours = real_coded.pm_from(*map(jnp.asarray, (u_var, u_delta, x, low, high)))
    np.testing.assert_allclose(ours, theirs, rtol=1e-13, atol=1e-13)
    assert ((np.asarray(ours) != x).sum(1) >= 2).all()


def _copies(kids, pop):
    """For each child, the index of the population member it equals exactly, or -1."""
    members = {row.tobytes(): i for i, row in enumerate(np.asarray(pop))}
    return np.array([members.get(row.tobytes(), -1) for row in np.asarray(kids)])


ASK = jax.jit(real_coded.ask)  # compiled once per population shape


@pytest.mark.slow
def test_ask_pairs_uniform_parents_and_keeps_odd_sizes():
    """Without crossover or mutation every child copies a parent: the parents are uniform over the
    population (chi-square), the two children of a mating are independent draws, and an odd population
    gets as many children as members."""
    rng = np.random.default_rng(2)
    low, high = jnp.ones(30), jnp.full(30, 10.0)
    pop = jnp.asarray(rng.uniform(1, 10, (20, 30)))
    copy = real_coded.Params(crossover=0.0, mutation=0.0)
    parents = np.concatenate([_copies(ASK(jax.random.PRNGKey(i), pop, low, high, copy), pop)
                              for i in range(100)])
    assert (parents >= 0).all()
    counts = np.bincount(parents, minlength=20)  # 2000 draws over 20 members: 100 expected each
    assert ((counts - 100) ** 2 / 100).sum() < 43.8  # chi-square, 19 dof, p = 0.001
    matings = parents.reshape(100, 2, 10)  # per call: first children, then second children
    assert (matings[:, 0] == matings[:, 1]).mean() < 0.1  # 1000 matings, 1/20 expected to draw one parent twice
    for mu in (1, 7, 19):
        odd = ASK(jax.random.PRNGKey(mu), pop[:mu], low, high)
        assert odd.shape == (mu, 30) and float(odd.min()) >= 1 and float(odd.max()) <= 10


def test_ask_crosses_and_mutates_at_its_rates():
    """The share of children that copy no member: `crossover` alone (0.9; 30 variables, each crossed
    with probability 0.5, so a crossed mating of two distinct parents changes both children), and
    `mutation` alone (0.9 per child, then each variable with probability 1/30: 0.9 (1 - (29/30)^30) =
    0.574). 4000 children each, so the binomial standard error is under 0.008."""
    rng = np.random.default_rng(3)
    low, high = jnp.ones(30), jnp.full(30, 10.0)
    pop = jnp.asarray(rng.uniform(1, 10, (4000, 30)))
    changed = lambda params: (_copies(ASK(jax.random.PRNGKey(4), pop, low, high, params), pop) < 0).mean()
    assert abs(changed(real_coded.Params(mutation=0.0)) - 0.9) < 0.03
    assert abs(changed(real_coded.Params(crossover=0.0)) - 0.9 * (1 - (29 / 30) ** 30)) < 0.03
    assert changed(real_coded.Params(crossover=0.0, mutation=0.0)) == 0
