"""Multi-frequency drive, the half-adder report, and contrast objectives.

Provenance of the constants: rtol 1e-12 where the same numbers go through another code path (float64
rounding of a few operations); rtol 1e-9 where a spectrum is read by `np.fft` instead of the run's own
two-bin DFT (sums of 1500 terms in another order); the superposition thresholds are measured (in the
test); the contrast data are hand-made with their answers worked out by hand.
"""

import json
import subprocess
import sys

import numpy as np
import pytest

import jaxgran
from jaxgran import measurement, multifunction
from jaxgran.search.objectives import Objective


def test_sequential_outputs_are_the_gains_runs(short, random_genomes):
    """One tone at a time is the paper's protocol: its outputs are the gains times the input spectrum."""
    genomes = random_genomes[:4]
    response = multifunction.respond(genomes, short, drive="sequential")
    gains = jaxgran.evaluate(genomes, short).gains  # cases 01, 10, 11; the same replicas
    inputs = np.array([measurement.input_magnitude(short, w) for w in short.frequencies])
    expected = gains * inputs[None, :, None] * np.array([1, 1, 2])
    np.testing.assert_allclose(response.outputs[..., 1:], expected, rtol=1e-12)
    assert (response.outputs[..., 0] == 0).all() and response.valid.all()


@pytest.mark.slow
def test_superposed_drive(short, random_genomes):
    """One tone superposed equals the sequential drive. Several tones: at a small amplitude the sheet is
    linear and the superposed trajectory is the sum of the single-tone ones (error ~ amplitude); at the
    paper's amplitude contacts open and close and the tones interact."""
    genome = random_genomes[0]
    one = multifunction.respond(genome, short, frequencies=(7.0,), replicas=1)
    alone = multifunction.respond(genome, short, frequencies=(7.0,), drive="sequential", replicas=1)
    np.testing.assert_array_equal(one.outputs, alone.outputs)
    error = {}
    for amplitude in (1e-5, short.amplitude):
        scene = short.replace(amplitude=amplitude)
        both, apart = multifunction.traces(genome, scene)[0], multifunction.traces(genome, scene, drive="sequential")
        error[amplitude] = np.abs(both - apart.sum(0))[1:].max() / np.abs(both[1:]).max()
    # measured 1.1e-4 at 1e-5 (far below the rest overlap D - d0 = 5.5e-3: linear) and 0.76 at 1e-2
    # (contacts open and close)
    assert error[1e-5] < 1e-3 and error[short.amplitude] > 0.1, error


def test_case_00_is_not_simulated_because_it_is_zero(short, random_genomes):
    """The shortcut: simulating 00 (no drive) gives an output at rounding level, far below any other."""
    tr = multifunction.traces(random_genomes[1], short)
    assert tr.shape == (1, 4, short.window)
    assert np.abs(tr[0, 0]).max() < 1e-9 * np.abs(tr[0, 1:]).max()  # measured 6.7e-13: FIRE's residual force


@pytest.mark.slow
def test_traces_match_the_outputs(short, random_genomes):
    """The spectra of the recorded traces read at the tones are the outputs of `respond`."""
    genome = random_genomes[2]
    tr = multifunction.traces(genome, short)[0]
    spectrum = np.abs(np.fft.rfft(tr, axis=-1)) / short.window
    response = multifunction.respond(genome, short.replace(candidate_shells=None), replicas=1)
    for f, w in enumerate(short.frequencies):
        b, frac = measurement.frequency_bins(short, w)
        read = spectrum[:, b] + (spectrum[:, b + 1] - spectrum[:, b]) * frac
        np.testing.assert_allclose(read[1:], response.outputs[0, f, 1:], rtol=1e-9)


def test_contrast():
    out = np.array([0.0, 1.0, 2.0, 6.0])  # 00, 01, 10, 11
    assert measurement.contrast(out, "AND") == 3.0
    assert measurement.contrast(out, "XOR") == 1.0 / 6.0
    with pytest.raises(ValueError, match="same bit"):
        measurement.contrast(out, {"00": 1, "01": 1, "10": 1, "11": 1})
    # the worst contrast separates every replica: 11 at its lowest over 10 at its highest
    replicas = np.array([[0.0, 1.0, 2.0, 6.0], [0.0, 1.5, 2.5, 5.0]])
    assert measurement.worst_contrast(replicas, "AND") == 5.0 / 2.5
    assert measurement.worst_contrast(replicas, "XOR") == 1.0 / 6.0


