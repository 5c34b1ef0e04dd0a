"""The batched evaluation: contact models, batching, devices, float types, bad input, the CLI.

Provenance of the constants: rtol 1e-10 (bit equality in gecco2022) where two paths must do the same
float64 arithmetic (lattice table vs all pairs: the pairs left out contribute exact zeros; a batch vs
one genome: the same program per item), so only rounding of reordered sums remains; the float32
bounds are measured discrepancies with a margin (in the test); the bad Scene values are each just past
a documented limit (`jaxgran.scene._validate`); the genomes are `conftest.random_genomes`.
"""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

import jaxgran
from jaxgran import evaluation, materials, measurement, multifunction


@pytest.mark.slow
def test_guarded_contacts_equal_all_pairs(short, random_genomes):
    """The default lattice table with its guard and fallback gives the all-pairs results."""
    guarded = jaxgran.evaluate(random_genomes, short, replicas=1)
    exact = jaxgran.evaluate(random_genomes, short.replace(candidate_shells=None), replicas=1)
    np.testing.assert_allclose(guarded.gains, exact.gains, rtol=1e-10)
    # a strong drive (3x the paper's amplitude: contacts open) and a coarse guard (one proof every 500
    # steps instead of 10, so the bound on the moves is loose): runs fall back to all pairs, and still match
    loud = short.replace(amplitude=0.03, guard_interval=500)
    coarse = jaxgran.evaluate(random_genomes[:4], loud, replicas=1)
    assert coarse.retried.any()
    exact = jaxgran.evaluate(random_genomes[:4], loud.replace(candidate_shells=None), replicas=1)
    np.testing.assert_allclose(coarse.gains, exact.gains, rtol=1e-10)


@pytest.mark.slow
def test_gecco2022_lattice_bonds_with_list_check_equal_all_pairs(random_genomes):
    """gecco2022: forces over the lattice bonds, runs whose Verlet list took in another pair re-run with
    all pairs; the numbers are the all-pairs emulation's, bit for bit."""
    scene = jaxgran.gecco2022(steps=3000, record_start=1500)
    fast = jaxgran.evaluate(random_genomes, scene)
    exact = jaxgran.evaluate(random_genomes, scene.replace(candidate_shells=None))
    np.testing.assert_array_equal(fast.gains, exact.gains)
    np.testing.assert_array_equal(fast.rebuilds, exact.rebuilds)
    assert fast.retried.any() and not fast.retried.all()


@pytest.mark.slow  # 13 and 15 s on 2 cores
@pytest.mark.parametrize("model", ["physical", "gecco2022"])
def test_wide_vectors_give_the_same_bits(short, random_genomes, monkeypatch, model):
    """The driven runs compiled at 512-bit vectors (`DRIVE_COMPILER_OPTIONS`) give XLA's default
    program's numbers bit for bit: the program is elementwise over its batch axis. Twice the paper's
    drive, so that most materials have runs re-run over wider tables. (On a machine without AVX-512 the
    two programs are the same.)"""
    scene = short if model == "physical" else jaxgran.gecco2022(steps=short.steps, record_start=short.record_start)
    scene = scene.replace(amplitude=2 * scene.amplitude)
    wide = jaxgran.evaluate(random_genomes[:6], scene, replicas=2)
    monkeypatch.setattr(evaluation, "_drive_batch", evaluation.drive_program({}))
    narrow = jaxgran.evaluate(random_genomes[:6], scene, replicas=2)
    np.testing.assert_array_equal(wide.replica_gains, narrow.replica_gains)
    np.testing.assert_array_equal(wide.retried, narrow.retried)
    assert wide.retried.sum() >= 3


def test_batched_equals_one_at_a_time(short, random_genomes):
    batch = jaxgran.evaluate(random_genomes[:3], short, replicas=1)
    for i in range(3):
        one = jaxgran.evaluate(random_genomes[i], short, replicas=1)
        np.testing.assert_allclose(one.gains[0], batch.gains[i], rtol=1e-10)
        np.testing.assert_allclose(one.band_gap.start[0], batch.band_gap.start[i], rtol=1e-10)


