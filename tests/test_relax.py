"""Gradient-relaxed design: exact at binary s, autodiff = central finite differences (float64)."""

import numpy as np
import pytest

import jaxgran
from jaxgran.search import relax, relax_run


def test_binary_s_equals_evaluate(short, random_genomes):
    genomes = random_genomes[:3]
    out = jaxgran.evaluate(genomes, short)
    relaxed = relax.objectives(genomes.astype(float), short, log=False)
    np.testing.assert_allclose(np.asarray(relaxed.value), np.stack([out.andness, out.xorness], -1), rtol=1e-10)
    assert np.asarray(relaxed.ok).all()


@pytest.mark.parametrize("objective", [0, 1])
def test_gradient_equals_finite_differences_full_protocol(objective):
    """The paper's protocol (1e4 steps): directional derivatives along random directions at interior
    points equal central differences as h shrinks (the best of h = 1e-5, 1e-6, 1e-7 within 1e-4
    relative), for each objective. Some XOR-ness values bend on the 1e-6 scale (the sensitivity of
    the driven runs, `benchmarks/gradient_check.py`), so no single h fits every point."""
    scene = jaxgran.physical()
    rng = np.random.default_rng(7 + objective)
    s = rng.uniform(0.2, 0.8, (2, scene.n_disks))
    weights = np.zeros((2, 2))
    weights[:, objective] = 1
    out, grad = relax.scalarised_grad_fn(scene)(s, weights)
    assert np.asarray(out.ok).all()
    v = rng.normal(size=s.shape)
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    ad = np.sum(np.asarray(grad) * v, axis=1)
    f = lambda x: np.asarray(relax.objectives(x, scene).value)[:, objective]
    errors = [np.abs((f(s + h * v) - f(s - h * v)) / (2 * h) / ad - 1) for h in (1e-5, 1e-6, 1e-7)]
    assert np.min(errors, axis=0).max() < 1e-4, errors


def test_relaxed_design_run_resumes(tmp_path, monkeypatch):
    """A run stopped after two Adam steps and resumed equals an uninterrupted one; designs are binary."""
    config = relax_run.default_config(designs=2, steps=4, polish=1, scene={"steps": 1000, "record_start": 500})
    whole = relax_run.run(tmp_path / "whole", config)
    step, calls = relax.design_step, []

    def stopping(*args):
        if len(calls) == 2:
            raise KeyboardInterrupt
        calls.append(1)
        return step(*args)

    monkeypatch.setattr(relax, "design_step", stopping)
    with pytest.raises(KeyboardInterrupt):
        relax_run.run(tmp_path / "part", config)
    monkeypatch.setattr(relax, "design_step", step)
    resumed = relax_run.run(tmp_path / "part", config)
    a, b = np.load(tmp_path / "whole" / "history.npz"), np.load(tmp_path / "part" / "history.npz")
    np.testing.assert_array_equal(a["objectives"], b["objectives"])
    np.testing.assert_array_equal(a["genomes"], b["genomes"])
    assert whole["hypervolume"] == resumed["hypervolume"] > 0
    assert set(np.unique(a["genomes"])) <= {0, 1}
    with pytest.raises(ValueError, match="other settings"):
        relax_run.run(tmp_path / "part", dict(config, steps=5))