def test_bad_input(short):
    with pytest.raises(ValueError, match="drive"):
        multifunction.respond("0" * 30, short, drive="both")
    with pytest.raises(ValueError, match="frequencies"):
        multifunction.respond("0" * 30, short, frequencies=(7.0, 1e4))
    with pytest.raises(ValueError, match="two tones"):
        multifunction.adder(multifunction.respond("0" * 30, short, frequencies=(7.0,)))
    with pytest.raises(ValueError, match="case 00"):
        Objective(("AND", "OR"), "contrast").check(short)
    with pytest.raises(ValueError, match="frequencies"):
        Objective(("AND", "XOR", "AND")).check(short)


def test_objectives():
    """The contrast objective on a worked example of replica outputs (2 replicas; cases 00, 01, 10, 11):
    carry (AND at w1) is the lowest 11 over the highest 00/01/10 of any replica, sum (XOR at w2) the
    lowest 01/10 over the highest 00/11. The gain objective is checked against the authors' simulator
    (test_calibration.py). Names repeat a gate's frequency only where the gate repeats."""
    outputs = np.array([[[0.0, 1.0, 1.5, 6.0], [0.0, 4.0, 5.0, 1.0]],
                        [[0.0, 2.0, 1.0, 8.0], [0.0, 6.0, 4.0, 2.0]]])  # [R, F, 4]
    f = Objective(("AND", "XOR"), "contrast").score(outputs[None], np.array([True]))[0]
    np.testing.assert_allclose(f, [[6.0 / 2.0, 4.0 / 2.0]], rtol=1e-15)
    unsound = Objective(("AND", "XOR"), "contrast").score(outputs[None], np.array([False]))[0]
    assert np.isneginf(unsound).all()
    three = jaxgran.physical(frequencies=(7.0, 10.0, 13.0))
    assert Objective(("AND", "XOR", "XOR"), "gain").names(three) == ["andness", "xorness@10", "xorness@13"]


@pytest.mark.slow
def test_half_adder_cli():
    genome = "011010011101000110101100101101"  # any valid genome (a fixed arbitrary one)
    cmd = [sys.executable, "-m", "jaxgran", "half-adder", genome, "--json", "--set", "steps=2000",
           "--set", "record_start=1000"]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    (record,) = json.loads(done.stdout)
    assert record["genome"] == genome and set(record["carry"]) == {"00", "01", "10", "11"}
    assert record["carry_contrast"] == pytest.approx(record["carry"]["11"] / max(record["carry"]["01"],
                                                                                  record["carry"]["10"]))
    bad = subprocess.run(cmd[:5] + ["--set", "frequencies=7"], capture_output=True, text=True, timeout=600)
    assert bad.returncode == 2 and "two frequencies" in bad.stderr and not bad.stdout


def test_adder_of_continuous_materials():
    """A response of materials that are not binary genomes (GECCO 2023's stiffnesses, evolved ports): each
    record names the material by its stiffnesses and input disks. Hand-made outputs (00, 01, 10, 11),
    one replica: carry (AND at w1) (0.5, 1, 2, 8): 8 / 2 = 4; sum (XOR at w2) (1, 6, 3, 2): 3 / 2."""
    m = jaxgran.Materials(np.array([[1.5, 2.0, 9.5]]), np.array([[0, 2]]))
    outputs = np.array([[[0.5, 1.0, 2.0, 8.0], [1.0, 6.0, 3.0, 2.0]]])  # [G, F, 4]
    response = multifunction.Response(None, m, np.array([7.0, 10.0]), "superposed", outputs, np.full_like(outputs, np.nan),
                                      outputs[:, None], np.array([True]), np.array([True]), np.array([False]),
                                      np.array([True]))
    (record,) = multifunction.adder(response)
    assert record["stiffness"] == [1.5, 2.0, 9.5] and record["inputs"] == [0, 2] and "genome" not in record
    assert (record["carry_contrast"], record["sum_contrast"]) == (4.0, 1.5)
    assert (record["carry_contrast_worst"], record["sum_contrast_worst"]) == (4.0, 1.5)
    assert record["sum"] == {"00": 1.0, "01": 6.0, "10": 3.0, "11": 2.0} and record["replicas"] == 1


# ---- more than two inputs: the full adder's scenes ------------------------------------------------
def test_three_input_truth_tables_are_the_full_adders():
    """Of three bits, XOR3 is the full adder's sum and MAJ3 its carry: `a + b + c == 2*carry + sum`."""
    assert measurement.cases(3) == ("000", "001", "010", "011", "100", "101", "110", "111")
    for case in measurement.cases(3):
        total = sum(int(b) for b in case)
        assert total == 2 * measurement.truth_table("MAJ3")[case] + measurement.truth_table("XOR3")[case]
    with pytest.raises(ValueError, match="gate must be one of"):
        measurement.truth_table("XOR1")


