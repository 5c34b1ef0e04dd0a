"""What the searches report is what is there: unstable states, invalid designs, presets evaluated;
and the searches themselves (CMA-ES, random search) against references found independently."""

import sys
import types

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxgran
from jaxgran import spectra
from jaxgran.scene import sheet
from jaxgran.search.algorithms import cmaes, gradient
from jaxgran.search.runs import random_search, run_folder
from jaxgran.search.objectives import Objective

import experiment_scripts


@pytest.fixture(scope="module")
def tiny():
    """A 3 x 4 sheet on a 1000-step record: a few seconds per search step."""
    return sheet(3, 4, steps=1000, record_start=500)


# ---- spectra: a saddle is reported, a missing gap is said ------------------------------------------
@pytest.mark.parametrize("dtype", ["float64", "float32"])
def test_eigenfrequencies_keep_the_sign_and_stable_allows_rounding_only(dtype):
    """`sign(eig) sqrt(|eig|)` of rotated diagonal matrices; a negative eigenvalue of 1e-6 of the
    largest is a saddle in float64 but rounding in float32 (1000 machine epsilons)."""
    q, _ = np.linalg.qr(np.random.default_rng(0).normal(size=(3, 3)))
    eigenvalues = np.array([[9.0, -4.0, 0.0], [9.0, -9e-6, 1.0], [9.0, -9e-14, 0.0]])
    matrices = jnp.asarray(np.stack([q @ np.diag(e) @ q.T for e in eigenvalues]), dtype)
    f = np.asarray(spectra.eigenfrequencies(matrices))
    np.testing.assert_allclose(f[0], [-2.0, 0.0, 3.0], atol=1e-2 if dtype == "float32" else 1e-7)
    assert (np.diff(f, axis=-1) >= 0).all()
    expected = [False, dtype == "float32", True]
    assert np.asarray(spectra.stable(f)).tolist() == expected
    assert spectra.is_minimum(np.asarray(matrices)).tolist() == expected  # the same rule without the spectrum


def test_an_unknown_spectrum_setting_is_refused():
    with pytest.raises(ValueError, match=r"^Scene.spectrum must be one of \('auto', 'full', 'minimum'\), got 'none'$"):
        jaxgran.physical().replace(spectrum="none")


def test_the_minimum_check_without_the_spectrum_is_stables_rule_on_banded_matrices():
    """`spectra.is_minimum` (Lanczos for the largest eigenvalue, a banded Cholesky factorisation) against
    the rule read from numpy's dense eigenvalues, on matrices built like a sheet's: the Laplacian of a
    random weighted graph of half-bandwidth 30 over 600 sites (positive semidefinite, with the zero mode
    of a translation), shifted down by 0.5 and 2 times the rule's allowance (`STABLE_EPS` machine
    epsilons of the largest eigenvalue: a minimum within rounding, and a saddle), or by 1e-3 of it (a
    clear saddle), and the zero matrix (a minimum)."""
    rng = np.random.default_rng(11)
    m, b = 600, 30
    w = np.triu(np.tril(rng.uniform(0, 1, (m, m)), -1), -b)
    w = w + w.T
    laplacian = np.diag(w.sum(1)) - w
    largest = np.linalg.eigvalsh(laplacian)[-1]
    allowance = spectra.STABLE_EPS * np.finfo(float).eps * largest
    shifted = [laplacian - c * np.eye(m) for c in (0.0, 0.5 * allowance, 2 * allowance, 1e-3 * largest)]
    matrices = np.stack(shifted + [np.zeros((m, m))])
    by_rule = np.asarray(spectra.stable(spectra.signed_sqrt(np.linalg.eigvalsh(matrices))))
    assert by_rule.tolist() == [True, True, False, False, True]
    assert spectra.is_minimum(matrices).tolist() == by_rule.tolist()


