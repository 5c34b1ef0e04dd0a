"""The batched evaluation: contact models, batching, devices, float types, bad input, the CLI."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

import jaxgran
from jaxgran import measurement


def test_guarded_contacts_equal_all_pairs(short, random_genomes):
    """The default lattice table with its guard and fallback gives the all-pairs results."""
    guarded = jaxgran.evaluate(random_genomes, short)
    exact = jaxgran.evaluate(random_genomes, short.replace(candidate_shells=None))
    np.testing.assert_allclose(guarded.gains, exact.gains, rtol=1e-10)
    # a strong drive and a coarse guard: runs fall back to all pairs, and still match
    loud = short.replace(amplitude=0.03, guard_interval=500)
    coarse = jaxgran.evaluate(random_genomes[:4], loud)
    assert coarse.exact_fallback.any()
    exact = jaxgran.evaluate(random_genomes[:4], loud.replace(candidate_shells=None))
    np.testing.assert_allclose(coarse.gains, exact.gains, rtol=1e-10)


def test_gecco2022_lattice_bonds_with_list_check_equal_all_pairs(random_genomes):
    """gecco2022: forces over the lattice bonds, runs whose Verlet list took in another pair re-run with
    all pairs; the numbers are the all-pairs emulation's, bit for bit."""
    scene = jaxgran.gecco2022(steps=3000, record_start=1500)
    fast = jaxgran.evaluate(random_genomes, scene)
    exact = jaxgran.evaluate(random_genomes, scene.replace(candidate_shells=None))
    np.testing.assert_array_equal(fast.gains, exact.gains)
    np.testing.assert_array_equal(fast.rebuilds, exact.rebuilds)
    assert fast.exact_fallback.any() and not fast.exact_fallback.all()


def test_batched_equals_one_at_a_time(short, random_genomes):
    batch = jaxgran.evaluate(random_genomes[:3], short)
    for i in range(3):
        one = jaxgran.evaluate(random_genomes[i], short)
        np.testing.assert_allclose(one.gains[0], batch.gains[i], rtol=1e-10)
        np.testing.assert_allclose(one.band_gap.start[0], batch.band_gap.start[i], rtol=1e-10)


def test_float32_runs_and_agrees(short, random_genomes):
    f64 = jaxgran.evaluate(random_genomes[:4], short)
    f32 = jaxgran.evaluate(random_genomes[:4], short.replace(dtype="float32"))
    assert f32.relaxation.converged.all() and f32.valid.all()
    assert f32.gains.dtype == np.float32 or f32.relaxation.position.dtype == np.float32
    rel = np.abs(f32.gains - f64.gains) / f64.gains
    assert np.median(rel) < 1e-3, np.median(rel)


def test_gates_as_data():
    g = np.array([[1.0, 1.0, 2.0]])  # G01, G10, G11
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
    (dict(k_stiff=1e5), "dt"),
    (dict(dt=0.05), "dt"),
    (dict(frequencies=(0.0, 10.0)), "frequencies"),
    (dict(frequencies=(7.0, 5000.0)), "frequencies"),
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


def run_cli(*args, devices=None):
    env = dict(os.environ)
    if devices is not None:
        env["XLA_FLAGS"] = f"--xla_force_host_platform_device_count={devices}"
    return subprocess.run([sys.executable, "-m", "jaxgran", *args], capture_output=True, text=True,
                          env=env, timeout=600)


SHORT = ["--set", "steps=3000", "--set", "record_start=1500"]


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
