"""The authors' simulator's values, reproduced by the gecco2022 preset (one replica, the paper's protocol).

Provenance: every constant below was measured by running the authors' simulator, github
AtoosaParsa/gecco-2022 at commit 342037e, folder AND-XOR, in float64 (docs/protocol.md, calibration).
Tolerances: one unit of the last digit recorded (6 decimals for gains and gate-nesses, 5 for the band
edges, 7 for the energy and the input magnitudes; the largest FIRE move, 3.129e-4, to 1e-6), or, between jaxgran's two contact models, float64 rounding (they differ only in
which pairs they sum, and no pair outside the lattice bonds touches the all-soft sheet)."""

import numpy as np
import pytest

import jaxgran
from jaxgran import contacts, physics
from jaxgran.evaluation import relax

# genome -> AND-ness, XOR-ness, gains at w=7 (cases 01/10/11), gains at w=10, band gap start, end
CALIBRATION = {
    "0" * 30: (0.962539, 0.635508, (0.252775, 0.252732, 0.243285), (0.298464, 0.298458, 0.469642),
               3.77875, 7.05742),
    "1" * 30: (0.738500, 1.000566, (2.014340, 2.014367, 1.487600), (0.599318, 0.599318, 0.598979),
               11.94945, 22.31752),
}


@pytest.fixture(scope="module")
def calibrated():
    return jaxgran.evaluate(list(CALIBRATION), jaxgran.gecco2022())


@pytest.mark.slow  # the paper's full protocol (10000 steps)
def test_calibration_values(calibrated):
    for i, (a, x, g7, g10, start, end) in enumerate(CALIBRATION.values()):
        np.testing.assert_allclose(calibrated.andness[i], a, atol=1e-6)
        np.testing.assert_allclose(calibrated.xorness[i], x, atol=1e-6)
        np.testing.assert_allclose(calibrated.gains[i, 0], g7, atol=1e-6)
        np.testing.assert_allclose(calibrated.gains[i, 1], g10, atol=1e-6)
        np.testing.assert_allclose(calibrated.band_gap.start[i], start, atol=1e-5)
        np.testing.assert_allclose(calibrated.band_gap.end[i], end, atol=1e-5)
    assert calibrated.relaxation.converged.all() and calibrated.valid.all() and calibrated.replicas == 1


@pytest.mark.slow  # the paper's full protocol (10000 steps)
def test_the_search_objective_is_the_papers():
    """What NSGA-II maximises in gecco2022 is the authors' AND-ness and XOR-ness."""
    from jaxgran.search.objectives import Objective

    f = Objective()(list(CALIBRATION), jaxgran.gecco2022())
    np.testing.assert_allclose(f, [v[:2] for v in CALIBRATION.values()], atol=1e-6)


def test_all_soft_fire_state():
    scene = jaxgran.gecco2022()
    r = relax("0" * 30, scene)[0].position[0]  # FIRE only: no driven run needed
    k = physics.stiffness(np.zeros(30), scene)
    np.testing.assert_allclose(physics.energy_fn(scene)(r, k), 0.1233583, atol=1e-7)
    everyone = contacts.all_pairs(30)
    disk_contacts = int((contacts.pair_distances(scene, r[..., None], everyone) < scene.diameter).sum())
    wall_contacts = int(((r[:, 1] < scene.diameter / 2) | (scene.box[1] - r[:, 1] < scene.diameter / 2)).sum())
    assert (disk_contacts, wall_contacts) == (78, 12)
    np.testing.assert_allclose(np.abs(r - contacts.lattice(scene)).max(), 3.129e-4, atol=1e-6)


@pytest.mark.slow  # the paper's full protocol (10000 steps)
def test_contact_models_agree_on_all_soft(calibrated):
    physical = jaxgran.evaluate("0" * 30, jaxgran.physical(), replicas=1)
    np.testing.assert_allclose(physical.gains[0], calibrated.gains[0], rtol=1e-9)
    np.testing.assert_allclose(physical.andness[0], calibrated.andness[0], rtol=1e-9)


def test_input_reference_magnitudes():
    from jaxgran import measurement

    scene = jaxgran.gecco2022()
    np.testing.assert_allclose(measurement.input_magnitude(scene, 7.0), 0.0035575, atol=1e-7)
    np.testing.assert_allclose(measurement.input_magnitude(scene, 10.0), 0.0049741, atol=1e-7)
    assert measurement.frequency_bins(scene, 7.0)[0] == 14 and measurement.frequency_bins(scene, 10.0)[0] == 20
