"""The GECCO 2023 model: continuous stiffness, evolved ports, a source disk, against the authors' simulator.

The reference values (jaxgran/data/gecco2023_bests.json) come from running the authors' own code on
their five final bests and two uniform sheets (provenance in the file); nothing here derives them.
"""

import json
import subprocess
import sys

import numpy as np
import pytest

import jaxgran
from jaxgran import materials, measurement, multifunction, physics
from jaxgran.search.runs import polycomputing

FIXTURE = polycomputing.AUTHORS_BESTS
REFERENCE = json.loads(FIXTURE.read_text())
CASES = ("00", "01", "10", "11")


def _reference_materials():
    entries = list(REFERENCE["seeds"].values()) + list(REFERENCE["uniform"].values())
    m = materials.Materials(np.array([e["stiffness"] for e in entries]), np.array([e["inputs"] for e in entries]))
    gains = np.array([[[e["gains"][w][c] for c in CASES] for w in ("10", "20")] for e in entries])
    return m, gains


@pytest.fixture(scope="module")
def evaluated():
    m, gains = _reference_materials()
    return jaxgran.evaluate(m, jaxgran.gecco2023(), replicas=3), gains


def test_gains_match_the_authors_simulator(evaluated):
    """Their 5 final bests and the all-1 and all-10 sheets: every gain, 4 cases x 2 frequencies, to 1e-6
    (measured: 1.1e-13 at worst). All are regular at amplitude 1e-3 (their replicas agree), so the
    unperturbed run is compared to the last digits."""
    e, reference = evaluated
    assert e.valid.all() and not e.chaotic.any()
    np.testing.assert_allclose(e.replica_gains[:, 0], reference, atol=1e-6, rtol=0)
    assert np.abs(e.replica_gains[:, 0] - reference).max() < 1e-11


def test_their_recorded_fitness_is_reproduced(evaluated):
    """The fitness their AFPO recorded for each final best, [-worst error at w=10, at w=20] (gains rounded
    to 2 decimals), comes out exactly, as the polycomputing objective of the unperturbed run."""
    e, _ = evaluated
    recorded = np.array([s["fitnesses"] for s in REFERENCE["seeds"].values()])
    f = polycomputing.objective(jaxgran.gecco2023()).score(e.replica_gains[:5, :1], e.sound[:5])[0]
    np.testing.assert_array_equal(f, recorded)


def test_fire_matches_their_relaxed_state(evaluated):
    """Seed 1's best: FIRE takes their number of steps and ends where theirs does (to 1e-12)."""
    e, _ = evaluated
    fire = REFERENCE["seeds"]["1"]["fire"]
    assert int(e.relaxation.steps[0]) == fire["steps"]
    np.testing.assert_allclose(e.relaxation.position[0], np.stack([fire["x"], fire["y"]], 1), atol=1e-12, rtol=0)


def test_the_authors_pair_rule():
    """k for equal disks, in series otherwise (a factor-2 jump between 5 and 5.1); harmonic: twice the
    series, continuous; the table: bilinear in the fractions; walls: each disk's own k."""
    scene = jaxgran.gecco2023()
    k = np.array([5.0, 5.0, 5.1, 1.0])
    s = (k - 1) / 9
    pair = np.asarray(physics.stiffness(s, scene).pair)
    np.testing.assert_allclose(pair[0, 1], 5.0, rtol=1e-15)
    np.testing.assert_allclose(pair[0, 2], 5 * 5.1 / 10.1, rtol=1e-15)
    np.testing.assert_allclose(pair[3, 3], 1.0, rtol=1e-15)
    harmonic = np.asarray(physics.stiffness(s, scene.replace(pair_rule="harmonic")).pair)
    np.testing.assert_allclose(harmonic[0, 2], 2 * 5 * 5.1 / 10.1, rtol=1e-15)
    np.testing.assert_allclose(harmonic[0, 1], 5.0, rtol=1e-15)
    np.testing.assert_allclose(np.asarray(physics.stiffness(s, scene).wall), k, rtol=1e-15)


