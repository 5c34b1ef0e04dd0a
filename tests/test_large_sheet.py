"""The many-parameter comparison (`jaxgran.search.runs.large_sheet`): bad settings refused in one line
before any work; what the searches climb, the linear-response XOR-ness, against the driven runs' own
XOR-ness at the comparison's small drive; its gradient and feasible_ascent's Jacobian against central
differences (float64); a tiny comparison that writes a valid problem file and resumes without rerunning.

Provenance of the constants: a 4 x 6 sheet (the paper's port rule) stands for the 10 x 10 one, the same
code at a twentieth of the cost; rtol 1e-3 between the linear and the driven XOR-ness at amplitude 1e-5
(docs/linear_response.md: they agree within the replica spread below 1e-5; measured at writing 2e-5 on
this material); the finite-difference steps as in tests/test_cgm2024_protocol.py."""

import numpy as np
import pytest

from jaxgran.materials import Materials
from jaxgran.search import confirm, objectives
from jaxgran.search.runs import budgeted, gradients_page, large_sheet

SMALL = dict(rows=4, cols=6)


@pytest.fixture(scope="module")
def scene():
    return large_sheet.scene_of(large_sheet.compare_config(**SMALL))


@pytest.mark.parametrize("change, message", [
    ({"budget_s": 0}, r"^budget_s must be a finite number > 0, got 0$"),
    ({"learning_rate": -0.1}, r"^learning_rate must be a finite number > 0, got -0.1$"),
    ({"seeds": 0}, r"^seeds must be an integer >= 1, got 0$"),
    ({"methods": ["adam", "sgd"]}, r"^methods must be distinct names of \['adam', 'hybrid', 'feasible_ascent', "
                                   r"'cmaes', 'real_coded_ga', 'random'\], got \['adam', 'sgd'\]$"),
    ({"frequency": 1e4}, r"^Scene.frequencies: 10000.0 must be in \[0.4761, 1190\] \(one DFT bin up to the Nyquist"),
    ({"epochs": 3}, r"^unknown large-sheet comparison settings \['epochs'\]"),
])
def test_bad_settings_are_refused_in_one_line_before_any_work(tmp_path, change, message):
    with pytest.raises(ValueError, match=message):
        large_sheet.compare(tmp_path / "run", {**SMALL, **change})
    assert not (tmp_path / "run").exists()


@pytest.mark.slow  # the driven runs' compile
def test_the_searched_xorness_is_the_driven_runs_xorness_at_the_small_drive(scene):
    k = np.random.default_rng(3).uniform(0, 1, (2, scene.n_disks))
    linear = large_sheet.xorness_fn(scene)(k)
    driven = objectives.Objective(("XOR",))(Materials(budgeted.stiffness_of(k, scene)), scene, replicas=1)[:, 0]
    np.testing.assert_allclose(linear, driven, rtol=1e-3)


def test_the_climbed_gradient_matches_central_differences(scene):
    g = large_sheet.log_xorness_grad_fn(scene)
    rng = np.random.default_rng(4)
    theta = rng.normal(size=scene.n_disks)
    (value, ok), grad = g(theta)
    assert bool(ok)
    np.testing.assert_allclose(np.exp(value), large_sheet.xorness_fn(scene)(1 / (1 + np.exp(-theta[None])))[0],
                               rtol=1e-12)
    v = rng.normal(size=theta.shape)
    v /= np.linalg.norm(v)
    ad = float(np.asarray(grad) @ v)
    f = lambda x: float(g(x)[0][0])
    errors = [abs((f(theta + h * v) - f(theta - h * v)) / (2 * h) / ad - 1) for h in (1e-4, 1e-5, 1e-6)]
    assert min(errors) < 1e-6, errors


@pytest.mark.slow  # two reverse passes' compile
def test_the_cancellation_jacobian_matches_central_differences(scene):
    """feasible_ascent's (log mean(G01, G10), G11) and their gradients: the values are the searched XOR-ness's
    parts, each gradient row its own central difference (float64)."""
    j = large_sheet.cancellation_jacobian_fn(scene)
    rng = np.random.default_rng(5)
    theta = rng.normal(size=scene.n_disks)
    (a, c), ok, jac = j(theta)
    assert bool(ok) and np.asarray(jac).shape == (2, scene.n_disks)
    np.testing.assert_allclose(np.exp(a) / c, large_sheet.xorness_fn(scene)(1 / (1 + np.exp(-theta[None])))[0],
                               rtol=1e-12)
    v = rng.normal(size=theta.shape)
    v /= np.linalg.norm(v)
    for row in range(2):
        ad = float(np.asarray(jac)[row] @ v)
        f = lambda x: float(j(x)[0][row])
        errors = [abs((f(theta + h * v) - f(theta - h * v)) / (2 * h) / ad - 1) for h in (1e-4, 1e-5, 1e-6)]
        assert min(errors) < 1e-6, (row, errors)


@pytest.mark.slow  # every method's compile, then the driven runs of each confirmation
def test_a_tiny_comparison_writes_its_problem_file_and_resumes_without_rerunning(tmp_path, monkeypatch):
    config = dict(SMALL, seeds=1, budget_s=0.3, population=4, confirm=2)
    out = tmp_path / "run"
    results = large_sheet.compare(out, config)
    assert sorted(results) == sorted(f"{m}/0" for m in large_sheet.METHODS)
    scene = large_sheet.scene_of(large_sheet.compare_config(**config))
    for r in results.values():
        assert r["confirmed"]["valid"] and r["confirmed"]["replicas"] == 2 and r["wall_s"] < 0.3 + 0.1
        assert r["remeasured"]["valid"] and r["remeasured"]["seed"] == 2 * confirm.SEED_OFFSET
        np.testing.assert_allclose(r["remeasured"]["xorness"], r["confirmed"]["xorness"], rtol=1e-2)  # regular at 1e-5
        k = np.array(r["k_fraction"])[None]  # the best it reports is its own measure of the design it saved
        np.testing.assert_allclose(r["search_xorness"], large_sheet.xorness_fn(scene)(k)[0], rtol=1e-12)
    row = large_sheet.write_results(tmp_path / "problem.json", out, results, large_sheet.compare_config(**config), True)
    gradients_page.check(row)
    assert row["parameters"] == 24 and row["pilot"] and set(row["methods"]) == set(large_sheet.METHODS)
    monkeypatch.setattr(large_sheet, "search", lambda *a: pytest.fail("a finished (method, seed) was rerun"))
    assert large_sheet.compare(out, config) == results