@pytest.mark.slow  # evaluations in both float types: half a minute or more on 2 cores
def test_float32_agrees_with_float64_on_regular_cases(short, random_genomes):
    """float32 against float64 at amplitude 1e-4, where every case is linear and regular (no chaos to
    amplify rounding). Two error sources, measured apart on these genomes:

    - the driven run: float32 from the float64 relaxed state gives the float64 gains to 8.5e-6 relative
      (max; bound 1e-4);
    - the relaxed state: float32 FIRE stops at its tolerance 5.4e-3 (L1 force), measured 1.1e-5 from
      the float64 minimum (bound 3e-5, 3e-4 D); the linear response of that nearby state is off by up to
      1.0 % (median 0.13 %; bounds 3 % and 0.4 %). The spectrum: 8.8e-5 relative (bound 3e-4).
    """
    scene = short.replace(amplitude=1e-4)
    single = short.replace(dtype="float32", amplitude=1e-4)
    genomes = random_genomes[:4]
    f64 = jaxgran.evaluate(genomes, scene, replicas=1)
    f32 = jaxgran.evaluate(genomes, single, replicas=1)
    assert f32.relaxation.converged.all() and f32.valid.all()
    assert f32.relaxation.position.dtype == np.float32 and f64.relaxation.position.dtype == np.float64

    plan = measurement.drive_plan(single)
    runs = evaluation.drive(materials.validate(genomes, single), f64.relaxation.position, plan, single)
    assert runs.finite.all()
    outputs = np.asarray(measurement.interpolate(runs.bins, plan.fraction, single.window))  # [G, T, 1]
    run_only = measurement.gains(outputs.reshape(len(genomes), len(single.frequencies), 3), single)
    np.testing.assert_allclose(run_only, f64.gains, rtol=1e-4)

    np.testing.assert_allclose(f32.relaxation.position, f64.relaxation.position, atol=3e-5, rtol=0)
    rel = np.abs(f32.gains / f64.gains - 1)
    assert rel.max() < 3e-2 and np.median(rel) < 4e-3, rel
    np.testing.assert_allclose(f32.eigenfrequencies[:, 1:], f64.eigenfrequencies[:, 1:], rtol=3e-4)


def test_gates_as_data():
    g = np.array([[1.0, 1.0, 2.0]])  # G01, G10, G11: AND-ness 2/((1+1)/2) = 2, XOR-ness 1/2 by hand
    np.testing.assert_allclose(measurement.andness(g), 2.0)
    np.testing.assert_allclose(measurement.xorness(g), 0.5)
    np.testing.assert_allclose(measurement.gateness(g, "XNOR"), measurement.andness(g))
    np.testing.assert_allclose(measurement.gateness(g, {"00": 0, "01": 1, "10": 0, "11": 1}), 1.5)
    with pytest.raises(ValueError, match="same bit"):
        measurement.gateness(g, "OR")
    with pytest.raises(ValueError, match="gate must be one of"):
        measurement.gateness(g, "MAYBE")


@pytest.mark.parametrize("changes, field", [
    (dict(k_stiff=float("nan")), "k_stiff"),
    (dict(k_soft=-1.0), "k_soft"),
    (dict(mass=0.0), "mass"),
    (dict(amplitude=float("inf")), "amplitude"),
    (dict(k_stiff=1e5), "dt"),  # the default D/40 is past 2/omega_max for k = 1e5
    (dict(dt=0.05), "dt"),  # limit 2/omega_max = 0.0178 at the default k_stiff 10
    (dict(frequencies=(0.0, 10.0)), "frequencies"),  # below one DFT bin (0.476)
    (dict(frequencies=(7.0, 5000.0)), "frequencies"),  # past the Nyquist limit (~1190)
    (dict(steps=100, record_start=5000), "record_start"),
    (dict(contact_model="magic"), "contact_model"),
    (dict(dtype="float16"), "dtype"),
    (dict(no_such_field=1), "no_such_field"),
])
def test_scene_validation(changes, field):
    with pytest.raises(ValueError, match=field):
        jaxgran.physical(**changes)