def test_banded_eigenfrequencies_equal_the_dense_ones():
    """Symmetric matrices of a common band (half-bandwidth 40 of 600, as a sheet's dynamical matrix is) go to
    the banded solver with the dense solver's eigenvalues to 1e-13 of the largest; a full matrix, or a
    size below `BANDED_FROM`, takes the dense path itself, bit for bit."""
    rng = np.random.default_rng(7)
    m, b = 600, 40
    a = rng.normal(size=(2, m, m))
    a = np.triu(np.tril(a + a.transpose(0, 2, 1), b), -b)  # banded, symmetric
    assert m >= spectra.BANDED_FROM
    banded, dense = spectra.eigenfrequencies(a), spectra.eigenfrequencies(a, banded_from=None)
    assert not np.array_equal(banded, dense)  # another solver ran
    scale = np.abs(dense).max() ** 2
    np.testing.assert_allclose(np.sign(banded) * banded ** 2, np.sign(dense) * dense ** 2, rtol=0, atol=1e-13 * scale)
    full = a + rng.normal(size=(1, m, m)) * 1e-3
    full = full + full.transpose(0, 2, 1)
    np.testing.assert_array_equal(spectra.eigenfrequencies(full), spectra.eigenfrequencies(full, banded_from=None))
    small = a[:, :100, :100]
    np.testing.assert_array_equal(spectra.eigenfrequencies(small), spectra.signed_sqrt(np.linalg.eigvalsh(small)))


@pytest.mark.slow  # FIRE on a 16 x 16 sheet
def test_a_large_sheets_spectrum_by_the_banded_solver_is_the_dense_one(monkeypatch):
    """`evaluation.relax` on a sheet of 256 disks (512 degrees of freedom, the smallest banded size): the
    eigenfrequencies by the banded solver equal the dense path's to 1e-13 of the largest eigenvalue, and
    the stability flags and band gaps agree."""
    import functools

    from jaxgran import evaluation
    from jaxgran.scene import sheet

    scene = sheet(16, 16, spectrum="full")
    genomes = np.random.default_rng(3).integers(0, 2, (2, scene.n_disks))
    banded = evaluation.relax(genomes, scene)[1].frequencies
    checked = evaluation.relax(genomes, scene.replace(spectrum="auto"))[1]  # from 256 disks: the check alone
    assert np.isnan(checked.frequencies).all() and checked.minimum.tolist() == spectra.stable(banded).tolist()
    monkeypatch.setattr(spectra, "eigenfrequencies", functools.partial(spectra.eigenfrequencies, banded_from=None))
    dense = evaluation.relax(genomes, scene)[1].frequencies
    assert 2 * scene.n_disks >= spectra.BANDED_FROM and not np.array_equal(banded, dense)
    square = lambda f: np.sign(f) * f ** 2
    np.testing.assert_allclose(square(banded), square(dense), rtol=0, atol=1e-13 * np.abs(square(dense)).max())
    assert np.array_equal(spectra.stable(banded), spectra.stable(dense))
    for a, b in zip(spectra.band_gap(banded, scene.spectrum_cutoff), spectra.band_gap(dense, scene.spectrum_cutoff)):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-10)


def test_band_gap_when_there_is_none():
    none = spectra.band_gap(jnp.array([-2.0, 0.0, 3.0]), 1e-4)  # one frequency above the cutoff
    assert none.width == -np.inf and np.isnan(none.start) and np.isnan(none.end)
    gap = spectra.band_gap(jnp.array([0.0, 1.0, 2.0, 5.0, 5.5]), 1e-4)
    assert [float(x) for x in gap] == [2.0, 5.0, 3.0]


SADDLES = ["101010111010", "000111110001"]  # 3 x 4 materials FIRE relaxes onto saddles


