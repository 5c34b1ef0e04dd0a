"""AFPO in JAX against independent references: pymoo's non-dominated sorting, a plain-Python port of
the authors' reduction loop, and the authors' genome rules; and the polycomputing run's resume."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from pymoo.util.nds.non_dominated_sorting import NonDominatedSorting

import jaxgran
from jaxgran.materials import Materials
from jaxgran.search.algorithms import afpo
from jaxgran.search.objectives import Objective
from jaxgran.search.runs import polycomputing

SCENE = jaxgran.gecco2023()
PROBLEM = polycomputing.problem(SCENE)


def _population(seed, n, ages=8):
    rng = np.random.default_rng(seed)
    genomes = polycomputing.Genome(jnp.asarray(rng.integers(10, 101, (n, 30)), jnp.int32),
                                   jnp.asarray(np.tile([0, 1], (n, 1)), jnp.int32))
    return genomes, rng.normal(size=(n, 2)), rng.integers(0, ages, n), np.arange(n)


@pytest.mark.slow  # many compiled reductions: half a minute or more on 2 cores
def test_reduction_keeps_every_non_dominated_genome_when_they_fit():
    """Of 40 genomes reduced to 20, every one on pymoo's first front of (age, -fitness) survives, and the
    survivors are 20 distinct genomes in their original order."""
    for seed in range(5):
        genomes, fitness, age, ids = _population(seed, 40)
        front = NonDominatedSorting().do(np.column_stack([age, -fitness]), only_non_dominated_front=True)
        assert len(front) <= 20
        keep = np.asarray(afpo.reduce(jax.random.PRNGKey(seed), genomes, jnp.asarray(fitness), jnp.zeros((40, 2)),
                                      jnp.asarray(age), jnp.asarray(ids), 20, PROBLEM))
        assert len(set(keep)) == 20 and (np.diff(keep) > 0).all()
        assert set(front) <= set(keep.tolist())


def _reference_reduce(rng, tenths, fitness, age, ids, size):
    """The authors' reducePopulation, in plain Python: random pairs, the dominated one removed; when
    the front is crowded, a close pair (every stiffness within 2) drops the second (their tiebreak is
    always equal), and after 2*size draws any pair drops its second."""
    def dominates(i, j):
        if age[i] > age[j] or (fitness[i] < fitness[j]).any():
            return False
        return age[i] < age[j] or (fitness[i] > fitness[j]).any() or ids[i] < ids[j]

    alive = list(range(len(age)))
    crowded = sum(not any(dominates(j, i) for j in alive if j != i) for i in alive) > size
    count = 0
    while len(alive) > size:
        count += 1
        a, b = rng.choice(len(alive), 2, replace=False)
        i, j = alive[a], alive[b]
        if dominates(i, j):
            alive.remove(j)
        elif dominates(j, i):
            alive.remove(i)
        elif crowded and (np.abs(tenths[i] - tenths[j]) <= 20).all():
            alive.remove(j)
        elif crowded and count > 2 * size:
            alive.remove(j)
    return alive


@pytest.mark.parametrize("ages", [8, 1])  # a typical population; one with every age equal and a crowded front
def test_reduction_survival_matches_the_authors_loop(ages):
    """Each genome's survival frequency over 300 reductions, ours against the plain-Python port of theirs,
    agrees within 5 standard errors of a frequency (with one age the front is crowded: the close-pair
    and the 2*size rules decide)."""
    n, size, trials = 16, 8, 300
    genomes, fitness, age, ids = _population(7, n, ages)
    genomes = genomes._replace(tenths=genomes.tenths // 4 + 40)  # stiffnesses close enough to meet the rule
    if ages == 1:
        fitness = np.column_stack([fitness[:, 0], -fitness[:, 0]])  # all mutually non-dominated
    reduce = jax.jit(jax.vmap(lambda k: afpo.reduce(k, genomes, jnp.asarray(fitness), jnp.zeros((n, 2)),
                                                    jnp.asarray(age), jnp.asarray(ids), size, PROBLEM)))
    ours = np.zeros(n)
    for keep in np.asarray(reduce(jax.random.split(jax.random.PRNGKey(0), trials))):
        ours[keep] += 1 / trials
    rng, theirs = np.random.default_rng(0), np.zeros(n)
    for _ in range(trials):
        theirs[_reference_reduce(rng, np.asarray(genomes.tenths), fitness, age, ids, size)] += 1 / trials
    spread = np.sqrt(np.maximum(theirs * (1 - theirs), 0.25 / trials) * 2 / trials)
    assert (np.abs(ours - theirs) <= 5 * spread).all(), (ours, theirs)


@pytest.mark.slow  # compiles the polycomputing operators: half a minute or more on 2 cores
def test_ask_children_age_with_their_parents_and_one_newcomer():
    state = afpo.init(jax.random.PRNGKey(0), 10, PROBLEM, 2)
    first = afpo.ask(jax.random.PRNGKey(1), state, PROBLEM)
    np.testing.assert_array_equal(first.ids, np.arange(10))
    state = afpo.tell(jax.random.PRNGKey(2), first, jnp.asarray(np.random.default_rng(0).normal(size=(10, 2))),
                      state, PROBLEM)
    state = state._replace(age=jnp.arange(10, dtype=jnp.int32))
    children = afpo.ask(jax.random.PRNGKey(3), state, PROBLEM)
    assert children.age[-1] == 0 and set(np.asarray(children.age[:-1]).tolist()) <= set(range(1, 11))
    np.testing.assert_array_equal(children.ids, np.arange(10, 20))
    told = afpo.tell(jax.random.PRNGKey(4), children, jnp.zeros((10, 2)), state, PROBLEM)
    assert told.age.shape == (10,) and int(told.next_id) == 20 and int(told.generation) == 2


@pytest.mark.slow  # 4000 genomes through the compiled operators: half a minute or more on 2 cores
def test_genomes_follow_the_authors_rules():
    """Random genomes: stiffness 1.0..10.0 at 0.1, ports distinct and never the source or the output.
    Mutations: 75 % move exactly one stiffness (by a nonzero step, within [1, 10]), the others exactly one
    port (to a legal free disk), a and b evenly."""
    keys = jax.random.split(jax.random.PRNGKey(5), 4000)
    g = jax.vmap(PROBLEM.random)(keys)
    tenths, ports = np.asarray(g.tenths), np.asarray(g.inputs)
    assert tenths.min() >= 10 and tenths.max() <= 100 and len(np.unique(tenths)) == 91
    assert (ports[:, 0] != ports[:, 1]).all() and not np.isin(ports, [3, 27]).any()
    child = jax.vmap(PROBLEM.mutate)(jax.random.split(jax.random.PRNGKey(6), 4000), g)
    moved_k = (np.asarray(child.tenths) != tenths).sum(1)
    moved_p = (np.asarray(child.inputs) != ports).sum(1)
    assert ((moved_k == 1) ^ (moved_p == 1)).all() and (moved_k + moved_p == 1).all()
    assert abs((moved_k == 1).mean() - 0.75) < 0.03
    assert abs((np.asarray(child.inputs)[:, 0] != ports[:, 0]).mean() - 0.125) < 0.02
    c = np.asarray(child.inputs)
    assert (c[:, 0] != c[:, 1]).all() and not np.isin(c, [3, 27]).any()
    assert np.asarray(child.tenths).min() >= 10 and np.asarray(child.tenths).max() <= 100


def test_best_is_the_authors_scan():
    """`findBestGenome`: the first genome, replaced by any later one strictly better in every objective."""
    fitness = jnp.array([[0.0, 0.0], [1.0, -1.0], [0.5, 0.5], [0.6, 0.5], [0.7, 0.6]])
    state = afpo.State(None, fitness, fitness, jnp.zeros(5, jnp.int32), jnp.arange(5), jnp.int32(5), jnp.int32(1))
    assert int(afpo.best(state)) == 4
    assert int(afpo.best(state._replace(fitness=fitness[:4]))) == 2


@pytest.mark.slow  # three tiny AFPO runs and their confirmations: half a minute or more on 2 cores
def test_polycomputing_run_resumes_and_extends_bit_for_bit(tmp_path):
    """Two generations, then extended to three, end in the state a straight three-generation run reaches."""
    config = polycomputing.default_config(runs=2, population=4, generations=2, confirm=2,
                                          scene={"steps": 1000, "record_start": 500})
    polycomputing.run(tmp_path / "a", config)
    summary = polycomputing.run(tmp_path / "a", {**config, "generations": 3})
    straight = polycomputing.run(tmp_path / "b", {**config, "generations": 3})
    with np.load(tmp_path / "a" / "checkpoint.npz") as a, np.load(tmp_path / "b" / "checkpoint.npz") as b:
        assert a.files == b.files and all(np.array_equal(a[k], b[k]) for k in a.files)
    assert summary == {**straight, "search_seconds": summary["search_seconds"]}
    assert len(summary["best_per_run"]) == 2 and len(summary["authors"]) == 5
    front = json.loads((tmp_path / "a" / "front.json").read_text())
    for m in front:  # the search's worst errors, and the confirmed object of fresh replicas beside them
        assert set(m) == {"run", "stiffness", "inputs", "worst_error", "confirmed"}
        assert m["confirmed"]["replicas"] == 2 and len(m["confirmed"]["chaotic"]) == 2
        for errors in (m["worst_error"], m["confirmed"]["worst_error"]):
            assert set(errors) == {"10", "20"} and all(v is None or 0 <= v <= 1.5 for v in errors.values())
    fewer = polycomputing.run(tmp_path / "b", {**config, "generations": 2})  # asks for fewer: reports what ran
    assert fewer["generations"] == 3 and fewer["replica_runs"] == summary["replica_runs"]


@pytest.mark.slow  # a tiny AFPO run and its confirmation: half a minute or more on 2 cores
def test_polycomputing_run_with_no_valid_material_reports_none(tmp_path, monkeypatch):
    """A run whose every material is invalid ends with no best (None), not an error; the authors' bests
    are still confirmed beside it."""
    class Invalid(Objective):  # the search finds every material invalid; the confirmation measures as ever
        def __call__(self, population, *args, **kwargs):
            return np.full((len(population.stiffness), 2), -np.inf)

    monkeypatch.setattr(polycomputing, "objective", lambda scene, gate="NAND": Invalid((gate, gate), "error"))
    config = polycomputing.default_config(runs=1, population=4, generations=1, confirm=2,
                                          scene={"steps": 1000, "record_start": 500})
    summary = polycomputing.run(tmp_path, config)
    assert summary["best_per_run"] == [None] and summary["our_best"] is None
    assert summary["at_least_as_small_on_every_frequency"] is False and len(summary["authors"]) == 5
    assert json.loads((tmp_path / "front.json").read_text()) == []


@pytest.mark.parametrize("changes, message", [
    (dict(confirm_seed=0), "confirm_seed must differ from seed"),
    (dict(scene={"k_stiff": 1.0}), "scene.k_stiff must exceed scene.k_soft"),
    (dict(scene={"k_soft": 1.05}), "scene.k_soft must lie on the genome's 0.1 grid"),
    (dict(preset="gecco2022"), "the scene needs source disks"),
    (dict(gate="XOR3"), "gate 'XOR3' has 3 inputs"),  # a 3-input gate on the 2-input scene
    (dict(scene={"input_disks": (11, 26, 12)}), "needs two input_disks"),  # the genome evolves two ports
    (dict(scene={"k_soft": 0.0}), "Scene.k_soft must be a finite number > 0"),
])
def test_polycomputing_refuses_bad_settings_before_any_folder(tmp_path, changes, message):
    """Each bad setting is refused by name, by `default_config` and by `run` before it writes anything,
    so that the corrected retry starts clean; `problem` refuses a range no mutation could move in."""
    with pytest.raises(ValueError, match=message):
        polycomputing.default_config(**changes)
    with pytest.raises(ValueError, match=message):
        polycomputing.run(tmp_path / "run", {**polycomputing.default_config(), **changes})
    assert not (tmp_path / "run").exists()
    if "k_stiff" in changes.get("scene", {}):
        with pytest.raises(ValueError, match=message):
            polycomputing.problem(jaxgran.preset("gecco2023", **changes["scene"]))


def test_close_pairs_compare_stiffness_as_the_authors_floats():
    """The authors' rule, `abs(k_a - k_b) <= 2` on their float stiffnesses (tenths / 10 in float64): of
    the pairs of grid values exactly 2.0 apart in decimal, those where float rounding puts them
    above 2 (3.1 and 1.1: 2.0000000000000004) are not close, as in their code; integer tenths would
    call every one close."""
    tenths = np.arange(10, 101)
    a, b = np.meshgrid(tenths, tenths)
    a, b = a[np.abs(a - b) == 20], b[np.abs(a - b) == 20]
    theirs = np.array([abs(x / 10 - y / 10) <= 2 for x, y in zip(a.tolist(), b.tolist())])
    genome = lambda t: polycomputing.Genome(jnp.full((30,), t, jnp.int32), jnp.array([11, 26], jnp.int32))
    ours = np.array([bool(PROBLEM.close(genome(x), genome(y))) for x, y in zip(a, b)])
    np.testing.assert_array_equal(ours, theirs)
    assert 0 < (~theirs).sum() < len(theirs)  # some pairs 2.0 apart are not close in floats, most are


THREE = jaxgran.gecco2023(input_disks=(11, 26, 12))  # a scene of three inputs


@pytest.mark.slow
@pytest.mark.parametrize("k_soft, k_stiff", [(0.1, 0.3), (1.0, 1.1), (9.9, 10.0), (0.7, 2.3)])
def test_genomes_keep_any_stiffness_range_and_reach_both_ends(k_soft, k_stiff):
    """On a scene of range `[k_soft, k_stiff]` (the ends of the authors' [1, 10] and ranges beyond it, two
    grid points the narrowest), random genomes and their mutations hold exactly the 0.1 grid's values
    `np.arange(low, high + 1) / 10` and reach both ends; the continuous materials at the ends (every
    disk at `k_soft`, every disk at `k_stiff`) are the scene's own floats, so `evaluate` accepts them, and
    a material one grid step outside is refused in one line before any work."""
    scene = jaxgran.gecco2023(k_soft=k_soft, k_stiff=k_stiff)
    prob = polycomputing.problem(scene)
    g = jax.vmap(prob.random)(jax.random.split(jax.random.PRNGKey(1), 300))
    child = jax.vmap(prob.mutate)(jax.random.split(jax.random.PRNGKey(2), 300), g)
    low, high = round(k_soft * 10), round(k_stiff * 10)
    for genomes in (g, child):
        k = polycomputing.materials(genomes).stiffness
        assert set(np.unique(k).tolist()) <= set((np.arange(low, high + 1) / 10).tolist())
        assert k.min() == k_soft and k.max() == k_stiff  # both ends reached, as the scene's floats
    moved = np.asarray(child.tenths) != np.asarray(g.tenths)
    assert (moved.sum(1) <= 1).all() and moved.any()
    if high == low + 1:  # two grid points: a moved stiffness is the other one
        assert (np.asarray(child.tenths)[moved] == low + high - np.asarray(g.tenths)[moved]).all()
    ends = Materials(np.array([[k_soft] * 30, [k_stiff] * 30]), np.array([[11, 26], [11, 26]]))
    jaxgran.materials.validate(ends, scene)  # accepted: no ValueError
    for outside in (k_soft - 0.1, k_stiff + 0.1):
        if outside <= 0:
            continue
        m = Materials(np.full((1, 30), outside), np.array([[11, 26]]))
        with pytest.raises(ValueError, match=r"stiffness must be finite and in \[k_soft, k_stiff\]"):
            jaxgran.evaluate(m, scene)


@pytest.mark.slow
def test_afpo_runs_a_three_input_scene_at_its_ports():
    """AFPO over a scene of three inputs with its ports fixed (`move_ports=False`): every genome it makes
    keeps the scene's three input disks and a stiffness on the grid, a generation reduces 2P to P
    distinct genomes, and its materials are ones that scene accepts. The authors' port moves draw two
    ports, so `problem` refuses them on three inputs, in one line."""
    prob = polycomputing.problem(THREE, move_ports=False)
    state = afpo.init(jax.random.PRNGKey(0), 6, prob, 2)
    first = afpo.ask(jax.random.PRNGKey(1), state, prob)
    state = afpo.tell(jax.random.PRNGKey(2), first, jnp.asarray(np.random.default_rng(0).normal(size=(6, 2))),
                      state, prob, jnp.zeros((6, 2)))
    children = afpo.ask(jax.random.PRNGKey(3), state, prob)
    told = afpo.tell(jax.random.PRNGKey(4), children, jnp.asarray(np.random.default_rng(1).normal(size=(6, 2))),
                     state, prob, jnp.zeros((6, 2)))
    for genomes in (first.genomes, children.genomes, told.genomes):
        assert (np.asarray(genomes.inputs) == np.array(THREE.input_disks)).all()
        tenths = np.asarray(genomes.tenths)
        assert tenths.shape == (6, 30) and tenths.min() >= 10 and tenths.max() <= 100
    assert len(set(np.asarray(told.ids).tolist())) == 6
    m = jaxgran.materials.validate(polycomputing.materials(told.genomes), THREE)
    np.testing.assert_array_equal(m.inputs, np.tile(THREE.input_disks, (6, 1)))
    with pytest.raises(ValueError, match="two input_disks"):
        polycomputing.problem(THREE)
