"""`benchmarks/roofline.py`: its batched numba kernel steps the driven runs as `physics.drive_fn` does, and its
hand-counted work per step is what XLA compiles.

The kernel is written independently (loops over pairs and disks, the materials innermost) of jaxgran's
batched arrays, so on a regular material the two must agree to rounding. The flop formula is checked
against XLA's own cost analysis of the compiled step, which counts the same operations from the HLO.
"""

import pathlib
import sys

import jax.numpy as jnp
import numpy as np
import pytest

import jaxgran
from jaxgran import evaluation, measurement, physics
from jaxgran.contacts import lattice

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "benchmarks"))
import roofline  # noqa: E402

GENOME = np.array([int(c) for c in "110100001011110111010000001000"])


def _block(scene, r0):
    """One material's 6 driven runs from rest at `r0 [N, 2]`, as `evaluation._drive_batch` takes them (batch-first)."""
    plan = measurement.drive_plan(scene)
    t = len(plan.w)
    rows = lambda a: np.repeat(np.asarray(a, float)[None], t, axis=0)
    ports = np.tile(np.array(scene.input_disks, np.int32), (t, 1))
    return rows(GENOME), np.ones((t, scene.n_disks)), ports, rows(r0), plan.w, plan.amplitudes, plan.bin0


SCENE = jaxgran.physical(steps=1000, record_start=500, amplitude=1e-4)  # a 1000-step record, regular


@pytest.mark.slow  # compiles FIRE, a driven run and the numba kernel: about a minute on 2 cores
def test_batched_kernel_follows_drive_fn():
    """From the relaxed state, every run's positions and velocities within 1e-12 D after 1000 steps (on a
    regular material: no contact opens at this amplitude), the DFT bins to 1e-10, the same proofs."""
    scene = SCENE
    s, mass, ports, r, w, amplitudes, bin0 = _block(scene, evaluation.relax(GENOME[None], scene)[0].position[0])
    ux, uy, vx, vy, bins, unproven = roofline.KernelRuns(scene, (s, mass, ports, r, w, amplitudes, bin0)).batched(
        scene.steps)
    k = physics.stiffness(jnp.asarray(s.T), scene)
    out = physics.drive_fn(scene)(physics.batch_last(jnp.asarray(r)), k, w.T, amplitudes.T, bin0.T,
                                  ports=ports.T, mass=mass.T)
    d = scene.diameter
    np.testing.assert_allclose(ux + r[:, :, 0].T, np.asarray(out.position)[:, 0], rtol=0, atol=1e-12 * d)
    np.testing.assert_allclose(uy + r[:, :, 1].T, np.asarray(out.position)[:, 1], rtol=0, atol=1e-12 * d)
    np.testing.assert_allclose(np.stack([vx, vy], axis=1), np.asarray(out.velocity), rtol=0, atol=1e-12 * d)
    ref = np.asarray(out.bins)[0]  # [2 bins, runs], one tone
    ref = np.stack([ref[0].real, ref[0].imag, ref[1].real, ref[1].imag], axis=1)
    np.testing.assert_allclose(bins, ref, rtol=1e-10, atol=0)
    np.testing.assert_array_equal(unproven, np.asarray(out.contacts.unproven))


def test_hand_counted_work_is_what_xla_compiles():
    """The hand-counted flops of each part within 15 % of XLA's (measured: 0.91 to 1.03), square roots exact
    (from the ideal lattice: the counts do not depend on the positions)."""
    hand, xla = roofline.drive_counts(SCENE), roofline.xla_drive_costs(SCENE, _block(SCENE, lattice(SCENE)))
    for part in ("pair forces", "integrator"):
        assert 0.85 <= hand[part][0] / xla[part][0] <= 1.15, (part, hand[part], xla[part])
    assert hand["pair forces"][2] == xla["pair forces"][1]  # one square root per pair, none elsewhere
    segment = hand["DFT"][0] + hand["segment"][0]
    assert 0.85 <= segment / xla["DFT"][0] <= 1.15, (hand, xla["DFT"])
