"""The searches for a wall-time budget (`jaxgran.search.runs.budgeted`) on analytic objectives whose
optimum is known: each method's reported best is its objective's value at the design it returns, Adam
climbs a smooth peak to its top, undoes a step into an invalid region, and every method runs at least one
step on no budget.

Provenance of the constants: the peak `f(K) = exp(-|K - K*|^2 / 0.1)` at `K* = 0.3` in 12 dimensions is
arbitrary and smooth; Adam at learning rate 0.05 reaches it within 1e-3 in a few hundred steps (measured
at writing: 4e-6 after 0.5 s); rtol 1e-12 where the same float64 numbers come by another path."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxgran.search.runs import budgeted

N, TOP = 12, 0.3


def peak(k):
    return np.exp(-np.sum((np.asarray(k) - TOP) ** 2, axis=-1) / 0.1)


def log_peak_grad(valid_below=None):
    """`g(theta) -> ((log f, ok), grad)` of the peak on logits; `ok` False where a fraction exceeds `valid_below`."""
    def value(theta):
        k = jax.nn.sigmoid(theta)
        return -jnp.sum((k - TOP) ** 2) / 0.1, k

    vg = jax.jit(jax.value_and_grad(value, has_aux=True))

    def g(theta):
        (v, k), grad = vg(theta)
        ok = True if valid_below is None else bool(jnp.all(k < valid_below))
        return (v, ok), grad

    return g


@pytest.mark.parametrize("method", [pytest.param(m, marks=pytest.mark.slow) if m != "random" else m  # compiles
                                    for m in budgeted.BLACK_BOX])
def test_a_black_box_method_reports_the_value_of_the_design_it_returns(method):
    found = budgeted.blackbox(method, 0, 0.2, peak, N, 8)
    assert found.steps >= 1 and found.evaluations == 8 * found.steps and found.wall_s > 0
    assert found.k_fraction.shape == (N,) and (0 <= found.k_fraction).all() and (found.k_fraction <= 1).all()
    np.testing.assert_allclose(found.value, peak(found.k_fraction), rtol=1e-12)


def test_no_budget_still_runs_one_step():
    found = budgeted.blackbox("random", 1, 0.0, peak, N, 4)
    assert (found.steps, found.evaluations) == (1, 4)
    assert budgeted.adam(1, 0.0, log_peak_grad(), N, 0.05).steps == 1


def test_adam_climbs_a_smooth_peak_to_its_top_and_reports_its_best():
    found = budgeted.adam(0, 0.5, log_peak_grad(), N, 0.05)
    assert found.steps > 100
    np.testing.assert_allclose(found.k_fraction, TOP, atol=1e-3)
    np.testing.assert_allclose(found.value, peak(found.k_fraction), rtol=1e-12)


def test_adam_from_a_start_begins_there():
    start = np.full(N, 0.8)
    found = budgeted.adam(0, 0.0, log_peak_grad(), N, 0.05, start=start)
    np.testing.assert_allclose(found.k_fraction, start, rtol=1e-12)  # one step: its best is the start


def test_adam_undoes_a_step_into_an_invalid_region_and_stays_valid():
    # the peak lies at K = 0.3, but designs are valid only where every K > 0.85: from K = 0.9 each step
    # towards the peak is taken until one crosses 0.85, which is undone, and the step size halved
    climb = log_peak_grad()

    def g(theta):
        (v, _), grad = climb(theta)
        return (v, bool(jnp.all(jax.nn.sigmoid(theta) > 0.85))), grad

    start = np.full(N, 0.9)
    found = budgeted.adam(0, 0.2, g, N, 0.05, start=start)
    assert found.steps > 10
    assert (found.k_fraction > 0.85).all()  # its best is valid: no refused design is reported
    assert found.value > peak(start)  # it still climbed, with halved steps, inside the valid region


def test_an_invalid_start_is_refused():
    with pytest.raises(RuntimeError, match="starting design is not valid"):
        budgeted.adam(0, 0.0, log_peak_grad(valid_below=0.5), N, 0.05, start=np.full(N, 0.8))


def test_an_unknown_method_is_refused():
    with pytest.raises(ValueError, match=r"^method must be one of \('cmaes', 'real_coded_ga', 'random'\), got 'adam'$"):
        budgeted.blackbox("adam", 0, 1.0, peak, N, 4)


def plane_problem():
    """`a(theta) = -|theta - p|^2` on the set where `c(theta) = |u . theta - 1|` vanishes (a sharp
    constraint, the modulus of a linear residual): its constrained top is p's projection on the plane."""
    u = jnp.ones(N) / jnp.sqrt(N)
    p = jnp.linspace(-1.0, 1.0, N)

    def parts(theta):
        return jnp.stack([-jnp.sum((theta - p) ** 2), jnp.abs(u @ theta - 1)]), True

    jac = jax.jit(jax.jacrev(parts, has_aux=True))
    value = jax.jit(parts)

    def j(theta):
        (v, ok), (d, _) = value(theta), jac(theta)
        return v, ok, d

    top = p + (1 - u @ p) * u
    return j, np.asarray(top), lambda theta: np.asarray(value(theta)[0])


def test_feasible_ascent_reaches_the_constraint_then_climbs_along_it_to_the_top():
    j, top, parts = plane_problem()
    lr = 0.01
    found = budgeted.feasible_ascent(0, 1.0, j, N, learning_rate=lr, tolerance=1e-9)
    theta = np.log(found.k_fraction) - np.log1p(-found.k_fraction)
    a, c = parts(jnp.asarray(theta))
    assert c <= 1e-9  # its best is feasible
    assert np.linalg.norm(theta - top) < 5 * lr  # and within a few ascent steps of the constrained top
    assert found.value >= np.exp(a) / 1e-9  # exp(a) / c of a design with c at most the tolerance


def test_feasible_ascent_refuses_an_invalid_start():
    def j(theta):
        return jnp.zeros(2), False, jnp.zeros((2, N))

    with pytest.raises(RuntimeError, match="starting design is not valid"):
        budgeted.feasible_ascent(0, 0.0, j, N, learning_rate=0.01, tolerance=1e-9)
