"""What a search maximises, on every kind of scene: gains measured on the driven cases whatever was
measured (source disks: the all-zero case too), n-input gates, contrasts that need case 00 where a
source drives it, labels that name the scene's gates, and the one soundness rule.

Every expected number is worked out by hand in the test (gains chosen so that reading the wrong cases
gives another answer)."""

import numpy as np
import pytest

import jaxgran
from jaxgran import materials, measurement
from jaxgran.scene import sheet
from jaxgran.search import confirm
from jaxgran.search.objectives import Objective


def test_gain_objective_reads_the_driven_cases_of_a_scene_with_source_disks():
    """gecco2023 measures all four cases, 00 first. Two replicas, gains per (replica, tone, case):
    w=10: (00, 01, 10, 11) = (9, 1, 3, 4) and (9, 3, 1, 8): means 01 = 10 = 2, 11 = 6, AND-ness
    6 / 2 = 3; w=20: (5, 4, 2, 1) and (5, 2, 4, 3): means 01 = 10 = 3, 11 = 2, XOR-ness 3 / 2 = 1.5.
    Case 00 (9 and 5) plays no part."""
    values = np.array([[[[9.0, 1, 3, 4], [5, 4, 2, 1]], [[9.0, 3, 1, 8], [5, 2, 4, 3]]]])  # [G=1, R=2, F=2, 4]
    f, sem = Objective(("AND", "XOR"), "gain").score(values, np.array([True]))
    np.testing.assert_allclose(f, [[3.0, 1.5]], rtol=1e-15)
    assert np.isfinite(sem).all()


def test_gain_objective_of_an_n_input_gate():
    """Three inputs, the 7 driven cases 001 ... 111 (no source disks): AND3-ness is 111 over the mean of
    the other six, XOR3-ness the mean of the odd-parity cases (001, 010, 100, 111) over the even ones
    (011, 101, 110). Gains 1, 2, 3, 4, 5, 6, 14 in that order (one replica): AND3 14 / (21/6) = 4; XOR3
    odd 1, 2, 4, 14 (mean 21/4), even 3, 5, 6 (mean 14/3): 9/8."""
    values = np.array([1.0, 2, 3, 4, 5, 6, 14])[None, None, None].repeat(2, 2)  # [1, 1, F=2, 7]
    f, _ = Objective(("AND3", "XOR3"), "gain").score(values, np.array([True]))
    np.testing.assert_allclose(f, [[4.0, 9 / 8]], rtol=1e-15)


def _by_hand(values, gates):
    """numpy by hand: the replica means of the driven cases (dropping 00 when it was measured), then
    mean(1-cases) / mean(0-cases) of each gate's table."""
    mean = values.mean(1)
    out = []
    for i, gate in enumerate(gates):
        table = measurement.truth_table(gate)
        names = measurement.cases(measurement.arity(gate))
        driven = mean[:, i, -(len(names) - 1):]
        high = np.array([table[c] for c in names[1:]], bool)
        out.append(driven[:, high].mean(-1) / driven[:, ~high].mean(-1))
    return np.stack(out, -1)


def test_gain_objective_end_to_end_on_gecco2023():
    """`Objective(("AND", "XOR"))` samples and scores the authors' scene (4 measured cases per tone)."""
    scene = jaxgran.gecco2023(steps=600, record_start=300)
    m = materials.Materials(np.array([np.full(30, 4.0), np.linspace(1, 10, 30)]), np.array([[11, 26], [11, 26]]))
    goal = Objective(("AND", "XOR"), "gain")
    values, sound = goal.sample(m, scene, 2)
    assert values.shape == (2, 2, 2, 4) and sound.all()
    np.testing.assert_allclose(goal.score(values, sound)[0], _by_hand(values, ("AND", "XOR")), rtol=1e-12)


def test_gain_objective_end_to_end_on_three_inputs():
    scene = sheet(3, 4, input_disks=(0, 1, 2), steps=1000, record_start=500)
    genomes = np.random.default_rng(5).integers(0, 2, (2, scene.n_disks))
    goal = Objective(("AND3", "XOR3"), "gain")
    values, sound = goal.sample(genomes, scene, 2)
    assert values.shape == (2, 2, 2, 7)
    f = goal.score(values, sound)[0]
    ok = measurement.valid(sound, f)
    assert ok.any()
    np.testing.assert_allclose(f[ok], _by_hand(values, ("AND3", "XOR3"))[ok], rtol=1e-12)


def test_nand_contrast_is_searched_on_a_scene_with_source_disks():
    """With a source, case 00 is driven and measured: NAND (1 at 00) has a contrast, min(00, 01, 10) over
    11; without sources it is refused (00 drives nothing and reads 0). Outputs (00, 01, 10, 11) =
    (4, 3, 5, 1) and (6, 2, 5, 1.5): the worst-replica contrast is min 2 over max 1.5."""
    objective = Objective(("NAND", "NAND"), "contrast")
    objective.check(jaxgran.gecco2023())
    outputs = np.array([[[4.0, 3, 5, 1]] * 2, [[6.0, 2, 5, 1.5]] * 2])[None]  # [1, R=2, F=2, 4]
    np.testing.assert_allclose(objective.score(outputs, np.array([True]))[0], [[2 / 1.5, 2 / 1.5]], rtol=1e-15)
    with pytest.raises(ValueError, match="case 00"):
        objective.check(jaxgran.physical())
    with pytest.raises(ValueError, match="case 00"):
        Objective(("AND", "OR"), "contrast").check(jaxgran.physical())
    with pytest.raises(ValueError, match="same bit"):
        Objective(({"00": 1, "01": 1, "10": 1, "11": 1}, "XOR"), "contrast")


def test_the_paper_gates_of_n_inputs_name_the_scene_gates():
    """Evaluation's AND-ness and XOR-ness of n inputs are AND{n}, XOR{n}; the labels say so."""
    assert measurement.paper_gates(2) == ("AND", "XOR")
    assert measurement.paper_gates(3) == ("AND3", "XOR3")
    scene = jaxgran.physical(input_disks=(1, 2, 3))
    goal = Objective(measurement.paper_gates(3))
    assert goal.names(scene) == ["and3ness", "xor3ness"]
    assert goal.labels(scene) == ["AND3-ness (w=7)", "XOR3-ness (w=10)"]


def test_soundness_is_one_rule():
    """Sound: relaxed (FIRE converged), to a stable minimum, every run finite and resolved, and (where a
    gradient needs it) every contact search proven. Each one False alone makes a material unsound."""
    ones = np.ones(6, bool)
    flags = [ones.copy() for _ in range(5)]
    for i in range(5):
        flags[i][i] = False
    assert measurement.sound(*flags).tolist() == [False] * 5 + [True]
    assert measurement.sound(*flags[:4]).tolist() == [False] * 4 + [True, True]


def test_a_confirmed_record_is_built_in_one_place():
    """`confirm.record`: numbers as floats, standard errors as `<name>_sem`, None where the design is
    invalid or a number not finite (strict JSON); per-frequency dicts alike."""
    good = confirm.record({"andness": np.float64(2.0)}, {"andness": np.nan}, True, [[False]], 4, 7)
    assert good == {"andness": 2.0, "andness_sem": None, "valid": True, "chaotic": [[False]], "replicas": 4,
                    "seed": 7}
    bad = confirm.record({"worst_error": {"10": 0.5}}, {"worst_error": {"10": 0.1}}, False, None, 2, 3)
    assert bad == {"worst_error": {"10": None}, "worst_error_sem": {"10": None}, "valid": False, "chaotic": None,
                   "replicas": 2, "seed": 3}
