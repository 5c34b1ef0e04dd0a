"""The tangent chaos flag (`jaxgran.tangent`): it flags the cases the authors' simulator measured as
chaotic, its derivative is the central finite difference of the replica path's output, and bad settings
are refused before any work."""

import json

import numpy as np
import pytest

import jaxgran
from jaxgran import evaluation, materials, measurement, tangent

# Measured on the authors' simulator (SPEC section 12, docs/chaos.md's nudge table), float64, relaxed
# positions nudged by 1e-13 D, the runs at w = 10: which of the gains G01, G10, G11 moved by percent
# (chaotic) and which by ~1e-13 (regular).
AUTHORS_W10 = {"100111110001111000011110100000": (True, False, True),
               "111001000010101011101001111111": (False, True, True)}


def test_flags_the_cases_the_authors_measured_chaotic():
    """At w = 10 on the paper's protocol (physical model), the tangent flags exactly the gains that moved
    by percent in the authors' simulator, and none of the all-soft sheet's (regular in every case,
    docs/chaos.md); the regular ones sit far below the threshold, the chaotic far above."""
    genomes = ["0" * 30] + list(AUTHORS_W10)
    t = tangent.flags(genomes, jaxgran.physical())
    assert t.sound.all() and t.chaotic.shape == (3, 2, 3)
    assert not t.chaotic[0].any()
    np.testing.assert_array_equal(t.chaotic[1:, 1], np.array(list(AUTHORS_W10.values())))
    predicted = t.sensitivity[1:, 1] * measurement.JITTER["float64"] / (measurement.CHAOS_FACTOR * 1e-10)
    expected = np.array(list(AUTHORS_W10.values()))
    assert (predicted[expected] > 1e6).all() and (predicted[~expected] < 1e-3).all()
    assert (t.lyapunov[0] < 0).all() and (t.lyapunov[1:, 1][expected] > 1).all()


def test_tangent_is_the_central_difference_of_the_replica_path():
    """float64, the all-soft sheet (regular) on the paper's protocol: the tangent of each run's output
    along the direction equals the central difference of `evaluation.drive` started at `relaxed +- eps *
    direction` (what a replica runs), eps = 1e-7 D, within 3e-4 (measured: 1.1e-4 at worst). The
    steps: rounding limits a smaller eps (1e-8 D: up to 2e-4 off), and a discrete run's output is only
    piecewise smooth (a contact that opens or closes between two steps bends it), so a larger one
    straddles a kink (1e-6 D: case 10 at w = 7 is 1e-3 off, the others 1e-6).)"""
    scene = jaxgran.physical()
    m = materials.validate(["0" * 30], scene)
    relaxed, _ = evaluation.relax(m, scene)
    plan = measurement.drive_plan(scene)
    direction = measurement.jitter(m, scene, 1, 1.0, 3, first=1)[:, 0]
    t = tangent.runs(m, relaxed.position, plan, scene, direction)
    eps = 1e-7

    def output(sign):
        runs = evaluation.drive(m, relaxed.position + sign * eps * direction, plan, scene)
        return np.asarray(measurement.interpolate(runs.bins, plan.fraction, scene.window))

    central = (output(1) - output(-1)) / (2 * eps)
    assert (np.abs(central) > 1e-8).all()  # every output moves: the check is not of zeros
    np.testing.assert_allclose(t.d_outputs, central, rtol=3e-4)
    np.testing.assert_allclose(t.outputs, output(0), rtol=1e-12)


@pytest.mark.parametrize("kwargs, message", [
    (dict(seed=-1), "seed must be an integer >= 0"),
    (dict(seed=1.5), "seed must be an integer >= 0"),
    (dict(jitter=0.0), r"jitter must be a number in \(0, 1e-3\]"),
    (dict(genomes=np.zeros((2, 29), int)), r"genomes must have shape \[G, 30\]"),
])
def test_bad_settings_are_refused_before_any_work(monkeypatch, kwargs, message):
    monkeypatch.setattr(evaluation, "relax", lambda *a, **k: pytest.fail("relaxed before refusing"))
    genomes = kwargs.pop("genomes", np.zeros((2, 30), int))
    with pytest.raises(ValueError, match=message) as error:
        tangent.flags(genomes, jaxgran.physical(), **kwargs)
    assert "\n" not in str(error.value)


def test_evaluate_and_the_command_line_flag_chaos_by_the_tangent(monkeypatch, capsys):
    """`evaluate(chaos="tangent")` and `python -m jaxgran evaluate --chaos tangent` flag, with one replica
    (where the replica flag is None), exactly the gains at w = 10 that the authors' simulator measured
    chaotic; every other number is the replica path's, bit for bit; a bad switch is refused before FIRE."""
    from jaxgran.__main__ import main

    genome = next(iter(AUTHORS_W10))
    plain = jaxgran.evaluate([genome], jaxgran.physical(), replicas=1)
    flagged = jaxgran.evaluate([genome], jaxgran.physical(), replicas=1, chaos="tangent")
    assert plain.chaotic is None
    np.testing.assert_array_equal(flagged.chaotic[0, 1], AUTHORS_W10[genome])
    np.testing.assert_array_equal(flagged.replica_gains, plain.replica_gains)
    assert main(["evaluate", genome, "--replicas", "1", "--chaos", "tangent", "--json"]) == 0
    record = json.loads(capsys.readouterr().out)[0]
    assert [record["chaotic"]["10"][c] for c in measurement.DRIVEN] == list(AUTHORS_W10[genome])
    monkeypatch.setattr(evaluation, "relax", lambda *a, **k: pytest.fail("relaxed before refusing"))
    with pytest.raises(ValueError, match=r"^chaos must be one of \('replicas', 'tangent'\), got 'jacobian'$"):
        jaxgran.evaluate([genome], chaos="jacobian")