def test_a_binary_genome_is_the_special_case_bit_for_bit(random_genomes, short):
    """Binary stiffnesses as `Materials` at the scene's ports, under the table rule or the authors' (which
    agree at binary disks), give the genomes' numbers bit for bit."""
    bits = random_genomes[:3]
    direct = jaxgran.evaluate(bits, short, replicas=2)
    m = materials.Materials(np.where(bits == 1, short.k_stiff, short.k_soft), np.tile(short.input_disks, (3, 1)))
    for scene in (short, short.replace(pair_rule="authors")):
        again = jaxgran.evaluate(m, scene, replicas=2)
        np.testing.assert_array_equal(again.replica_gains, direct.replica_gains)
        np.testing.assert_array_equal(again.genomes, direct.genomes)


def test_evolved_ports_and_source_drive_the_named_disks():
    """The same material with its ports swapped swaps cases 01 and 10 (a drives the first port), and
    case 00, driven by the source alone, is measured (not 0)."""
    scene = jaxgran.gecco2023(steps=3000, record_start=1500)
    k = np.array(REFERENCE["seeds"]["2"]["stiffness"])
    a, b = REFERENCE["seeds"]["2"]["inputs"]
    e = jaxgran.evaluate(materials.Materials(np.stack([k, k]), np.array([[a, b], [b, a]])), scene, replicas=1)
    g = e.replica_gains[:, 0]
    np.testing.assert_allclose(g[0, :, [0, 3]], g[1, :, [0, 3]], rtol=1e-12)
    np.testing.assert_allclose(g[0, :, 1], g[1, :, 2], rtol=1e-12)
    assert (g[:, :, 0] > 0.01).all()
    response = multifunction.respond(materials.Materials(k[None], np.array([[a, b]])), scene, drive="sequential",
                                     replicas=1)
    inputs = np.array([measurement.input_magnitude(scene, w) for w in scene.frequencies])
    drivers = np.array([1, 2, 2, 3])  # the source, plus the inputs on
    np.testing.assert_allclose(response.outputs[0] / (inputs[:, None] * drivers), g[0], rtol=1e-12)


@pytest.mark.slow  # two evaluations of their scene: half a minute or more on 2 cores
def test_drive_axis_y_reads_y():
    """Along y the inputs move in y and the output is read in y: a different measurement, still finite."""
    scene = jaxgran.gecco2023(steps=2000, record_start=1000)
    m = materials.Materials(np.full((1, 30), 4.0), np.array([[11, 26]]))
    x, y = (jaxgran.evaluate(m, scene.replace(drive_axis=axis), replicas=1) for axis in ("x", "y"))
    assert x.valid.all() and y.valid.all()
    assert not np.allclose(x.gains, y.gains, rtol=1e-3)


@pytest.mark.parametrize("stiffness, inputs, message", [
    (np.full(29, 5.0), None, "shape"),
    (np.full(30, 0.5), None, r"\[k_soft, k_stiff\] = \[1, 10\]"),
    (np.full(30, np.nan), None, "finite"),
    (np.full(30, 5.0), (3, 4), "nor a source"),
    (np.full(30, 5.0), (27, 4), "output"),
    (np.full(30, 5.0), (4, 4), "distinct"),
    (np.full(30, 5.0), (4, 30), r"\[0, 29\]"),
])
def test_bad_materials_are_refused_by_name(stiffness, inputs, message):
    with pytest.raises(ValueError, match=message):
        materials.validate(materials.Materials(stiffness, inputs), jaxgran.gecco2023())


@pytest.mark.parametrize("changes, message", [
    (dict(pair_rule="geometric"), "pair_rule"), (dict(drive_axis="z"), "drive_axis"),
    (dict(gain_reference="output"), "gain_reference"), (dict(tone_amplitudes=(1e-3,)), "one amplitude per frequency"),
    (dict(tone_amplitudes=(1e-3, -1.0)), "tone_amplitudes"), (dict(source_disks=(27,)), "source_disks"),
    (dict(k_mixed=2.0), "k_mixed applies to pair_rule='table'"),
    (dict(gain_reference="inputs"), "gain_reference must be 'driven' with source_disks"),
])
def test_bad_scene_fields_are_refused_by_name(changes, message):
    with pytest.raises(ValueError, match=message):
        jaxgran.gecco2023(**changes)


