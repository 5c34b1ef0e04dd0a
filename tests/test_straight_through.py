"""The straight-through estimator of gradient_run (`binarize="straight_through"`, the gradient paper's
`binarize`): its forward is the hard threshold, its backward the identity; its Adam step is Adam's
first step by hand; an unknown `binarize` is refused by name; and the default `binarize="penalty"` run
is bit for bit the one recorded from the code before the estimator came (commit e0cb5ba).

The runs here are driven by a smooth stand-in for the simulator's objectives (`fake_grad_fn`: no
simulation), so they test gradient_run's loop alone. Seeds, sizes and constants are arbitrary and fixed."""

import hashlib
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxgran.search import confirm
from jaxgran.search.algorithms import gradient
from jaxgran.search.runs import gradient_run

import experiment_scripts


def test_forward_is_the_hard_threshold_exactly():
    below = np.nextafter(0.5, 0.0)
    s = np.concatenate([[0.0, below, 0.5, 1.0], np.random.default_rng(1).uniform(0, 1, 200)])
    hard = np.asarray(gradient_run.straight_through(jnp.asarray(s)))
    np.testing.assert_array_equal(hard, np.where(s >= 0.5, 1.0, 0.0))
    assert hard.dtype == np.float64


def test_backward_is_the_identity():
    """Any cotangent comes back unchanged (`jax.vjp`); so `jax.grad` of `g(straight_through(s))` is the
    gradient of `g` at the binary material, here `g(x) = sum c sin(3 x) + (sum x)^2` by hand; for a
    linear `g` it is `g`'s gradient at the unbinarised `s` itself."""
    rng = np.random.default_rng(2)
    s, c, v = rng.uniform(0, 1, 30), rng.normal(size=30), rng.normal(size=30)
    _, vjp = jax.vjp(gradient_run.straight_through, jnp.asarray(s))
    np.testing.assert_array_equal(np.asarray(vjp(jnp.asarray(v))[0]), v)
    g = lambda x: jnp.sum(c * jnp.sin(3 * x)) + jnp.sum(x) ** 2
    hard = np.where(s >= 0.5, 1.0, 0.0)
    by_hand = 3 * c * np.cos(3 * hard) + 2 * hard.sum()
    through = np.asarray(jax.grad(lambda x: g(gradient_run.straight_through(x)))(jnp.asarray(s)))
    np.testing.assert_allclose(through, by_hand, rtol=1e-14, atol=1e-14)
    linear = lambda x: jnp.sum(c * x)
    np.testing.assert_array_equal(np.asarray(jax.grad(lambda x: linear(gradient_run.straight_through(x)))(s)),
                                  np.asarray(jax.grad(linear)(jnp.asarray(s))))


def test_step_is_adams_first_step_on_the_binary_gradient_clipped_to_the_unit_interval():
    """One step from `s`: the objectives are asked at the binary `s >= 0.5` only; `s` moves by Adam's first
    step (`lr * g / (|g| + 1e-8)` of the clipped ascent gradient `g`), then is clipped to [0, 1]; a design
    whose runs were not sound stays where it was."""
    params = gradient.DesignParams(learning_rate=0.3, clip=1.0, steps=4)
    s = jnp.asarray([[0.1, 0.5, 0.49, 0.95, 0.8], [0.6, 0.2, 0.3, 0.9, 0.05]])
    c = np.array([[2.0, -0.5, 1e-3, 3.0, -0.2], [1.0, 1.0, 1.0, 1.0, 1.0]])
    seen = []

    def grad_fn(x, w):
        seen.append(np.asarray(x))
        return gradient.RelaxedObjectives(jnp.zeros((2, 2)), jnp.asarray([True, False])), jnp.asarray(c) * x + c

    state = gradient.DesignState(s, jax.vmap(gradient.optimiser(params).init)(s), jnp.array(0))
    stepped, _, moved = gradient_run.straight_through_step(state, grad_fn, jnp.ones((2, 2)), params)
    np.testing.assert_array_equal(seen[0], np.where(np.asarray(s) >= 0.5, 1.0, 0.0))
    hard = seen[0][0]
    g = np.clip(c[0] * hard + c[0], -1, 1)
    expected = np.clip(np.asarray(s[0]) + 0.3 * g / (np.abs(g) + 1e-8), 0, 1)
    np.testing.assert_allclose(np.asarray(stepped.theta[0]), expected, rtol=1e-12)
    assert np.asarray(stepped.theta[0])[3] == 1.0  # 0.95 + 0.3, clipped
    np.testing.assert_array_equal(np.asarray(stepped.theta[1]), np.asarray(s[1]))
    assert np.asarray(moved).tolist() == [True, False] and int(stepped.step) == 1


