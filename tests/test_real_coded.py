"""SBX and polynomial mutation against pymoo's own functions, fed the same uniform draws."""

import jax.numpy as jnp
import numpy as np
from pymoo.operators.crossover.sbx import cross_sbx
from pymoo.operators.mutation.pm import mut_pm

from jaxgran.search import real_coded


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


def test_ask_keeps_bounds_and_shape():
    import jax

    pop = jnp.asarray(np.random.default_rng(2).uniform(1, 10, (20, 30)))
    kids = real_coded.ask(jax.random.PRNGKey(0), pop, jnp.ones(30), jnp.full(30, 10.0))
    assert kids.shape == (20, 30) and float(kids.min()) >= 1 and float(kids.max()) <= 10
    assert not np.allclose(kids, pop)
