"""Confirmation and survival under noise: a confirmed record is what `evaluate` gives on fresh replicas,
an invalid design counts for nothing without dropping its run, a lucky single draw cannot evict a
well-measured front member under the guarded selection, and the lower confidence bound is the stated
one."""

import importlib
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxgran
from jaxgran.materials import Materials
from jaxgran.search import confirm
from jaxgran.search.algorithms import nsga2
from jaxgran.search.runs import evoapps2022, experiment, polycomputing, random_search
from jaxgran.search.objectives import Objective, lcb_quantile


def test_a_confirmed_record_is_what_evaluate_gives_alone(short, random_genomes):
    """`confirm` of a batch gives, for each genome, exactly (bit for bit) what
    `evaluate(genome, replicas=R, seed=S, first_replica=1)` gives for it alone; a genome given twice
    gets the same record twice."""
    records = confirm.confirm(random_genomes[[0, 1, 2, 0]], short, Objective(), replicas=3, seed=123)
    assert len(records) == 4 and records[3] == records[0]
    for genome, record in zip(random_genomes[:3], records):
        alone = jaxgran.evaluate(genome, short, replicas=3, seed=123, first_replica=1)
        assert record["valid"] == bool(alone.valid[0]) and record["replicas"] == 3 and record["seed"] == 123
        if record["valid"]:
            assert record["andness"] == alone.andness[0] and record["xorness"] == alone.xorness[0]
            assert record["andness_sem"] == alone.andness_sem[0] and record["xorness_sem"] == alone.xorness_sem[0]
        assert record["chaotic"] == alone.chaotic[0].tolist()
    with pytest.raises(ValueError, match="confirmation replicas must be an integer >= 2"):
        confirm.confirm(random_genomes[:1], short, Objective(), replicas=1)


def test_an_invalid_confirmed_design_counts_for_nothing_and_its_run_stays():
    valid = {"andness": 2.0, "xorness": 3.0, "valid": True}
    invalid = {"andness": None, "xorness": None, "valid": False}
    per_run = confirm.hypervolumes([valid, invalid], [0, 1], 3, ["andness", "xorness"])
    assert per_run == [6.0, 0.0, 0.0]
    assert confirm.summary(per_run)["mean"] == 2.0 and confirm.summary(per_run)["std"] == pytest.approx(np.std([6, 0, 0], ddof=1))


class Scripted(Objective):
    """Gains scripted per genome and replica index: `script[genome bytes](replica) -> (AND-ness, XOR-ness)`,
    written as the gains `[[1, 1, a], [x, x, 1]]` whose gate-nesses they are."""

    def __init__(self, script):
        super().__init__()
        object.__setattr__(self, "script", script)

    def sample(self, genomes, scene, replicas=None, first_replica=0, seed=0):
        first = np.broadcast_to(first_replica, len(genomes))
        values = np.array([[[[1.0, 1.0, a], [x, x, 1.0]] for a, x in (self.script[g.tobytes()](j0 + r)
                                                                         for r in range(replicas))]
                           for g, j0 in zip(genomes, first)])
        return values, np.ones(len(genomes), bool)


