"""Replicas: the unperturbed replica is the single trajectory, jitter is seeded by the genome, chaos flags
are right on known cases, means do not depend on the jitter, and numbers do not depend on the batch or the
number of devices."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

import jaxgran
from jaxgran import materials, measurement

# Measured on the authors' simulator (github AtoosaParsa/gecco-2022 at 342037e, folder AND-XOR), float64,
# relaxed positions nudged by 1e-13 D: G11 and G01 at w = 10 of this genome move by percent, G10 by 1e-13.
CHAOTIC_GENOME = "100111110001111000011110100000"


def test_replica_zero_is_the_single_trajectory(short, random_genomes):
    one = jaxgran.evaluate(random_genomes[:3], short, replicas=1)
    many = jaxgran.evaluate(random_genomes[:3], short, replicas=5)
    np.testing.assert_array_equal(many.replica_gains[:, 0], one.replica_gains[:, 0])
    np.testing.assert_array_equal(one.gains, one.replica_gains[:, 0])
    assert one.chaotic is None and np.isnan(one.gains_std).all() and np.isnan(one.andness_sem).all()
    assert many.replicas == 5 and many.replica_gains.shape == (3, 5, 2, 3)
    assert (many.replica_gains[:, 1:] != many.replica_gains[:, :1]).any()  # the others did move
    np.testing.assert_allclose(many.gains, many.replica_gains.mean(1), rtol=1e-14)


def test_jitter_is_seeded_by_genome_and_replica(random_genomes):
    scene = jaxgran.physical()
    m = materials.validate(random_genomes[:4], scene)
    reversed_m = materials.validate(random_genomes[:4][::-1], scene)
    a = measurement.jitter(m, scene, 3, 1e-10, seed=0)
    b = measurement.jitter(reversed_m, scene, 3, 1e-10, seed=0)[::-1]  # other positions in the batch
    np.testing.assert_array_equal(a, b)
    assert (a[:, 0] == 0).all() and (a[:, :, list(scene.input_disks)] == 0).all()
    assert not np.array_equal(a, measurement.jitter(m, scene, 3, 1e-10, seed=1))
    free = np.delete(a[:, 1:], list(scene.input_disks), axis=2)
    np.testing.assert_allclose(free.std(), 1e-10 * scene.diameter, rtol=0.1)


def test_chaos_flags_on_known_cases():
    """The all-soft sheet is regular in every case; the two-input case at w = 10 of `CHAOTIC_GENOME` is
    chaotic, and its single-input case 10 there is regular (as in the authors' simulator)."""
    e = jaxgran.evaluate(["0" * 30, CHAOTIC_GENOME], jaxgran.physical(), replicas=6)
    cases = {c: i for i, c in enumerate(measurement.DRIVEN)}
    assert not e.chaotic[0].any()
    assert e.chaotic[1, 1, cases["11"]] and not e.chaotic[1, 1, cases["10"]]
    spread = e.gains_std / e.gains
    assert spread[1, 1, cases["11"]] > 1e-3 and spread[1, 1, cases["10"]] < 1e-9


@pytest.mark.slow
def test_mean_does_not_depend_on_the_jitter():
    """On chaotic cases, the means at the default jitter (1e-10 D) and at 1e-9 D agree within 4 combined
    standard errors. (At 1e-12 D they need not: docs/chaos.md measures that the replicas of weakly chaotic
    cases have not yet spread over their distribution by the time recording starts.)"""
    genomes = [CHAOTIC_GENOME, "111001000010101011101001111111"]
    small = jaxgran.evaluate(genomes, jaxgran.physical(), replicas=16, jitter=1e-10, seed=1)
    large = jaxgran.evaluate(genomes, jaxgran.physical(), replicas=16, jitter=1e-9, seed=2)
    both = small.chaotic & large.chaotic
    assert both.sum() >= 3
    sem = lambda e: e.gains_std / np.sqrt(e.replicas)
    z = np.abs(small.gains - large.gains) / np.hypot(sem(small), sem(large))
    assert (z[both] < 4).all(), z[both]
    z_and = np.abs(small.andness - large.andness) / np.hypot(small.andness_sem, large.andness_sem)
    z_xor = np.abs(small.xorness - large.xorness) / np.hypot(small.xorness_sem, large.xorness_sem)
    assert (z_and < 4).all() and (z_xor < 4).all(), (z_and, z_xor)


def test_gateness_sem_against_the_replica_bootstrap():
    """The delta-method standard error of a gate-ness equals the bootstrap over replicas (independent
    method) on synthetic correlated replicas, to the bootstrap's own accuracy."""
    rng = np.random.default_rng(3)
    base = np.array([0.3, 0.5, 0.9])
    mix = np.array([[1.0, 0.3, 0.0], [0.0, 1.0, 0.5], [0.2, 0.0, 1.0]])
    reps = base * (1 + 0.02 * rng.normal(size=(64, 3)) @ mix)
    for gate in ("AND", "XOR", "A_NOT_B"):
        boot = [measurement.gateness(reps[rng.integers(0, 64, 64)].mean(0), gate) for _ in range(4000)]
        np.testing.assert_allclose(measurement.gateness_sem(reps, gate), np.std(boot), rtol=0.1)


def test_replica_settings_refuse_bad_values(short):
    for bad in (0, -1, 2.5, True):
        with pytest.raises(ValueError, match="replicas must be an integer >= 1"):
            jaxgran.evaluate("0" * 30, short, replicas=bad)
    for bad in (0.0, -1e-10, float("nan"), 1.0):
        with pytest.raises(ValueError, match=r"jitter must be a number in \(0, 1e-3\]"):
            jaxgran.evaluate("0" * 30, short, jitter=bad)


_INVARIANCE = """
import json, sys
import jaxgran
jaxgran.configure()
import numpy as np
*sizes, batch = json.loads(sys.argv[1])
scene = jaxgran.physical(steps=1000, record_start=500)
genomes = np.random.default_rng(11).integers(0, 2, (batch, 30))
whole = jaxgran.evaluate(genomes, scene, replicas=2)
for size in sizes:
    part = jaxgran.evaluate(genomes[:size], scene, replicas=2)
    for name in ("replica_gains", "eigenfrequencies"):
        assert np.array_equal(getattr(part, name), getattr(whole, name)[:size]), (size, name)
    assert np.array_equal(part.relaxation.position, whole.relaxation.position[:size]), size
print(json.dumps({"gains": whole.replica_gains.tolist(), "fallback": whole.retried.tolist(),
                  "chaotic": whole.chaotic.tolist()}))
"""


def invariance(devices, sizes):
    """Each device count's numbers of the last batch in `sizes`, checked against every smaller one."""
    results = {}
    for n in devices:
        env = dict(os.environ, JAXGRAN_CPU_DEVICES=str(n))
        env.pop("XLA_FLAGS", None)
        done = subprocess.run([sys.executable, "-c", _INVARIANCE, json.dumps(sizes)], capture_output=True, text=True,
                              env=env, timeout=900)
        assert done.returncode == 0, done.stderr[-3000:]
        results[n] = json.loads(done.stdout.strip().splitlines()[-1])
    return results


@pytest.mark.slow  # two subprocesses that compile: half a minute or more on 2 cores
def test_alone_and_in_a_batch_on_one_and_three_devices():
    """The fast subset's check: alone and in a batch of 5, on 1 and 3 devices."""
    results = invariance((1, 3), [1, 5])
    assert results[1] == results[3]


@pytest.mark.slow
def test_alone_and_in_any_batch_on_one_two_and_three_devices():
    """A genome's numbers are bit-identical alone and in batches of 7, 37 and 250, on 1, 2 and 3 devices,
    and across those device counts (every device runs the same program on the same shape)."""
    results = invariance((1, 2, 3), [1, 7, 37, 250])
    assert results[1] == results[2] == results[3]