def test_unknown_binarize_is_refused_by_name():
    with pytest.raises(ValueError, match=r"binarize must be one of \('penalty', 'straight_through'\), got 'sign'"):
        gradient_run.default_config(binarize="sign")
    assert gradient_run.default_config()["binarize"] == "penalty"


# ---- whole runs on a stand-in objective ------------------------------------------------------------
C = np.random.default_rng(3).uniform(0.5, 2.0, (2, 30))  # the stand-in's coefficients


def fake_grad_fn(scene, functions, log=True, remat=100, measure="ratio"):
    """`scalarised_grad_fn`'s stand-in: AND-ness `1 + mean(C0 s^2)`, XOR-ness `1 + mean(C1 (1 - s))` (logs),
    every design sound."""
    def f(s):
        return jnp.log(1 + jnp.stack([jnp.mean(C[0] * s ** 2, -1), jnp.mean(C[1] * (1 - s), -1)], -1))

    def value_and_grad(s, weights):
        grad = jax.grad(lambda x: jnp.sum(weights * f(x)))(s)
        return gradient.RelaxedObjectives(f(s), jnp.ones(len(s), bool)), grad

    return value_and_grad


def fake_polish(genomes, weights, scene, functions, passes=2, replicas=None):
    x = genomes.astype(float)
    return genomes, np.stack([1 + np.mean(C[0] * x ** 2, -1), 1 + np.mean(C[1] * (1 - x), -1)], -1), 0


def fake_confirm(genomes, scene, objective, replicas=2, seed=None, adaptive=None):
    _, f, _ = fake_polish(genomes, None, None, None)
    return [{"andness": a, "xorness": x, "andness_sem": 0.0, "xorness_sem": 0.0, "valid": True, "replicas": replicas}
            for a, x in f]


def stand_in_run(tmp_path, monkeypatch, **changes):
    monkeypatch.setattr(gradient, "scalarised_grad_fn", fake_grad_fn)
    monkeypatch.setattr(gradient, "polish", fake_polish)
    monkeypatch.setattr(confirm, "confirm", fake_confirm)
    config = gradient_run.default_config(designs=3, steps=5, learning_rate=0.3, penalty=2.0, confirm=2, **changes)
    summary = gradient_run.run(tmp_path, config)
    with np.load(tmp_path / "history.npz") as history, np.load(tmp_path / "checkpoint.npz") as checkpoint:
        return summary, {k: history[k] for k in history.files}, checkpoint["theta"]


# recorded by stand_in_run from commit e0cb5ba's gradient_run (the code before `binarize`): the sha256 of the
# final logits `[3, 30]` and of the objectives of every step `[5, 3, 2]` as little-endian float64, and the
# rounded designs
THETA_SHA256 = "4d5d274895c9e9b404d2cd66a6164d15be857d8b3f162ec367bea6d30dbaff02"
OBJECTIVES_SHA256 = "ae37093ba82432d342b7f7d3d7bf7a4e652cb8736e22fa4e4b41f2a156592f6b"
ROUNDED = ["000000000000000000000000000000", "011000101101001101110101111101", "111111111111111111111111111111"]


def sha256(a: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(a, "<f8").tobytes()).hexdigest()