def test_a_lucky_single_draw_cannot_evict_a_well_measured_member(short):
    """mu = 1: the member (2, 2) is measured with 4 regular replicas; an offspring reads (3, 3) on its
    first replica and (1.5, 1.5) on every later one. On single draws (the paper's protocol) it evicts the
    member; guarded, it is measured again (1, then 2, then 4 replicas: its mean falls below the member's)
    and the member survives."""
    member, lucky = np.zeros(30, np.int8), np.ones(30, np.int8)
    script = {member.tobytes(): lambda j: (2.0, 2.0), lucky.tobytes(): lambda j: (3.0, 3.0) if j == 0 else (1.5, 1.5)}
    tell = jax.jit(jax.vmap(nsga2.tell, (0, 0, 0, 0, None)))
    survivors = {}
    for r_max in (1, 8):
        cache = experiment._Cache(short, Scripted(script), 0, None)
        f_member = cache.objectives(member[None], 4)
        state = nsga2.State(jnp.asarray(member[None, None]), jnp.asarray(f_member[None]), jnp.zeros(1, jnp.int32))
        offspring = lucky[None, None]
        f = cache.objectives(offspring.reshape(1, 30), 1)
        keys = jax.random.split(jax.random.PRNGKey(0), 1)
        select = lambda s, f: tell(keys, offspring, f.reshape(1, 1, 2), s, nsga2.Params())
        state, _ = experiment._guarded(state, np.ones((1, 1), bool), offspring, f, cache, select, r_max)
        survivors[r_max] = np.asarray(state.population[0, 0]), cache.count(lucky), cache.replica_runs
    np.testing.assert_array_equal(survivors[1][0], lucky)
    np.testing.assert_array_equal(survivors[8][0], member)
    assert survivors[1][1:] == (1, 5) and survivors[8][1:] == (4, 8)  # every replica-run counted


def test_the_lower_confidence_bound_is_students_and_keeps_a_valid_material_valid():
    """The t quantiles of textbook tables (one-sided 0.975: 12.706 for 1 degree of freedom, 2.262 for
    9); a valid material whose bound is 0 or less keeps a finite objective, ranked below the others."""
    assert lcb_quantile(0.975, 2) == pytest.approx(12.706, abs=1e-3)
    assert lcb_quantile(0.975, 10) == pytest.approx(2.262, abs=1e-3)
    noisy = np.array([[[1, 1, 2.0], [3, 3, 1]], [[1, 1, 4.0], [1, 1, 1]]])  # AND-ness 2 and 4, XOR-ness 3 and 1
    values = noisy[None]  # [1 genome, 2 replicas, 2 frequencies, 3 cases]
    f, sem = Objective().score(values, np.array([True]), lcb_level=0.975)
    assert np.isfinite(f).all() and (f < 0).all()
    mean, _ = Objective().score(values, np.array([True]))
    np.testing.assert_allclose(f, mean - 12.7062 * sem, rtol=1e-4)
    with pytest.raises(ValueError, match="lcb_level must be a confidence level"):
        lcb_quantile(1.0, 3)


def test_gain_scores_are_the_papers_ratios_and_an_unsound_material_scores_minus_infinity():
    """`score` of replica gains `[G, R, F, 3]` (cases 01, 10, 11): AND-ness G11 / ((G01 + G10) / 2) at the
    first tone and XOR-ness ((G01 + G10) / 2) / G11 at the second, of the replica-mean gains (the paper's
    equations, written here); a material whose simulation is not `sound` (FIRE unconverged, unstable, a
    run not finite or not resolved by its float type) gets -inf in every objective, whatever its gains."""
    gains = np.random.default_rng(3).uniform(0.2, 2.0, (3, 4, 2, 3))
    mean = gains.mean(1)
    andness = mean[:, 0, 2] / ((mean[:, 0, 0] + mean[:, 0, 1]) / 2)
    xorness = ((mean[:, 1, 0] + mean[:, 1, 1]) / 2) / mean[:, 1, 2]
    f, _ = Objective().score(gains, np.array([True, False, True]))
    np.testing.assert_allclose(f[[0, 2]], np.stack([andness, xorness], -1)[[0, 2]], rtol=1e-13)
    assert np.isneginf(f[1]).all()


@pytest.mark.parametrize("search", ["experiment", "gradient_run", "polycomputing"])
def test_every_search_confirms_with_fresh_replicas_only(search):
    """Each search's settings fill the confirmation seed in the same way (`confirm.settle`) and refuse the
    search's own seed, or fewer than 2 replicas, before any work."""
    default_config = importlib.import_module(f"jaxgran.search.runs.{search}").default_config
    assert default_config(seed=3)["confirm_seed"] == 3 + confirm.SEED_OFFSET
    with pytest.raises(ValueError, match="confirm_seed must differ from seed"):
        default_config(seed=3, confirm_seed=3)
    with pytest.raises(ValueError, match="confirm must be an integer >= 2"):
        default_config(confirm=1)


