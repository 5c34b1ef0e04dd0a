"""The EvoApplications 2022 AFPO rules against a plain-Python port of the authors' genome rules and
reduction loop (AtoosaParsa/AcousticLogicGates, `genome_seed_binary.py`, `afpo_seed_binary.py`), and
their experiment's run folder: resume bit for bit, confirmation by the exact preset."""

import json
import pathlib
import shutil

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxgran.search.algorithms import afpo
from jaxgran.search.objectives import Objective
from jaxgran.search.runs import evoapps2022

import experiment_scripts


def their_dominates(a, b):
    """Their `GENOME.Dominates`, on `(fitness, age, id)` with their fitness minimised (ours negated)."""
    (fa, age_a, ida), (fb, age_b, idb) = a, b
    if fa <= fb:
        if age_a <= age_b:
            if fa != fb and age_a == age_b:
                return True
            return ida > idb
    return False


def test_dominance_is_theirs():
    rng = np.random.default_rng(0)
    n = 40
    fitness, age, ids = rng.integers(0, 4, n).astype(float), rng.integers(0, 3, n), rng.permutation(n)
    ours = np.asarray(afpo.dominates_evoapps2022(jnp.asarray(age), jnp.asarray(fitness), jnp.asarray(ids)))
    theirs = np.array([[their_dominates((-fitness[i], age[i], ids[i]), (-fitness[j], age[j], ids[j])) for j in range(n)]
                       for i in range(n)])
    np.testing.assert_array_equal(ours, theirs)


def their_contract(fitness, age, ids, size, rng):
    """Their `Contract`: aggressor and defender among the first `size` places of the list."""
    alive = list(range(len(age)))
    while len(alive) > size:
        while True:
            a = rng.integers(size)
            d = rng.integers(size)
            while d == a:
                d = rng.integers(size)
            if their_dominates((-fitness[alive[a]], age[alive[a]], ids[alive[a]]),
                               (-fitness[alive[d]], age[alive[d]], ids[alive[d]])):
                break
        del alive[d]
    return alive


def test_reduction_removes_what_theirs_removes():
    """Over 400 reductions of one list of 9 genomes to 5, each genome survives as often as in their loop
    (within 5 standard errors of a binomial share): the same draws among the first places."""
    rng = np.random.default_rng(1)
    size, n, trials = 5, 9, 400
    fitness, age, ids = rng.normal(size=n), rng.integers(0, 3, n), np.arange(n)
    reduce = jax.jit(jax.vmap(lambda k: afpo.reduce_evoapps2022(k, jnp.asarray(fitness), jnp.asarray(age),
                                                                jnp.asarray(ids), size)))
    ours = np.zeros(n)
    for keep in np.asarray(reduce(jax.random.split(jax.random.PRNGKey(0), trials))):
        assert len(set(keep.tolist())) == size and (np.diff(keep) > 0).all()  # distinct, in list order
        ours[keep] += 1
    theirs = np.zeros(n)
    for _ in range(trials):
        theirs[their_contract(fitness, age, ids, size, rng)] += 1
    share = (ours + theirs) / (2 * trials)
    se = np.sqrt(np.maximum(share * (1 - share), 1e-3) * 2 / trials)
    assert (np.abs(ours - theirs) / trials <= 5 * se).all(), (ours, theirs)
    assert ours.min() < trials  # the test can fail: some genome is removed in some trial


@pytest.mark.slow
def test_a_generation_adds_p_minus_2_mutants_and_a_newcomer():
    prob = evoapps2022.problem(30, 0.05)
    state = afpo.init(jax.random.PRNGKey(0), 6, prob, 1)
    state = afpo.start(state, jnp.arange(6.0)[:, None])
    children = afpo.ask(jax.random.PRNGKey(1), state, prob, "evoapps2022")
    assert children.genomes.shape == (5, 30) and children.age[-1] == 0 and (children.age[:-1] == 1).all()
    assert children.ids.tolist() == list(range(6, 11))
    told = afpo.tell(jax.random.PRNGKey(2), children, jnp.zeros((5, 1)), state, prob, rules="evoapps2022")
    assert told.fitness.shape == (6, 1) and int(told.generation) == 2 and int(told.next_id) == 12
    with pytest.raises(ValueError, match="rules must be one of"):
        afpo.ask(jax.random.PRNGKey(1), state, prob, "evoapps2023")


@pytest.mark.slow  # tiny AFPO runs of the mass model and their confirmation: a minute on 2 cores
def test_run_resumes_bit_for_bit_and_confirms_with_the_preset(tmp_path):
    config = evoapps2022.default_config(runs=2, population=4, generations=3, confirm=2)
    assert config["search_changes"] == {"relaxation": "fire"} and evoapps2022.scene(config).relaxation == "steepest_descent"
    evoapps2022.run(tmp_path / "a", {**config, "generations": 2})
    extended = evoapps2022.run(tmp_path / "a", config)  # resumes from generation 2's checkpoint
    straight = evoapps2022.run(tmp_path / "b", config)
    with np.load(tmp_path / "a" / "checkpoint.npz") as a, np.load(tmp_path / "b" / "checkpoint.npz") as b:
        assert a.files == b.files and all(np.array_equal(a[k], b[k]) for k in a.files)
    assert extended["bests"] == straight["bests"]
    with pytest.raises(ValueError, match="holds a run with other settings"):
        evoapps2022.run(tmp_path / "a", {**config, "bit_flip": 0.1})
    assert straight["evaluations"] == 2 * (4 + 2 * 3) and len(straight["bests"]) == 2
    for b in straight["bests"]:
        assert b["confirmed"]["replicas"] == 2 and b["confirmed"]["valid"]
    history = json.loads((tmp_path / "b" / "config.json").read_text())
    assert history["search_changes"] == {"relaxation": "fire"}


