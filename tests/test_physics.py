"""Physics invariants, and the JAX run against an independent NumPy implementation.

Provenance of the constants: seeds are arbitrary and fixed; stiffness values follow from the Scene
defaults (k_soft 1, k_stiff 10, mixed k_soft*k_stiff/(k_soft + k_stiff) = 10/11); tolerances are float64
rounding levels (1e-12 for sums of O(1) forces, 1e-13 for positions of O(0.1)) or the measured
discrepancy with a margin, as noted where used.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxgran
from jaxgran import contacts, measurement, physics, spectra
from jaxgran.evaluation import relax
from numpy_reference import numpy_driven_run


def relaxed(genome, scene):
    return relax(np.asarray(genome), scene)[0].position[0]


def test_forces_are_minus_energy_gradient(random_genomes):
    scene = jaxgran.physical()
    s = random_genomes[0].astype(float)
    k = physics.stiffness(s, scene)
    r = contacts.lattice(scene) + np.random.default_rng(0).normal(0, 0.01, (30, 2))  # 0.1 D: contacts open and close
    table = contacts.all_pairs(30)
    f = physics.force_fn(scene, table)(r, physics.pair_stiffness(k, table), k.wall)
    np.testing.assert_allclose(f, -jax.grad(physics.energy_fn(scene))(jnp.asarray(r), k), atol=1e-12)


def test_stiffness_extension_exact_at_bits():
    scene = jaxgran.physical()
    k = physics.stiffness(np.array([0.0, 1.0, 0.0, 1.0]), scene)
    np.testing.assert_allclose(k.pair[0, 2], 1.0)
    np.testing.assert_allclose(k.pair[1, 3], 10.0)
    np.testing.assert_allclose(k.pair[0, 1], 10 / 11)  # k_soft*k_stiff/(k_soft + k_stiff)
    np.testing.assert_allclose(k.wall, [1, 10, 1, 10])
    half = physics.stiffness(np.array([0.5, 0.5]), scene)
    assert 1.0 < half.pair[0, 1] < 10.0


def test_stiff_spectrum_is_sqrt10_soft(short):
    """The spectrum is a property of the relaxed state (no driven run needed)."""
    soft, stiff = relax(["0" * 30, "1" * 30], short)[1].frequencies
    # every k times 10, the same minimum: frequencies times sqrt(10) (to FIRE's accuracy; bound 1e-6)
    np.testing.assert_allclose(stiff[1:], np.sqrt(10) * soft[1:], rtol=1e-6)
    width = lambda f: float(spectra.band_gap(jnp.asarray(f), short.spectrum_cutoff).width)
    np.testing.assert_allclose(width(stiff), np.sqrt(10) * width(soft), rtol=1e-6)


@pytest.mark.slow
def test_mirror_symmetry(short):
    """A genome symmetric under x -> 0.6 - x: case 10 driven with +A equals case 01 with -A."""
    rows, cols = np.divmod(np.arange(30), 6)
    mirror = rows * 6 + np.where(rows % 2 == 1, 5 - cols, (6 - cols) % 6)  # x -> 0.6 - x on the 6-column lattice
    genome = np.random.default_rng(5).integers(0, 2, 30)
    genome = np.maximum(genome, genome[mirror])
    assert (genome == genome[mirror]).all() and mirror[2] == 4 and mirror[27] == 27
    r = relaxed(genome, short)
    k = physics.stiffness(np.repeat(genome[:, None], 2, 1).astype(float), short)
    a = short.amplitude
    run = physics.drive_fn(short, record=True)
    out = run(np.repeat(r[..., None], 2, -1), k, np.array([[7.0, 7.0]]), np.array([[a, 0.0], [0.0, -a]]),
              np.array([[measurement.frequency_bins(short, 7.0)[0]] * 2]))
    x0 = r[27, 0]
    # exact symmetry, broken only by rounding (positions O(0.5): 1e-12 is ~1e4 ulps over 3000 steps)
    np.testing.assert_allclose(out.record[:, 0] - x0, -(out.record[:, 1] - x0), atol=1e-12)
    np.testing.assert_allclose(np.abs(out.bins[..., 0]), np.abs(out.bins[..., 1]), rtol=1e-9)


@pytest.mark.slow
def test_energy_balance_without_drive_or_drag(short):
    """No drive, no drag: energy stays constant to the integrator's O(dt^2); drag removes it.

    The protocol starts with `a_old = 0` (exact at a FIRE state); from a perturbed start that costs
    an O(dt) error in the first step, so energy is compared between later times. All pairs are
    computed: a contact the lattice table missed would break the balance.
    """
    short = short.replace(candidate_shells=None, frequencies=(100.0,))
    genome = np.random.default_rng(7).integers(0, 2, 30)
    rest = relaxed(genome, short)
    r0 = rest + np.random.default_rng(8).normal(0, 0.0005, (30, 2))  # ~0.5 % of D: a small free oscillation
    k = physics.stiffness(genome.astype(float), short)
    energy = physics.energy_fn(short)
    free = np.setdiff1d(np.arange(30), short.input_disks)

    def energy_after(steps, **changes):
        scene = short.replace(steps=steps, record_start=steps // 2, **changes)
        out = physics.drive_fn(scene)(r0, k, np.array([100.0]), np.zeros(2), np.array([1]))
        return float(energy(out.position, k) + 0.5 * scene.mass * np.sum(np.asarray(out.velocity)[free] ** 2))

    def drift(refine):
        undamped = dict(drag=1e-300, dt=short.time_step / refine)
        e = [energy_after(n * refine, **undamped) for n in (500, 1000, 1500, 2000)]
        return max(abs(x - e[0]) for x in e[1:]), e[0]

    (coarse, e), (fine, _) = drift(1), drift(4)
    # velocity Verlet: energy error O(dt^2), so 4x finer steps should drift ~16x less (measured 8.9x: the
    # O(dt) start-up error; bound 3x). Drift relative to the energy: measured 1.5e-5 at D/40, bound 1e-4
    assert coarse / e < 1e-4 and fine < coarse / 3, (e, coarse, fine)
    excess = lambda steps: energy_after(steps) - float(energy(rest, k))  # above the relaxed state
    # measured ratio 0.48: the clamped inputs keep their perturbed positions, so it decays to a floor
    assert 0 < excess(2000) < 0.5 * excess(500)


@pytest.mark.parametrize("preset", ["physical", "gecco2022"])
def test_numpy_reference_run(preset):
    scene = jaxgran.preset(preset, steps=400, record_start=0, frequencies=(10.0,))  # 400 steps: before
    # rounding differences grow (the trajectories separate exponentially where the dynamics are chaotic)
    genome = np.random.default_rng(11).integers(0, 2, 30)
    r0 = relaxed(genome, scene)
    amps = np.array([scene.amplitude, scene.amplitude])
    k = physics.stiffness(genome.astype(float), scene)
    out = physics.drive_fn(scene, record=True)(r0, k, np.array([10.0]), amps,
                                               np.array([measurement.frequency_bins(scene, 10.0)[0]]))
    np.testing.assert_allclose(out.record, numpy_driven_run(r0, genome, scene, 10.0, amps, 400), atol=1e-13)  # ~1e3 ulps


@pytest.mark.slow
def test_fire_reports_non_convergence():
    scene = jaxgran.physical(fire_max_steps=50, steps=3000, record_start=1500)  # all-soft: 274 FIRE steps (measured)
    out = jaxgran.evaluate("0" * 30, scene)
    assert not out.relaxation.converged[0] and out.relaxation.steps[0] == 50
    assert not out.valid[0]


def test_non_finite_run_is_reported_per_run(short):
    genome = np.zeros(30)
    r = relaxed(genome, short)
    r0 = np.repeat(r[..., None], 2, -1)
    r0[5, 0, 1] = np.nan  # a run whose state is not finite, beside a sound one
    k = physics.stiffness(np.zeros((30, 2)), short)
    out = physics.drive_fn(short)(r0, k, np.array([[7.0, 7.0]]), np.full((2, 2), short.amplitude),
                                  np.array([[22, 22]]))  # any DFT bin: only finiteness is read
    assert out.finite.tolist() == [True, False]


@pytest.mark.slow
def test_larger_sheet_with_ports_by_rule():
    """A 12x10 sheet: ports by the paper's rule (6x5 gives its disks 2, 4, 27); the guarded search
    equals all pairs there too."""
    from jaxgran.scene import sheet

    paper = sheet(5, 6)
    assert (paper.input_disks, paper.output_disk) == ((2, 4), 27)
    big = sheet(10, 12, steps=1000, record_start=500)
    genomes = np.random.default_rng(3).integers(0, 2, (2, big.n_disks))
    fast = jaxgran.evaluate(genomes, big, replicas=1)
    exact = jaxgran.evaluate(genomes, big.replace(candidate_shells=None), replicas=1)
    assert fast.valid.all()
    np.testing.assert_allclose(fast.gains, exact.gains, rtol=1e-10)