@pytest.mark.slow  # a relaxation, an all-pairs drive and a NumPy loop: a quarter of a minute on 2 cores
def test_three_inputs_drive_the_right_disks(random_genomes):
    """A scene of three inputs: each case drives its inputs and holds the others at rest, as the NumPy
    transcription of the driven run does (`numpy_driven_run`, the same amplitudes), to 1e-13."""
    from numpy_reference import numpy_driven_run

    scene = jaxgran.physical(input_disks=(1, 3, 5), steps=400, record_start=0, frequencies=(10.0, 10.0))
    genome = random_genomes[0]
    traces = multifunction.traces(genome, scene, drive="sequential")  # [2, 8, 400]
    r0 = jaxgran.evaluation.relax(genome, scene)[0].position[0]
    for c, case in ((5, "101"), (3, "011")):
        amps = np.array([scene.amplitude * int(b) for b in case])
        record = numpy_driven_run(r0, genome, scene, 10.0, amps, 400) - r0[scene.output_disk, 0]
        np.testing.assert_allclose(traces[0, c], record, atol=1e-13)


@pytest.mark.slow
def test_full_adder_reading(short, random_genomes):
    scene = short.replace(input_disks=(1, 3, 5))
    response = multifunction.respond(random_genomes[:2], scene, replicas=2)
    assert response.outputs.shape == (2, 2, 8) and (response.outputs[:, :, 0] == 0).all()
    record = multifunction.adder(response)[0]
    # the full adder's truth table written out, cases 000, 001, 010, 011, 100, 101, 110, 111
    carry = np.array([0, 0, 0, 1, 0, 1, 1, 1], bool)  # a + b + c >= 2
    total = np.array([0, 1, 1, 0, 1, 0, 0, 1], bool)  # a + b + c odd
    out, reps = response.outputs[0], response.replica_outputs[0]  # [F, 8], [R, F, 8]
    np.testing.assert_allclose(record["carry_contrast"], out[0, carry].min() / out[0, ~carry].max(), rtol=1e-15)
    np.testing.assert_allclose(record["sum_contrast"], out[1, total].min() / out[1, ~total].max(), rtol=1e-15)
    worst = [reps[:, 0, carry].min() / reps[:, 0, ~carry].max(), reps[:, 1, total].min() / reps[:, 1, ~total].max()]
    np.testing.assert_allclose([record["carry_contrast_worst"], record["sum_contrast_worst"]], worst, rtol=1e-15)
    assert record["carry"] == dict(zip(["000", "001", "010", "011", "100", "101", "110", "111"], out[0].tolist()))
    f = Objective(("MAJ3", "XOR3"), "contrast")(random_genomes[:2], scene, 2)  # the same runs, measured again
    np.testing.assert_allclose(f[0], worst, rtol=1e-15)
    with pytest.raises(ValueError, match="gate 'AND' has 2 inputs, the scene 3"):
        Objective(("AND", "XOR"), "contrast").check(scene)
    with pytest.raises(ValueError, match=r"inputs must have shape \[3\] or \[G, 3\]"):
        jaxgran.evaluate(jaxgran.Materials(np.ones((1, 30)), np.array([1, 3])), scene)
    with pytest.raises(ValueError, match="two or more distinct disks"):
        jaxgran.physical(input_disks=(2,))


@pytest.mark.slow  # two drives of 8 materials over all 8 cases: a minute and a half on 2 cores
def test_small_drives_obey_superposition_bounds(short, random_genomes):
    """What limits a full adder (docs/search.md, "A full adder in one material"): at a small drive a
    sheet is linear (outputs scale with the amplitude), so each case's output bin is the sum of the single
    inputs' complex bins a, b, c. By the triangle inequality |a+b+c| <= (|a+b| + |b+c| + |a+c|)/2, so a
    linear sheet's XOR3 contrast is at most 3/2; |a+b| <= |a| + |b| bounds MAJ3's and AND's at 2. Only
    contact nonlinearity can do better. Of these 8 materials 5 are linear at this drive (their outputs
    double with it to 1e-3; the other 3 do not, and were not examined further): the bounds are checked
    on those."""
    scene = short.replace(input_disks=(1, 3, 5))
    small, twice = (multifunction.respond(random_genomes, scene.replace(amplitude=a)).outputs for a in (1e-4, 2e-4))
    linear = np.all(np.abs(twice[..., 1:] - 2 * small[..., 1:]) <= 1e-3 * 2 * small[..., 1:], axis=(1, 2))
    carry, parity = (measurement.contrast(small[:, f], g) for f, g in enumerate(("MAJ3", "XOR3")))
    assert linear.sum() >= 4
    assert (carry[linear] <= 2 * (1 + 1e-3)).all() and (parity[linear] <= 1.5 * (1 + 1e-3)).all(), (carry, parity)
