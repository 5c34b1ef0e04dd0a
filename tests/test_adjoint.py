"""The driven runs' hand-written adjoint (`jaxgran.adjoint`): the force's transpose equals autodiff's
and central differences; the runs' value is `physics.drive_fn`'s bit for bit; their gradient equals
autodiff's through `physics.drive_fn` and central differences; the gradient objectives with it equal
those with autodiff.

Provenance of the constants: rtol 1e-10 where the same float64 derivative comes by another path (the
two differ in the order of their sums over 1000 steps); the central differences' step 1e-6 and their
agreement 1e-6 as in tests/test_relax.py (the truncation ~h^2 against the rounding ~eps/h); the
displacements of 0.02 D put some pairs in contact and some apart; seeds and sizes arbitrary and fixed."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxgran
from jaxgran import adjoint, measurement, physics
from jaxgran.contacts import candidate_pairs, lattice
from jaxgran.scene import sheet
from jaxgran.search.algorithms import gradient


@pytest.fixture(scope="module")
def small():
    """A 3 x 4 sheet on a 1000-step record (window 500), cheap to differentiate."""
    return sheet(3, 4, steps=1000, record_start=500)


def test_force_vjp_is_the_transpose_of_the_forces():
    """At lattice positions displaced by 0.02 D (some pairs touching, some apart, disks in both walls),
    `force_vjp` equals `jax.vjp` of `physics.force_fn` in the positions and both stiffnesses, and
    central differences of `g . F` along a random direction."""
    scene = jaxgran.physical()
    table = candidate_pairs(scene)
    rng = np.random.default_rng(0)
    b = 3
    x = (lattice(scene)[..., None] + 0.02 * scene.diameter * rng.normal(size=(scene.n_disks, 2, b)))
    x[0, 1] = 0.45 * scene.diameter  # in the bottom wall
    x[-1, 1] = scene.box[1] - 0.45 * scene.diameter  # in the top wall
    k_pairs = rng.uniform(1, 10, (len(table.i), b))
    k_wall = rng.uniform(1, 10, (scene.n_disks, b))
    g = rng.normal(size=x.shape)
    forces = physics.force_fn(scene, table)
    _, pullback = jax.vjp(lambda *a: forces(*a), jnp.asarray(x), jnp.asarray(k_pairs), jnp.asarray(k_wall))
    for mine, theirs in zip(adjoint.force_vjp(scene, table)(x, k_pairs, k_wall, g), pullback(jnp.asarray(g))):
        np.testing.assert_allclose(np.asarray(mine), np.asarray(theirs), rtol=1e-12, atol=1e-12)
    v = rng.normal(size=x.shape)
    h = 1e-6
    fd = (np.sum(g * forces(x + h * v, k_pairs, k_wall), axis=(0, 1))
          - np.sum(g * forces(x - h * v, k_pairs, k_wall), axis=(0, 1))) / (2 * h)
    x_bar = np.asarray(adjoint.force_vjp(scene, table)(x, k_pairs, k_wall, g)[0])
    np.testing.assert_allclose(np.sum(x_bar * v, axis=(0, 1)), fd, rtol=1e-6)


def _runs(scene, b):
    """Rest positions `[N, 2, B]` (FIRE), materials `s [N, B]` and the first `B` runs of the plan."""
    s = jnp.asarray(np.random.default_rng(1).uniform(0.2, 0.8, (scene.n_disks, b)))
    r0 = physics.relax_fn(scene)(physics.stiffness(s, scene)).position
    plan = measurement.drive_plan(scene)
    rows = lambda a: jnp.asarray(np.asarray(a)[:b].T)
    return r0, s, rows(plan.w), rows(plan.amplitudes), rows(plan.bin0)


@pytest.mark.slow
def test_value_is_the_plain_runs_bit_for_bit(small):
    r0, s, w, amplitudes, bin0 = _runs(small, 3)
    k = physics.stiffness(s, small)
    mine = jax.jit(adjoint.drive_fn(small))(r0, k, w, amplitudes, bin0)
    plain = jax.jit(physics.drive_fn(small))(r0, k, w, amplitudes, bin0)
    for a, b in zip(jax.tree.leaves(mine), jax.tree.leaves(plain)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


@pytest.mark.slow  # 15 s on 2 cores: the fast tier's longest
def test_gradient_equals_autodiff_and_central_differences(small):
    """A loss of the bins (their magnitudes and real parts, weighted at random): its gradient in the rest
    positions and the materials by the adjoint equals autodiff's through the plain runs to 1e-10, and its
    directional derivative central differences to 1e-6."""
    r0, s, w, amplitudes, bin0 = _runs(small, 3)
    weights = np.random.default_rng(2).normal(size=(2, 1, 2, 3))

    def loss(run):
        def f(r0, s):
            bins = run(r0, physics.stiffness(s, small), w, amplitudes, bin0).bins
            return jnp.sum(weights[0] * jnp.abs(bins) + weights[1] * bins.real)
        return f

    mine = jax.jit(jax.value_and_grad(loss(adjoint.drive_fn(small)), (0, 1)))(r0, s)
    theirs = jax.jit(jax.value_and_grad(loss(physics.drive_fn(small)), (0, 1)))(r0, s)
    np.testing.assert_allclose(mine[0], theirs[0], rtol=1e-12)
    for a, b in zip(mine[1], theirs[1]):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-10, atol=1e-10 * np.abs(b).max())
    f = jax.jit(loss(physics.drive_fn(small)))
    rng = np.random.default_rng(3)
    dr, ds = rng.normal(size=r0.shape) * small.diameter, rng.normal(size=s.shape)
    h = 1e-6
    fd = (f(r0 + h * dr, s + h * ds) - f(r0 - h * dr, s - h * ds)) / (2 * h)
    ad = np.sum(np.asarray(mine[1][0]) * dr) + np.sum(np.asarray(mine[1][1]) * ds)
    np.testing.assert_allclose(ad, fd, rtol=1e-6)


@pytest.mark.slow  # two gradient programs with FIRE's implicit gradient to compile
def test_objectives_with_the_adjoint_equal_autodiff(small):
    """The gradient objectives (FIRE's implicit gradient, both log gate-nesses) with the adjoint equal
    those with autodiff through the runs, value and gradient, for each objective."""
    s = np.random.default_rng(4).uniform(0.2, 0.8, (2, small.n_disks))
    for objective in (0, 1):
        weights = np.zeros((2, 2))
        weights[:, objective] = 1
        out, grad = gradient.scalarised_grad_fn(small)(s, weights)
        ref, ref_grad = gradient.scalarised_grad_fn(small, adjoint="autodiff", remat=None)(s, weights)
        assert np.asarray(out.ok).all()
        np.testing.assert_allclose(np.asarray(out.value), np.asarray(ref.value), rtol=1e-12)
        np.testing.assert_allclose(np.asarray(grad), np.asarray(ref_grad), rtol=1e-10,
                                   atol=1e-10 * np.abs(ref_grad).max())


def test_settings_outside_the_adjoint_are_refused():
    with pytest.raises(ValueError, match="adjoint must be one of"):
        gradient.objective_fn(jaxgran.physical(), adjoint="reverse")
    with pytest.raises(ValueError, match="physical contact model in float64"):
        adjoint.drive_fn(jaxgran.physical(dtype="float32"))
    with pytest.raises(ValueError, match="whole guard segments"):
        adjoint.drive_fn(jaxgran.physical(steps=10005, record_start=5005))
