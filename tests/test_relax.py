"""Gradient-relaxed design: exact at binary s, autodiff = central finite differences (float64); an
unsound relaxation is flagged; polishing reaches a local optimum and keeps invalid designs invalid.

Provenance of the constants: rtol 1e-10/1e-12 where the same float64 numbers come by another path;
the finite-difference steps h = 1e-5..1e-7 bracket the optimum of truncation (~h^2) against rounding
(~eps/h), and 1e-4 is the agreement the best of them reaches (see the test); seeds, sizes and weights
are arbitrary and fixed."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxgran
from jaxgran import physics
from jaxgran.scene import sheet
from jaxgran.search.algorithms import gradient
from jaxgran.search.runs import gradient_run, run_folder
from jaxgran.search.objectives import Objective


def test_binary_s_equals_evaluate(short, random_genomes):
    genomes = random_genomes[:3]
    out = jaxgran.evaluate(genomes, short, replicas=1)  # replica 0, the one trajectory the gradient follows
    relaxed = gradient.objectives(genomes.astype(float), short, log=False)
    np.testing.assert_allclose(np.asarray(relaxed.value), np.stack([out.andness, out.xorness], -1), rtol=1e-10)
    assert np.asarray(relaxed.ok).all()


@pytest.mark.slow  # two evaluations and a gradient compile on three inputs: half a minute on 2 cores
def test_binary_s_equals_evaluate_on_three_inputs():
    """A scene of three inputs (7 driven cases): the relaxed AND3-ness and XOR3-ness at binary s are
    `evaluate`'s, which reads them over all 7 (`Evaluation.andness` of n inputs is AND{n}); two-input gates
    are refused there, not read off 3 of its 7 cases."""
    scene = sheet(3, 4, input_disks=(0, 1, 2), steps=1000, record_start=500)
    genomes = np.random.default_rng(5).integers(0, 2, (2, scene.n_disks))
    out = jaxgran.evaluate(genomes, scene, replicas=1)
    relaxed = gradient.objectives(genomes.astype(float), scene, ("AND3", "XOR3"), log=False)
    np.testing.assert_allclose(np.asarray(relaxed.value), np.stack([out.andness, out.xorness], -1), rtol=1e-10)
    with pytest.raises(ValueError, match="gate 'AND' has 2 inputs, the scene 3"):
        gradient.objective_fn(scene, ("AND", "XOR"))


@pytest.mark.slow
@pytest.mark.parametrize("objective", [0, 1])
def test_gradient_equals_finite_differences_full_protocol(objective):
    """The paper's protocol (1e4 steps), with the default adjoint of the runs (`jaxgran.adjoint`;
    tests/test_adjoint.py checks it against autodiff): directional derivatives along random directions at
    interior points equal central differences as h shrinks (the best of h = 1e-5, 1e-6, 1e-7 within 1e-4
    relative), for each objective. Some XOR-ness values bend on the 1e-6 scale (the sensitivity of
    the driven runs, `benchmarks/gradient_check.py`), so no single h fits every point."""
    scene = jaxgran.physical()
    rng = np.random.default_rng(7 + objective)
    s = rng.uniform(0.2, 0.8, (2, scene.n_disks))
    weights = np.zeros((2, 2))
    weights[:, objective] = 1
    out, grad = gradient.scalarised_grad_fn(scene)(s, weights)
    assert np.asarray(out.ok).all()
    v = rng.normal(size=s.shape)
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    ad = np.sum(np.asarray(grad) * v, axis=1)
    f = lambda x: np.asarray(gradient.objectives(x, scene).value)[:, objective]
    errors = [np.abs((f(s + h * v) - f(s - h * v)) / (2 * h) / ad - 1) for h in (1e-5, 1e-6, 1e-7)]
    assert np.min(errors, axis=0).max() < 1e-4, errors


@pytest.mark.slow
def test_relaxed_design_run_resumes(tmp_path, monkeypatch):
    """A run stopped after two Adam steps and resumed equals an uninterrupted one; designs are binary."""
    config = gradient_run.default_config(designs=2, steps=4, polish=1, confirm=2,
                                         scene={"steps": 1000, "record_start": 500})
    whole = gradient_run.run(tmp_path / "whole", config)
    step, calls = gradient.design_step, []

    def stopping(*args):
        if len(calls) == 2:
            raise KeyboardInterrupt
        calls.append(1)
        return step(*args)

    monkeypatch.setattr(gradient, "design_step", stopping)
    with pytest.raises(KeyboardInterrupt):
        gradient_run.run(tmp_path / "part", config)
    monkeypatch.setattr(gradient, "design_step", step)
    resumed = gradient_run.run(tmp_path / "part", config)
    a, b = np.load(tmp_path / "whole" / "history.npz"), np.load(tmp_path / "part" / "history.npz")
    np.testing.assert_array_equal(a["objectives"], b["objectives"])
    np.testing.assert_array_equal(a["genomes"], b["genomes"])
    assert whole["hypervolume"] == resumed["hypervolume"] > 0
    assert whole["confirmed_hypervolume"] == resumed["confirmed_hypervolume"]
    assert set(np.unique(a["genomes"])) <= {0, 1}
    with pytest.raises(ValueError, match="other settings"):
        gradient_run.run(tmp_path / "part", dict(config, steps=5))



def test_unproven_relaxation_is_unsound(short, random_genomes, monkeypatch):
    """A FIRE whose contact search is unproven (here: said so for material 0) may have missed a
    contact, so the implicit gradient would use forces that are not zero: `ok` is False there."""
    relax_fn = physics.relax_fn

    def unproven_first(scene):
        relax = relax_fn(scene)

        def relaxed(k):
            out = relax(k)
            return out._replace(unproven=out.unproven.at[0].set(True))

        return relaxed

    monkeypatch.setattr(physics, "relax_fn", unproven_first)
    out = jax.jit(gradient.objective_fn(short, remat=None))(random_genomes[:2].astype(float))
    assert np.asarray(out.ok).tolist() == [False, True]


def test_an_unresolved_run_is_unsound(short, random_genomes, monkeypatch):
    """A driven run whose output the float type did not resolve (here: said so for material 1's runs)
    cannot be read, as in `evaluate` (`measurement.sound`): `ok` is False there."""
    drive_fn = physics.drive_fn

    def unresolved_second(scene, **kwargs):
        run = drive_fn(scene, **kwargs)

        def driven(*args, **kw):
            out = run(*args, **kw)
            n = out.resolved.shape[-1] // 2  # runs material-major: material 1's are the second half
            return out._replace(resolved=out.resolved.at[n:].set(False))

        return driven

    monkeypatch.setattr(physics, "drive_fn", unresolved_second)
    out = jax.jit(gradient.objective_fn(short, remat=None))(random_genomes[:2].astype(float))
    assert np.asarray(out.ok).tolist() == [True, False]


@pytest.mark.parametrize("changes, message", [
    (dict(polish_replicas=0), r"polish_replicas must be None or an integer >= 1, got 0"),
    (dict(penalty=float("nan")), r"penalty must be a finite number >= 0, got nan"),
    (dict(polish=-2), r"polish must be an integer >= 0 \(bit-flip passes\), got -2"),
    (dict(remat=7), r"remat must be a positive divisor of record_start"),
    (dict(log="yes"), r"log must be True or False"),
])
def test_relaxed_design_settings_are_refused_by_name(changes, message):
    with pytest.raises(ValueError, match=message):
        gradient_run.default_config(**changes)


@pytest.mark.slow
def test_frozen_designs_keep_their_adam_state():
    """A design that does not move in a step (unsound runs, or a gradient that is not finite) keeps its
    logits and its Adam state (count, both moments) bit for bit; every design's Adam is its own, so a
    design stepped in a batch is the design stepped alone."""
    params = gradient.DesignParams(steps=4)
    first = gradient.design_init(jax.random.PRNGKey(0), 3, jaxgran.physical(), params)
    weights = jnp.asarray([[0.2, 0.8], [0.5, 0.5], [1.0, 0.0]])

    def grad_fn(ok, broken):
        def fn(s, w):
            grad = jnp.sin(7 * s) * w[:, :1]
            return (gradient.RelaxedObjectives(jnp.log(s[:, :2]), jnp.asarray(ok)),
                    grad.at[broken].set(jnp.nan) if broken is not None else grad)

        return fn

    warm, _, moved = gradient.design_step(first, grad_fn([True] * 3, None), weights, params)
    assert np.asarray(moved).all()
    state, _, moved = gradient.design_step(warm, grad_fn([True, False, True], 2), weights, params)
    assert np.asarray(moved).tolist() == [True, False, False]
    for before, after in zip(jax.tree.leaves(warm), jax.tree.leaves(state)):
        if np.ndim(after):  # theta, Adam's count and moments, per design
            np.testing.assert_array_equal(np.asarray(after)[1:], np.asarray(before)[1:])
    assert np.asarray(state.opt_state[1][0].count).tolist() == [2, 1, 1]  # chain(clip, adam)
    assert not np.array_equal(state.theta[0], warm.theta[0])
    alone = jax.tree.map(lambda a: a[:1] if np.ndim(a) else a, first)
    for _ in range(2):
        alone, _, _ = gradient.design_step(alone, grad_fn([True], None), weights[:1], params)
    np.testing.assert_array_equal(alone.theta[0], state.theta[0])


@pytest.mark.slow
def test_polish_reaches_a_local_optimum_of_the_exact_objectives():
    """On a 3 x 4 sheet, polished designs are local optima of `w . log f` under single bit flips,
    checked by evaluating every flip with `evaluate`; the objectives returned are the polished
    genomes' own, and the search stopped because no flip improved, not for lack of passes."""
    scene = sheet(3, 4, steps=1000, record_start=500)
    start = np.random.default_rng(3).integers(0, 2, (2, scene.n_disks))
    weights = np.array([[0.7, 0.3], [0.2, 0.8]])
    genomes, f, used = gradient.polish(start, weights, scene, passes=12)
    b, n = genomes.shape  # replica-runs: 4 replicas (the physical default) per exact evaluation
    assert used < 4 * (b + 12 * b * n) and (used - 4 * b) % (4 * b * n) == 0
    polished = jaxgran.evaluate(genomes, scene)
    assert polished.valid.all()
    np.testing.assert_allclose(f, np.stack([polished.andness, polished.xorness], -1), rtol=1e-12)
    for i in range(b):
        flips = np.repeat(genomes[i : i + 1], n, 0)
        flips[np.arange(n), np.arange(n)] ^= 1
        e = jaxgran.evaluate(flips, scene)
        logs = np.log(np.where(e.valid[:, None], np.stack([e.andness, e.xorness], -1), 1.0))
        flip_scores = np.where(e.valid, logs @ weights[i], -np.inf)
        assert np.log(f[i]) @ weights[i] >= flip_scores.max()


def test_polish_keeps_invalid_designs_invalid(monkeypatch):
    """Objectives invalid (-inf) wherever bit 0 or bit 1 is set, else (1 + ones, 1 + zeros); weight
    (1, 0). A design with a valid neighbour moves to it and climbs to the optimum; one whose
    neighbours are all invalid too stays, with -inf objectives (not a clipped 1e-300)."""

    def objective(self, genomes, scene, replicas=None):
        ones = genomes.sum(-1, keepdims=True).astype(float)
        f = np.concatenate([1 + ones, 1 + genomes.shape[1] - ones], -1)
        return np.where((genomes[:, :2] == 1).any(-1, keepdims=True), -np.inf, f)

    monkeypatch.setattr(Objective, "__call__", objective)
    start = np.array([[1, 0, 0, 0, 0], [1, 1, 0, 0, 0]], np.int8)
    genomes, f, used = gradient.polish(start, np.array([[1.0, 0.0], [1.0, 0.0]]), jaxgran.physical(), passes=10,
                                       replicas=3)
    assert used % 3 == 0  # replica-runs: 3 per exact evaluation
    np.testing.assert_array_equal(genomes, [[0, 0, 1, 1, 1], [1, 1, 0, 0, 0]])
    np.testing.assert_array_equal(f, [[4.0, 3.0], [-np.inf, -np.inf]])


def test_invalid_designs_are_reported_invalid_in_strict_json(tmp_path):
    """designs.json and summary.json of a sweep where one polished design is invalid: `valid` false
    and null objectives for it (strict JSON, no -Infinity), the best and the hypervolume of the rest, as
    confirmed."""
    f = np.array([[2.0, 3.0], [-np.inf, -np.inf]])
    genomes = np.array([[0, 1] * 15, [1, 0] * 15], np.int8)
    history = np.ones((3, 2, 2))
    confirmed = [{"andness": 2.0, "xorness": 2.5, "andness_sem": 0.1, "xorness_sem": 0.2, "valid": True, "replicas": 2},
                 {"andness": None, "xorness": None, "andness_sem": None, "xorness_sem": None, "valid": False,
                  "replicas": 2}]
    summary = gradient_run._finish(run_folder.RunFolder(tmp_path, {}), {"designs": 2, "confirm": 2, "confirm_seed": 7},
                                   gradient_run.weights(2), genomes, genomes, f, confirmed, history,
                                   np.ones((3, 2), bool), 62, 1.0, ["andness", "xorness"],
                                   ["AND-ness (w=7)", "XOR-ness (w=10)"])

    def strict(name):
        return json.loads((tmp_path / name).read_text(), parse_constant=lambda c: pytest.fail(f"{name}: {c}"))

    designs = strict("designs.json")
    assert [(d["valid"], d["andness"], d["xorness"]) for d in designs] == [(True, 2.0, 3.0), (False, None, None)]
    assert strict("summary.json") == summary
    assert (summary["best_andness"], summary["best_xorness"], summary["valid_designs"]) == (2.0, 2.5, 1)
    assert summary["hypervolume"] == 6.0 and summary["confirmed_hypervolume"] == 5.0