def test_tone_amplitudes_scale_each_tone_and_refuse_a_superposed_drive():
    """Halving one tone's amplitude halves its input spectrum and leaves the other; the gains are referred
    to it. A superposed drive has one amplitude and refuses two."""
    scene = jaxgran.gecco2023(tone_amplitudes=(1e-3, 5e-4))
    plan = measurement.drive_plan(scene)
    np.testing.assert_array_equal(plan.amplitudes[:4], [[0, 0, 1e-3], [0, 1e-3, 1e-3], [1e-3, 0, 1e-3], [1e-3] * 3])
    np.testing.assert_array_equal(plan.amplitudes[4:], plan.amplitudes[:4] / 2)
    with pytest.raises(ValueError, match="one amplitude for all tones"):
        measurement.drive_plan(scene, "superposed")
    # a contrast search drives its tones superposed: refused when the search is set up, before any run
    from jaxgran.search.runs import experiment
    with pytest.raises(ValueError, match="one amplitude for all tones"):
        experiment.default_config(preset="gecco2023", functions=["AND", "XOR"], measure="contrast",
                                  scene={"tone_amplitudes": [1e-3, 5e-4]})


def test_gate_errors_worked_example():
    """NAND on gains (0.994, 1.006, 0.5, 0.333): rounded 0.99, 1.01, 0.5, 0.33; errors 0.01, 0.01, 0.5, 0.33."""
    errors = measurement.gate_errors(np.array([0.994, 1.006, 0.5, 0.333]), "NAND")
    np.testing.assert_allclose(errors.mean, (0.01 + 0.01 + 0.5 + 0.33) / 4, rtol=1e-12)
    np.testing.assert_allclose(errors.worst, 0.5, rtol=1e-12)


@pytest.mark.slow  # command-line subprocesses: half a minute or more on 2 cores
def test_command_line_gives_gains_and_errors_with_sems():
    seed = REFERENCE["seeds"]["1"]
    cmd = [sys.executable, "-m", "jaxgran", "evaluate", "--preset", "gecco2023",
           "--stiffness", ",".join(map(str, seed["stiffness"])), "--inputs", ",".join(map(str, seed["inputs"])),
           "--replicas", "2", "--json", "--set", "steps=2000", "--set", "record_start=1000"]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True)
    (record,) = json.loads(out.stdout)
    assert record["stiffness"] == seed["stiffness"] and record["inputs"] == seed["inputs"]
    assert set(record["gains"]["10"]) == set(CASES) and record["gate"] == "NAND"
    for name in ("mean_error", "worst_error", "mean_error_sem", "worst_error_sem"):
        assert set(record[name]) == {"10", "20"} and all(np.isfinite(v) for v in record[name].values())
    bad = subprocess.run([a if a != ",".join(map(str, seed["inputs"])) else "3,4" for a in cmd],
                         capture_output=True, text=True)
    assert bad.returncode == 2 and "source" in bad.stderr and not bad.stdout


def test_authors_bests_read_back_in_seed_order():
    """The loader gives the file's five bests in seed order 1..5 (as numbers, not strings), each one's
    stiffness, ports and recorded fitness, and the file's provenance."""
    m, recorded, provenance = polycomputing.authors_bests(FIXTURE)
    seeds = [REFERENCE["seeds"][str(s)] for s in range(1, 6)]
    np.testing.assert_array_equal(m.stiffness, [s["stiffness"] for s in seeds])
    np.testing.assert_array_equal(m.inputs, [s["inputs"] for s in seeds])
    np.testing.assert_array_equal(recorded, [s["fitnesses"] for s in seeds])
    assert provenance == REFERENCE["provenance"] and provenance["commit"].startswith("42c9840")