def test_a_relaxed_saddle_is_unstable(tiny, short, random_genomes):
    """Two 3 x 4 materials where FIRE converges (|F| < 1e-11) onto a saddle: a frequency near -4.5,
    a clearly negative eigenvalue. The paper's 6 x 5 random materials relax to minima. The minimum check
    alone (`spectrum="minimum"`: the same compiled relaxation, the spectrum left out) judges them alike."""
    relaxed, s = jaxgran.evaluation.relax(SADDLES + ["111000000111"], tiny)
    assert relaxed.converged.all()
    assert (s.frequencies[:2, 0] < -4).all()
    assert np.asarray(spectra.stable(s.frequencies)).tolist() == s.minimum.tolist() == [False, False, True]
    assert jaxgran.evaluation.relax(random_genomes, short)[1].minimum.all()
    _, checked = jaxgran.evaluation.relax(SADDLES + ["111000000111"], tiny.replace(spectrum="minimum"))
    assert checked.minimum.tolist() == [False, False, True] and np.isnan(checked.frequencies).all()
    band = spectra.band_gap(checked.frequencies, tiny.spectrum_cutoff)
    assert all(np.isnan(np.asarray(x)).all() for x in band)  # not computed, not "no gap"


# ---- invalid designs stay invalid ------------------------------------------------------------------
def test_compare_search_keeps_invalid_polished_designs_out_of_the_front(tiny, monkeypatch):
    """CMA-ES's rounded designs, polished: one invalid everywhere (all its flips too) comes back with
    -inf objectives, not 1e-300, and the front leaves it out."""
    compare = experiment_scripts.load("compare_search")
    start = np.array([[0] * 12, [1] * 12], np.int8)

    def objective(self, genomes, scene, replicas=None):  # design 1 and its neighbours (>= 11 ones) are invalid
        ones = genomes.sum(-1, keepdims=True).astype(float)
        return np.where(ones >= 11, -np.inf, np.concatenate([1 + ones, 13 - ones], -1))

    monkeypatch.setattr(Objective, "__call__", objective)
    monkeypatch.setattr(cmaes, "search", lambda key, scene, w, generations, population: (start, None, 10))
    genomes, f, used = compare.run_cmaes(0, 100, tiny, designs=2)
    assert np.isneginf(f[1]).all() and np.isfinite(f[0]).all()
    assert used == 10 + 2 + 2 * 12  # the polish's single-trajectory replica-runs counted
    front_genomes, front = compare.front_of(genomes, f)
    np.testing.assert_array_equal(front, f[:1])
    np.testing.assert_array_equal(front_genomes, genomes[:1])


def test_contact_model_comparison_evaluates_only_what_it_compares(tmp_path, monkeypatch):
    compare = experiment_scripts.load("compare_contact_models")
    evaluated = []

    def evaluate(genomes, scene, replicas):
        assert replicas == 1  # both models on single trajectories
        evaluated.append(scene)
        ones = np.ones(len(genomes))
        return types.SimpleNamespace(andness=ones, xorness=ones, valid=ones > 0, retried=ones < 0)

    monkeypatch.setattr(jaxgran, "evaluate", evaluate)
    monkeypatch.setattr(sys, "argv", ["compare_contact_models.py", "--samples", "3", "--chunk", "2",
                                      "--out", str(tmp_path)])
    compare.main()
    assert evaluated == [jaxgran.physical(), jaxgran.gecco2022()] * 2
    assert (tmp_path / "comparison.json").exists()


