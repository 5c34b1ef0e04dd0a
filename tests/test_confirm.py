"""Confirmation and survival under noise: a confirmed record is what `evaluate` gives on fresh replicas,
an invalid design counts for nothing without dropping its run, a lucky single draw cannot evict a
well-measured front member under the guarded selection, and the lower confidence bound is the stated
one."""

import importlib

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxgran
from jaxgran.search import confirm
from jaxgran.search.algorithms import nsga2
from jaxgran.search.runs import experiment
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