def test_one_validity_rule_for_ratios_and_errors():
    """`measurement.valid`, the rule of `evaluate` and of every search: an unsound simulation or a
    non-finite objective is invalid; a ratio (gate-ness, contrast) must be positive, an error may be 0.
    `Objective.score` marks exactly those materials with -inf in every column."""
    from jaxgran import measurement

    sound = np.array([True, False, True, True, True])
    f = np.array([[1.0, 2.0], [1.0, 2.0], [np.nan, 2.0], [0.0, 2.0], [-1.0, np.inf]])
    assert measurement.valid(sound, f).tolist() == [True, False, False, False, False]
    assert measurement.valid(sound, f[:, :1], ratio=False).tolist() == [True, False, False, True, True]
    gains = np.ones((5, 2, 2, 3))  # [G, R, F, K]: AND-ness 1, XOR-ness 1 ...
    gains[3, :, 1] = [0.0, 0.0, 1.0]  # ... but XOR-ness 0 for material 3 (no output at 01 and 10)
    scored, _ = Objective().score(gains, sound)
    assert np.isneginf(scored).all(-1).tolist() == [False, True, False, True, False]
    assert np.isfinite(scored).all(-1).tolist() == [True, False, True, False, True]


# ---- every kind of run that writes confirmed records, against `evaluate` and numpy ----------------
def _gateness_by_hand(replica_gains, gate):
    """AND-ness (`AND`: case 11 over the mean of 01 and 10) or XOR-ness (`XOR`: the mean of 01 and 10 over
    11) of the replica-mean gains `[R, 3 or 4]` (00 first where measured), and its delta-method standard
    error from numpy's covariance of the per-replica means of the 1-cases and of the 0-cases."""
    g = np.asarray(replica_gains)[:, -3:]  # 01, 10, 11
    ones, zeros = ((g[:, 2], g[:, :2].mean(1)) if gate == "AND" else (g[:, :2].mean(1), g[:, 2]))
    hi, lo = ones.mean(), zeros.mean()
    c = np.cov(ones, zeros)  # ddof 1
    var = c[0, 0] / lo ** 2 - 2 * hi * c[0, 1] / lo ** 3 + hi ** 2 * c[1, 1] / lo ** 4
    return hi / lo, np.sqrt(var / len(g))


def _check_gain_record(record, genome, scene, gates, names, replicas, seed):
    """`record` is what `evaluate(genome, scene, replicas, seed, first_replica=1)` gives: bit for bit its
    fields, and the gate-nesses of its replica gains computed here by hand."""
    alone = jaxgran.evaluate(np.array([int(b) for b in genome], np.int8), scene, replicas=replicas, seed=seed,
                             first_replica=1)
    assert record["replicas"] == replicas and record["seed"] == seed
    assert record["chaotic"] == alone.chaotic[0].tolist()
    by_hand = [_gateness_by_hand(alone.replica_gains[0, :, f], gate) for gate, f in zip(gates, (0, -1))]
    valid = bool(alone.sound[0]) and all(np.isfinite(v) and v > 0 for v, _ in by_hand)
    assert record["valid"] == valid == bool(alone.valid[0])
    if not valid:
        assert all(record[n] is None for n in names)
        return
    for name, gate, (value, sem) in zip(names, gates, by_hand):
        field = "andness" if gate == "AND" else "xorness"
        assert record[name] == getattr(alone, field)[0] and record[f"{name}_sem"] == getattr(alone, f"{field}_sem")[0]
        assert record[name] == pytest.approx(value, rel=1e-12) and record[f"{name}_sem"] == pytest.approx(sem, rel=1e-9)