ROOT = pathlib.Path(__file__).resolve().parents[1]


def strict(text: str):
    """`json.loads` that refuses NaN and the infinities, which are not JSON."""
    def refuse(constant):
        raise ValueError(f"{constant} is not JSON")
    return json.loads(text, parse_constant=refuse)


@pytest.mark.slow
def test_a_run_whose_bests_are_all_invalid_writes_strict_json(tmp_path, monkeypatch):
    """Every material invalid (fitness -inf): the summary is strict JSON, null where a value is invalid."""
    monkeypatch.setattr(Objective, "__call__", lambda self, genomes, scene, replicas=None: np.full((len(genomes), 1),
                                                                                                   -np.inf))
    invalid = {"andness": None, "andness_sem": None, "valid": False, "chaotic": [[False] * 3], "replicas": 2, "seed": 1}
    monkeypatch.setattr(evoapps2022.confirm, "confirm", lambda genomes, *a: [dict(invalid) for _ in genomes])
    summary = evoapps2022.run(tmp_path, evoapps2022.default_config(runs=2, population=3, generations=2, confirm=2))
    assert strict((tmp_path / "summary.json").read_text()) == summary
    assert [b["andness"] for b in summary["bests"]] == [None, None] and summary["confirmed_median"] is None


def test_the_comparison_is_strict_json_and_ranks_an_invalid_best_lowest(tmp_path):
    """An arm whose best is invalid when confirmed: null in comparison.json, ranked below every valid best
    in the Mann-Whitney test (U counted by hand: pairs stiffness > mass, ties a half)."""
    module = experiment_scripts.load("run_evoapps2022")
    arm = lambda values: {"objective": "xorness", "bests": [
        {"confirmed": {"valid": v is not None, "xorness": v}} for v in values]}
    module.compare(tmp_path, {("mass", "XOR"): arm([3.0, None, None]), ("stiffness", "XOR"): arm([1.0, 2.0, 4.0])})
    result = strict((tmp_path / "comparison.json").read_text())["XOR"]
    assert result["mass"] == {"confirmed_bests": [3.0, None, None], "median": None}  # the middle one is invalid
    assert result["stiffness"] == {"confirmed_bests": [1.0, 2.0, 4.0], "median": 2.0}
    assert result["mann_whitney"]["U"] == 2 + 2 + 3  # 1 and 2 beat the two invalid, 4 beats all three


def test_a_committed_arm_is_read_back_and_extends_from_its_log(tmp_path, monkeypatch):
    """docs/evoapps2022's arms hold their checkpoint and generations log: a rerun with their settings
    reads the summary back without simulating; one more generation continues from generation 200 (the
    committed curves kept as they are, one row added), and a partial copy without the log is refused
    before anything is simulated."""
    arm = tmp_path / "mass_AND"
    shutil.copytree(ROOT / "docs" / "evoapps2022" / "mass_AND", arm)
    committed = strict((arm / "summary.json").read_text())
    curves = np.load(arm / "history.npz")["best"]

    def refuse(*args, **kwargs):
        raise AssertionError("simulated")

    monkeypatch.setattr(Objective, "__call__", refuse)
    monkeypatch.setattr(evoapps2022.confirm, "confirm", refuse)
    config = evoapps2022.default_config(model="mass", gate="AND")
    assert evoapps2022.run(arm, config) == committed
    assert curves.shape == (200, 10)

    simulated = []
    monkeypatch.setattr(Objective, "__call__", lambda self, genomes, scene, replicas=None: (
        simulated.append(len(genomes)) or np.zeros((len(genomes), 1))))
    monkeypatch.setattr(evoapps2022.confirm, "confirm", lambda genomes, *a: [
        {"andness": 0.0, "andness_sem": 0.0, "valid": True, "chaotic": [[False] * 3], "replicas": 16,
         "seed": 10000} for _ in genomes])
    evoapps2022.run(arm, {**config, "generations": 201})
    extended = np.load(arm / "history.npz")["best"]
    assert extended.shape == (201, 10) and np.array_equal(extended[:200], curves)
    assert 0 < sum(simulated) <= 10 * 49  # one generation's new genomes, not 200

    partial = tmp_path / "partial"
    shutil.copytree(ROOT / "docs" / "evoapps2022" / "mass_AND", partial, ignore=shutil.ignore_patterns("generations"))
    monkeypatch.setattr(Objective, "__call__", refuse)
    with pytest.raises(ValueError, match="no generations log .* a new --out"):
        evoapps2022.run(partial, {**config, "generations": 201})