@pytest.mark.slow  # a gradient and four finite differences: half a minute or more on 2 cores
def test_error_objective_gradient_matches_finite_differences():
    """The smooth pair rule's minus mean NAND error at each tone: its value is `evaluate`'s (unrounded),
    and its gradient in the stiffness fractions matches central differences (float64, step 1e-5) along
    two random directions."""
    from jaxgran.search.algorithms import gradient

    scene = jaxgran.gecco2023(pair_rule="harmonic", input_disks=(11, 26), steps=1200, record_start=600)
    s = np.random.default_rng(3).uniform(0.2, 0.8, (1, 30))
    m = materials.Materials(1 + 9 * s, np.array([[11, 26]]))
    e = jaxgran.evaluate(m, scene, replicas=1)
    expected = -measurement.gate_errors(e.replica_gains[:, 0], "NAND", None).mean
    grad_fn = gradient.scalarised_grad_fn(scene, ("NAND", "NAND"), measure="error", remat=None)
    weights = np.array([[0.5, 0.5]])
    out, grad = grad_fn(s, weights)
    np.testing.assert_allclose(np.asarray(out.value), expected, rtol=1e-9)
    f = lambda x: float(np.sum(weights * np.asarray(gradient.objectives(x, scene, ("NAND", "NAND"), measure="error").value)))
    for direction in np.random.default_rng(4).normal(size=(2, 1, 30)):
        h = 1e-5
        fd = (f(s + h * direction) - f(s - h * direction)) / (2 * h)
        np.testing.assert_allclose(float(np.sum(np.asarray(grad) * direction)), fd, rtol=1e-5)


def test_gate_error_objective_worked_by_hand():
    """Minus the replica mean of each run's worst NAND error, gains (00, 01, 10, 11) rounded to 2 decimals.
    Two replicas at w=10: (0.994, 1.006, 0.5, 0.333) -> errors 0.01, 0.01, 0.5, 0.33, worst 0.5; and
    (1.2, 0.96, 0.9, 0.004) -> 0.2, 0.04, 0.1, 0.0, worst 0.2: objective -(0.5 + 0.2)/2 = -0.35, its
    standard error |0.5 - 0.2| / 2 = 0.15. At w=20 both replicas (1, 1, 1, 0): 0, a perfect NAND (an
    error may be 0), standard error 0. AND-ness and XOR-ness play no part (gains that make them 0 or
    negative): a sound material is scored, an unsound one is -inf."""
    values = np.array([[[[0.994, 1.006, 0.5, 0.333], [1, 1, 1, 0]], [[1.2, 0.96, 0.9, 0.004], [1, 1, 1, 0]]]])
    goal = polycomputing.objective(jaxgran.gecco2023())
    f, sem = goal.score(values, np.array([True]))
    np.testing.assert_allclose(f, [[-0.35, 0.0]], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(sem, [[0.15, 0.0]], rtol=1e-12, atol=1e-15)
    assert np.isneginf(goal.score(values, np.array([False]))[0]).all()


@pytest.mark.parametrize("changes, message", [
    (dict(gate="XOR3"), "gate 'XOR3' has 3 inputs, the scene 2"),
    (dict(scene={"k_soft": 2.0}), r"the authors' bests .*\[k_soft, k_stiff\] = \[2, 10\]"),
    (dict(scene={"k_stiff": 9.0}), r"the authors' bests .*\[k_soft, k_stiff\] = \[1, 9\]"),
    (dict(scene={"output_disk": 11}), "the authors' bests .*output"),
    (dict(scene={"source_disks": (24,)}), "the authors' bests .*source"),
])
def test_polycomputing_refuses_before_its_folder_is_made(tmp_path, changes, message):
    """A gate of other arity than the scene's inputs, and a scene on which the authors' bests, confirmed
    at the end, cannot be measured, are refused when the settings are checked: no run folder is made."""
    with pytest.raises(ValueError, match=message):
        polycomputing.default_config(**changes)
    config = {**polycomputing.default_config(runs=1, population=2, generations=1, confirm=2), **changes}
    with pytest.raises(ValueError, match=message):
        polycomputing.run(tmp_path / "run", config)
    assert not (tmp_path / "run").exists()


@pytest.mark.slow  # a command-line subprocess: half a minute on 2 cores
def test_polycomputing_command_refuses_an_other_arity_in_one_line(tmp_path):
    out = tmp_path / "run"
    done = subprocess.run([sys.executable, "experiments/companions/run_polycomputing.py", "--gate", "MAJ3", "--runs", "1",
                           "--population", "2", "--generations", "1", "--out", str(out)],
                          capture_output=True, text=True, cwd=polycomputing.AUTHORS_BESTS.parents[2], timeout=300)
    assert done.returncode == 2 and not done.stdout and not out.exists()
    assert done.stderr.strip().splitlines() == ["error: gate 'MAJ3' has 3 inputs, the scene 2 (Scene.input_disks "
                                                "(2, 4))"]