def test_confirmed_records_on_a_scene_with_source_disks_read_the_driven_cases(random_genomes):
    """gecco2023 measures 4 cases (00 first): the confirmed AND-ness and XOR-ness are those of the
    driven cases 01, 10, 11, as `evaluate` gives them (defect 1 of issue 34 broke this)."""
    scene = jaxgran.gecco2023(steps=1000, record_start=500)
    records = confirm.confirm(random_genomes[:2], scene, Objective(), replicas=2, seed=7)
    for genome, record in zip(random_genomes[:2], records):
        _check_gain_record(record, "".join(map(str, genome)), scene, ("AND", "XOR"), ["andness", "xorness"], 2, 7)


@pytest.mark.slow  # a tiny NSGA-II run and its confirmation: half a minute or more on 2 cores
def test_the_nsga2_experiments_confirmed_front_is_what_evaluate_gives(tmp_path):
    config = experiment.default_config(population=2, generations=1, runs=1, confirm=2,
                                       scene={"steps": 1000, "record_start": 500})
    experiment.run(tmp_path, config)
    scene = jaxgran.preset("physical", steps=1000, record_start=500)
    front = json.loads((tmp_path / "front.json").read_text())
    assert front
    for p in front:
        _check_gain_record(p["confirmed"], p["genome"], scene, ("AND", "XOR"), ["andness", "xorness"], 2,
                           config["confirm_seed"])


@pytest.mark.slow  # a tiny random search and its confirmation: half a minute or more on 2 cores
def test_the_random_searchs_confirmed_records_are_what_evaluate_gives(tmp_path):
    """Every record of `front.json` and of the marked extremes: the replicas are the search's seed +
    `SEED_OFFSET`; the authors' XOR-ness at w1 is the XOR-ness of the same fresh replicas' first tone."""
    config = random_search.default_config(preset="fast", samples=6, chunk=6, confirm=2)
    summary = random_search.run(tmp_path, config)
    scene, seed = jaxgran.preset("fast"), config["seed"] + confirm.SEED_OFFSET
    points = json.loads((tmp_path / "front.json").read_text()) + list(summary["marked"].values())
    assert points
    for p in points:
        c = p["confirmed"]
        _check_gain_record(c, p["genome"], scene, ("AND", "XOR"), ["andness", "xorness"], 2, seed)
        if c["valid"]:
            alone = jaxgran.evaluate(np.array([int(b) for b in p["genome"]], np.int8), scene, replicas=2,
                                     seed=seed, first_replica=1)
            value, sem = _gateness_by_hand(alone.replica_gains[0, :, 0], "XOR")
            assert c["xorness_w1"] == pytest.approx(value, rel=1e-6) and c["xorness_w1_sem"] == pytest.approx(sem, rel=1e-5)


@pytest.mark.slow  # a tiny AFPO run of the mass model and its confirmation: half a minute or more on 2 cores
@pytest.mark.parametrize("gate", ["AND", "XOR"])
def test_the_evoapps2022_bests_confirmed_records_are_what_evaluate_gives(tmp_path, gate):
    """Each run's final best, confirmed on the preset itself (not the search's shortcut), one gate at the
    preset's one tone."""
    config = evoapps2022.default_config(gate=gate, runs=1, population=3, generations=1, confirm=2)
    summary = evoapps2022.run(tmp_path, config)
    scene, name = evoapps2022.scene(config), gate.lower() + "ness"
    assert len(scene.frequencies) == 1 and len(summary["bests"]) == 1
    for b in summary["bests"]:
        assert set(b["confirmed"]) == {name, f"{name}_sem", "valid", "chaotic", "replicas", "seed"}
        _check_gain_record(b["confirmed"], b["genome"], scene, (gate,), [name], 2, config["confirm_seed"])