@pytest.mark.parametrize("genomes, match", [
    ("0" * 29, "30 characters"),
    ("0" * 29 + "2", "'0' or '1'"),
    (np.zeros((2, 31)), r"shape \[G, 30\]"),
    (np.full((1, 30), 2), "bits 0"),
])
def test_genome_validation(genomes, match):
    with pytest.raises(ValueError, match=match):
        jaxgran.evaluate(genomes)


@pytest.mark.parametrize("seed", [-1, 1.5, True])
def test_a_bad_seed_is_refused_before_the_relaxation(monkeypatch, seed):
    """A negative seed was refused by numpy's SeedSequence only after FIRE had relaxed every material."""
    monkeypatch.setattr(evaluation, "relax", lambda *a, **k: pytest.fail("relaxed before refusing the seed"))
    with pytest.raises(ValueError, match=r"^seed must be an integer >= 0, got "):
        jaxgran.evaluate("0" * 30, seed=seed)
    with pytest.raises(ValueError, match=r"^seed must be an integer >= 0"):
        evaluation.replica_settings(jaxgran.physical(), seed=seed)
    with pytest.raises(ValueError, match=r"^seed must be an integer >= 0"):  # the superposed drive too
        multifunction.respond("0" * 30, jaxgran.physical(), seed=seed)


def run_cli(*args, devices=None):
    env = dict(os.environ)
    if devices is not None:
        env["XLA_FLAGS"] = f"--xla_force_host_platform_device_count={devices}"
    return subprocess.run([sys.executable, "-m", "jaxgran", *args], capture_output=True, text=True,
                          env=env, timeout=600)


SHORT = ["--set", "steps=3000", "--set", "record_start=1500"]


@pytest.mark.slow
def test_cli_json_and_devices(random_genomes):
    genomes = ["".join(map(str, g)) for g in random_genomes[:3]]
    one = run_cli("evaluate", *genomes, "--json", *SHORT, devices=1)
    two = run_cli("evaluate", *genomes, "--json", *SHORT, devices=2)
    assert one.returncode == 0 and two.returncode == 0, one.stderr + two.stderr
    a, b = json.loads(one.stdout), json.loads(two.stdout)
    assert [r["genome"] for r in a] == genomes
    assert set(a[0]) >= {"genome", "andness", "xorness", "gains", "band_gap", "relaxation"}
    assert set(a[0]["gains"]) == {"7", "10"} and set(a[0]["gains"]["7"]) == {"11", "10", "01"}
    assert {"replicas", "gains_std", "chaotic", "andness_sem", "xorness_sem"} <= set(a[0])
    assert a[0]["replicas"] == 4 and set(a[0]["chaotic"]["10"]) == {"11", "10", "01"}
    assert a == b  # the same program on every device: 1 device = 2 devices, bit for bit
    table = run_cli("evaluate", genomes[0], *SHORT)
    assert table.returncode == 0 and genomes[0] in table.stdout


@pytest.mark.slow
@pytest.mark.parametrize("args", [
    ["evaluate", "0101"],
    ["evaluate", "0" * 30, "--preset", "nope"],
    ["evaluate", "0" * 30, "--set", "k_stiff=1e5"],
    ["evaluate", "0" * 30, "--set", "bogus=1"],
    ["evaluate", "0" * 30, "--set", "steps=many"],
    ["evaluate", "0" * 30, "--dtype", "float16"],
])
def test_cli_bad_input(args):
    out = run_cli(*args)
    assert out.returncode == 2 and out.stdout == ""
    assert len(out.stderr.strip().splitlines()) == 1 and "Traceback" not in out.stderr