# ---- CMA-ES and random search ----------------------------------------------------------------------
@pytest.mark.slow  # a CMA-ES run: half a minute or more on 2 cores
def test_cmaes_finds_the_optimum_of_a_known_relaxed_objective(tiny, monkeypatch):
    """Relaxed objectives replaced by `-|s - t_j|^2` with a known binary optimum `t_j` per objective,
    unsound (`ok` False) where `s_0 > 0.5`: weight (1, 0) rounds to `t_1` with bit 0 forced to 0
    (never the unsound optimum), weight (0, 1) to `t_2`; the budget is counted exactly."""
    rng = np.random.default_rng(1)
    targets = rng.integers(0, 2, (2, tiny.n_disks))
    targets[:, 0] = 1, 0

    def objectives(s, scene):
        s = np.asarray(s)
        value = -np.sum((s[:, None, :] - targets[None]) ** 2, axis=-1)
        return gradient.RelaxedObjectives(value, s[:, 0] <= 0.5)

    monkeypatch.setattr(gradient, "objectives", objectives)
    weights = np.array([[1.0, 0.0], [0.0, 1.0]])
    rounded, final, used = cmaes.search(jax.random.PRNGKey(0), tiny, weights, generations=80, population=12)
    expected = targets.copy()
    expected[0, 0] = 0
    np.testing.assert_array_equal(rounded, expected)
    assert final.shape == (2, 2) and used == 80 * 2 * 12 + 2


def test_random_search_scores_what_evaluate_scores(tiny, tmp_path):
    """Chunked (2 + 1) scores equal one `evaluate` of the same uniform genomes, logged chunk by chunk in a
    run folder and resumed from its log; statistics skip invalid samples."""
    out = random_search.sample(3, 5, tiny, chunk=2)
    genomes = np.random.default_rng(5).integers(0, 2, (3, tiny.n_disks))
    np.testing.assert_array_equal(out["genomes"], genomes)
    e = jaxgran.evaluate(genomes, tiny)
    np.testing.assert_array_equal(out["valid"], e.valid)
    for name in ("andness", "xorness"):
        np.testing.assert_allclose(out[name], getattr(e, name), rtol=1e-12)

    with run_folder.hold(tmp_path / "r", {"any": 1}) as folder:  # chunk by chunk in a folder's log, resumed
        logged = random_search.sample(3, 5, tiny, chunk=2, folder=folder)
        first = folder.log()[0]
        folder.append(0, **{**first, "andness": first["andness"] + 1})  # a mark: chunk 0 read back, not rerun
        resumed = random_search.sample(3, 5, tiny, chunk=2, folder=folder)
    assert [len(e["valid"]) for e in folder.log()] == [2, 1]
    for name in logged:
        np.testing.assert_array_equal(logged[name], out[name])
    np.testing.assert_array_equal(resumed["andness"], out["andness"] + [1, 1, 0])

    stats = random_search.statistics(np.array([3.0, 1.0, 2.0, 0.0]), np.array([True, True, True, False]))
    sem = stats.pop("mean_sem")  # the std (ddof=1) of 3, 1, 2 is 1: its standard error 1/sqrt(3)
    assert stats == {"min": 1.0, "max": 3.0, "mean": 2.0, "median": 2.0, "argmin": 1, "argmax": 0}
    assert sem == pytest.approx(1 / np.sqrt(3), rel=1e-14)


def test_continuous_comparison_holds_its_folder_and_keeps_a_seed_with_nothing_valid(tmp_path, monkeypatch, capsys):
    """compare_continuous.py: a seed whose search found no valid design is recorded as such (the table
    says so, the summary skips it), and a rerun in the same folder with another budget is refused
    instead of reusing the old results; more seeds may be added."""
    script = experiment_scripts.load("compare_continuous")
    monkeypatch.setattr(script, "gradient_cost", lambda scene: 2.0)
    monkeypatch.setattr(script, "METHODS", {"nothing": lambda seed, budget, scene: (None, np.inf)})
    config = dict(budget=10, seeds=1, confirm=2, inputs=[11, 26])
    results = script.run(tmp_path, config)
    assert results["nothing/0"]["valid"] is False and results["gradient_cost"] == 2.0
    assert "| nothing | none | none | none |" in (tmp_path / "table.md").read_text()
    with pytest.raises(ValueError, match="other settings"):
        script.run(tmp_path, {**config, "budget": 20})
    assert set(script.run(tmp_path, {**config, "seeds": 2})) == {"gradient_cost", "nothing/0", "nothing/1"}