@pytest.mark.slow
def test_default_run_is_the_recorded_penalty_run_bit_for_bit(tmp_path, monkeypatch):
    _, history, theta = stand_in_run(tmp_path, monkeypatch)
    assert theta.shape == (3, 30) and history["objectives"].shape == (5, 3, 2)
    assert sha256(theta) == THETA_SHA256 and sha256(history["objectives"]) == OBJECTIVES_SHA256
    assert ["".join(map(str, r)) for r in history["rounded"]] == ROUNDED
    assert json.loads((tmp_path / "config.json").read_text())["binarize"] == "penalty"


def test_straight_through_run_steps_binary_materials(tmp_path, monkeypatch):
    """A straight-through run asks for objectives at binary materials only, the first the rounding of
    `gradient.design_init`'s start; its `s` stays in [0, 1]; the designs it ends with are its last
    `s >= 0.5`; the history holds the objectives of the materials stepped from."""
    asked = []
    monkeypatch.setattr(gradient, "scalarised_grad_fn", lambda *a, **k: recording(fake_grad_fn(*a, **k), asked))
    monkeypatch.setattr(gradient, "polish", fake_polish)
    monkeypatch.setattr(confirm, "confirm", fake_confirm)
    config = gradient_run.default_config(designs=3, steps=5, learning_rate=0.05, confirm=2, binarize="straight_through")
    gradient_run.run(tmp_path, config)
    with np.load(tmp_path / "history.npz") as history, np.load(tmp_path / "checkpoint.npz") as checkpoint:
        objectives, rounded, s = history["objectives"], history["rounded"], checkpoint["theta"]
    assert len(asked) == 5 and all(set(np.unique(x)) <= {0.0, 1.0} for x in asked)
    start = jax.nn.sigmoid(gradient.design_init(jax.random.PRNGKey(0), 3, gradient_run.scene(config),
                                                gradient.DesignParams()).theta)
    np.testing.assert_array_equal(asked[0], np.asarray(start) >= 0.5)
    np.testing.assert_allclose(objectives, [fake_polish(x, None, None, None)[1] for x in asked], rtol=1e-12)
    assert (0 <= s).all() and (s <= 1).all() and not set(np.unique(s)) <= {0.0, 1.0}
    np.testing.assert_array_equal(rounded, (s >= 0.5).astype(np.int8))


def recording(grad_fn, asked):
    def fn(s, weights):
        asked.append(np.asarray(s))
        return grad_fn(s, weights)

    return fn


def test_the_study_sizes_each_method_to_the_budget_from_the_measured_costs():
    """experiments/studies/straight_through.py `plan`, by hand: 0.1 s per material, 2 s per gradient step,
    100 s, 2 designs of 30 disks: the polish pass measures 2 x 31 materials (6.2 s), leaving 93.8 s for
    46 steps; NSGA-II's generation of 50 costs 5 s, 20 of them, the first population one (its cap's unit)."""
    costs = {"seconds_per_material": 0.1, "seconds_per_gradient_step": 2.0}
    sizes = experiment_scripts.load("straight_through").plan(costs, 100.0, 2)
    assert (sizes["steps"], sizes["generations"]) == (46, 19)
    assert sizes["polish_s"] == pytest.approx(6.2, rel=1e-12)


def test_the_study_runs_nsga2_by_the_clock_for_its_seeds_gradient_methods_time():
    """NSGA-II's settings: the wall budget handed to it (its seed's gradient methods' mean wall time),
    generations capped at `CAP` times the plan; a gradient method gets its planned steps and no clock."""
    import types

    study = experiment_scripts.load("straight_through")
    args = types.SimpleNamespace(confirm=4, designs=2)
    sizes = {"steps": 46, "generations": 19}
    nsga2 = study.method_config("nsga2", 3, sizes, args, 255.5)
    assert (nsga2["wall_budget"], nsga2["generations"], nsga2["seed"]) == (255.5, study.CAP * 19, 3)
    assert study.method_config("straight_through", 3, sizes, args)["steps"] == 46