@pytest.mark.slow  # a tiny polycomputing run and the authors' five bests confirmed: a minute on 2 cores
def test_the_polycomputing_confirmed_records_are_what_evaluate_gives(tmp_path):
    """Every front member's and every authors' best's confirmed worst NAND error per tone: the replica mean
    of each fresh replica's largest error over the four cases, gains rounded to 2 decimals (the authors'),
    computed here by numpy from `evaluate`'s gains."""
    config = polycomputing.default_config(runs=1, population=2, generations=1, confirm=2,
                                          scene={"steps": 1000, "record_start": 500})
    summary = polycomputing.run(tmp_path, config)
    scene = jaxgran.preset("gecco2023", steps=1000, record_start=500)
    members = json.loads((tmp_path / "front.json").read_text()) + summary["authors"]
    m = Materials(np.array([p["stiffness"] for p in members]), np.array([p["inputs"] for p in members]))
    alone = [jaxgran.evaluate(Materials(m.stiffness[i:i + 1], m.inputs[i:i + 1]), scene, replicas=2,
                              seed=config["confirm_seed"], first_replica=1) for i in range(len(members))]
    nand = np.array([1.0, 1.0, 1.0, 0.0])  # cases 00, 01, 10, 11
    for p, e in zip(members, alone):
        c = p["confirmed"]
        worst = np.abs(np.round(e.replica_gains[0], 2) - nand).max(-1)  # [R, F]
        valid = bool(e.sound[0]) and np.isfinite(worst).all()
        assert c["valid"] == valid and c["replicas"] == 2 and c["seed"] == config["confirm_seed"]
        assert c["chaotic"] == e.chaotic[0].tolist()
        for f, w in enumerate(scene.frequencies):
            expected = worst[:, f].mean() if valid else None
            assert c["worst_error"][f"{w:g}"] == pytest.approx(expected, abs=1e-12)


# ---- adaptive confirmation: FEW replicas where a design needs no more -----------------------------
REGULAR, CHAOTIC = "0" * 30, "100111110001111000011110100000"  # all soft; chaotic at w = 10 (authors' simulator)


@pytest.mark.parametrize("adaptive", [None, "spread", "tangent"])
def test_an_adaptive_confirmation_gives_few_replicas_to_a_regular_design_and_all_to_a_chaotic_one(adaptive):
    """The all-soft sheet is regular in every case and the authors' chaotic design is chaotic at w = 10
    (on 2 replicas and on the tangent, on this short record): adaptive, they get `FEW` = 2 and all 4
    replicas; by default both get 4. Each record is bit for bit what `evaluate(genome, replicas=r,
    seed=S, first_replica=1)` gives for its own `r` (for "spread", replicas 1-2 and 3-4 measured apart
    and pooled), and its gate-nesses those of numpy on `evaluate`'s gains."""
    scene = jaxgran.physical(steps=2000, record_start=1000)
    genomes = np.array([[int(b) for b in g] for g in (REGULAR, CHAOTIC)], np.int8)
    records = confirm.confirm(genomes, scene, Objective(), replicas=4, seed=7, adaptive=adaptive)
    assert [r["replicas"] for r in records] == ([4, 4] if adaptive is None else [2, 4])
    assert not np.any(records[0]["chaotic"]) and records[1]["chaotic"][1][2]
    for genome, record in zip((REGULAR, CHAOTIC), records):
        _check_gain_record(record, genome, scene, ("AND", "XOR"), ["andness", "xorness"], record["replicas"], 7)


class Refused(Objective):
    """An objective that fails if anything is measured: a setting refused before any work never gets here."""

    def sample(self, *args, **kwargs):
        raise AssertionError("measured before the setting was checked")


def test_a_bad_adaptive_setting_is_refused_in_one_line_before_any_work(short):
    genomes = np.zeros((1, 30), np.int8)
    for adaptive, objective in (("replicas", Refused()), (True, Refused()),
                                ("tangent", Refused(("AND", "XOR"), "contrast"))):
        with pytest.raises(ValueError, match=r"^confirm adaptive must be one of \(None, 'spread', 'tangent'\)"):
            confirm.confirm(genomes, short, objective, replicas=4, adaptive=adaptive)
    with pytest.raises(ValueError, match="confirm adaptive must be one of"):
        experiment.default_config(confirm_adaptive="sometimes")
    with pytest.raises(ValueError, match="'tangent' not for measure 'contrast'"):
        experiment.default_config(confirm_adaptive="tangent", measure="contrast")
    assert experiment.default_config()["confirm_adaptive"] is None  # the default: every design all replicas
