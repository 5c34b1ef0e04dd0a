"""Library numbers against references computed another way: the input spectrum in closed form, the
Hessian by finite differences, the gecco2022 Verlet list by a NumPy transcription, the rematerialised
run against the plain one, and FIRE's all-pairs fallback against an all-pairs relaxation.

Provenance of the constants: tolerances are stated where used, each as the measured discrepancy
(float64, this CPU) times a margin; genomes come from seeded generators (`conftest.random_genomes`:
`default_rng(2022)`).
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxgran
from jaxgran import contacts, measurement, physics, spectra
from jaxgran.evaluation import relax
from numpy_reference import numpy_driven_run, numpy_residual

# FIRE's residual and the independent NumPy one (`numpy_residual`) sum the same forces in another
# order and from another distance formula: measured to differ by up to 1.2 % near the float64 tolerance
RESIDUAL_ROUNDING = 1.1


# ---- the input spectrum in closed form -----------------------------------------------------------
def dirichlet_sum(alpha: float, m: int) -> complex:
    """`sum_{j=0}^{m-1} exp(i*alpha*j)` in closed form (a Dirichlet kernel; `m` where alpha = 0 mod 2pi)."""
    half = math.sin(alpha / 2)
    if abs(half) < 1e-15:
        return complex(m)
    return complex(np.exp(0.5j * alpha * (m - 1)) * math.sin(m * alpha / 2) / half)


def closed_form_input(scene, w: float) -> float:
    """The interpolated `|DFT|/M` of `A*sin(w*n*dt)`, `n = n0 .. n0+M-1`, without an FFT.

    `sin(t) = (e^{it} - e^{-it})/2i`, so DFT bin `k` of the window is
    `A/2i * (e^{i*om*n0} D(om - 2pi k/M) - e^{-i*om*n0} D(-om - 2pi k/M))` with `om = w*dt` and `D` the
    Dirichlet sum: two kernels, since `w` is not on a bin. Bins and fraction from `f = w*M*dt/2pi`.
    """
    m, n0, a, om = scene.window, scene.record_start, scene.amplitude, w * scene.time_step
    f = w * m * scene.time_step / (2 * math.pi)
    low = math.floor(f)

    def magnitude(k):
        x = a / 2j * (np.exp(1j * om * n0) * dirichlet_sum(om - 2 * math.pi * k / m, m)
                      - np.exp(-1j * om * n0) * dirichlet_sum(-om - 2 * math.pi * k / m, m))
        return abs(x) / m

    return magnitude(low) + (magnitude(low + 1) - magnitude(low)) * (f - low)


@pytest.mark.parametrize("scene", [
    jaxgran.gecco2022(),
    jaxgran.physical(steps=3000, record_start=1500),
    jaxgran.physical(steps=3001, record_start=777, amplitude=0.3),  # odd window, record not at a half
], ids=["paper", "short", "odd"])
def test_input_magnitude_in_closed_form(scene):
    """`measurement.input_magnitude` (an FFT) equals the two-kernel closed form; measured agreement
    ~2e-15 relative, bound 1e-12."""
    for w in (7.0, 10.0, 13.3, 55.5):
        np.testing.assert_allclose(measurement.input_magnitude(scene, w), closed_form_input(scene, w),
                                   rtol=1e-12, err_msg=f"w = {w}")


def test_input_magnitude_on_a_bin_is_half_the_amplitude():
    """A tone exactly on bin `k` (an integer number of periods in the window) reads `A/2`: the
    textbook value, and what the 0.0035575 of w = 7 falls short of because 7 is between bins."""
    scene = jaxgran.gecco2022()
    for k in (14, 15, 21):
        w = 2 * math.pi * k / (scene.window * scene.time_step)
        np.testing.assert_allclose(measurement.input_magnitude(scene, w), scene.amplitude / 2, rtol=1e-9)
    assert measurement.input_magnitude(scene, 7.0) < 0.75 * scene.amplitude / 2


# ---- the Hessian against finite differences of the forces ---------------------------------------
def test_dynamical_matrix_equals_finite_differences_of_the_forces(short, random_genomes):
    """`spectra.dynamical_matrix_fn` (autodiff of the energy) equals central differences of
    `physics.force_fn` over all pairs, `-dF_i/dx_j / mass`, at a relaxed state, in float64.

    h = 1e-6: truncation ~h^2 and rounding ~eps*|F|/h are both ~1e-9 relative; measured max error
    3e-11 of max|H| (h = 1e-5 gives 2e-9, 1e-7 3e-10). Bound 1e-9. `mass = 2` checks the division by it.
    """
    genome = random_genomes[0]
    r = relax(genome, short)[0].position[0]  # FIRE's minimum does not depend on the mass
    scene = short.replace(mass=2.0)
    k = physics.stiffness(genome.astype(float), scene)
    table = contacts.all_pairs(scene.n_disks)
    # central differences straddle no contact edge (the force is only C0 there): the closest pair is
    # measured 1.3e-3 D from touching, the closest wall 7e-3 D, both >> h
    d = np.asarray(contacts.pair_distances(scene, r[..., None], table))[:, 0]
    h = 1e-6
    assert np.abs(d - scene.diameter).min() > 100 * h and np.abs(2 * r[:, 1] - scene.diameter).min() > 100 * h
    forces = physics.force_fn(scene, table)
    kp, kw = physics.pair_stiffness(k, table), k.wall
    steps = h * np.eye(2 * scene.n_disks)
    batch = lambda q: physics.batch_last(jnp.asarray(q).reshape(-1, scene.n_disks, 2))  # [N, 2, B]
    f = lambda q: np.asarray(forces(batch(q), kp[:, None], kw[:, None])).reshape(2 * scene.n_disks, -1)
    flat = r.reshape(-1)
    fd = -(f(flat + steps) - f(flat - steps)) / (2 * h) / scene.mass  # column j: d/dx_j
    hessian = np.asarray(jax.jit(spectra.dynamical_matrix_fn(scene))(jnp.asarray(r), k))
    np.testing.assert_allclose(hessian, fd, atol=1e-9 * np.abs(hessian).max(), rtol=0)
    np.testing.assert_allclose(hessian, hessian.T, atol=1e-12 * np.abs(hessian).max(), rtol=0)


@pytest.mark.parametrize("dphi, model", [(0.1, "physical"), (0.2, "physical"), (0.1, "gecco2022")],
                         ids=["paper", "FIRE rearranges", "gecco2022"])
def test_pair_block_hessian_equals_autodiff_of_the_energy(short, random_genomes, dphi, model):
    """The dynamical matrix assembled from 2x2 pair blocks equals `jax.hessian` of the all-pairs jax-md
    energy (`physics.energy_fn`) to 1e-10 of its largest entry, at FIRE's minima of the paper's sheet and
    of a denser one (dphi = 0.2), where contacts beyond the lattice bonds form and FIRE falls back to all
    pairs: its matrix then comes from the all-pairs table too (`evaluation.relax`); and in gecco2022,
    whose matrix is always over all pairs."""
    scene = short.replace(dphi=dphi, mass=2.0, contact_model=model)
    genomes = random_genomes[:5]
    relaxed, spectrum = relax(genomes, scene)
    freqs = spectrum.frequencies
    assert relaxed.unproven.any() == (dphi == 0.2)
    energy = physics.energy_fn(scene)
    autodiff_fn = jax.jit(lambda r, k: jax.hessian(lambda q: energy(q.reshape(r.shape), k))(r.reshape(-1)))
    blocks_fn = jax.jit(spectra.dynamical_matrix_fn(scene, contacts.all_pairs(scene.n_disks) if dphi == 0.2 else None))
    for g, r in zip(genomes, relaxed.position):
        k = physics.stiffness(g.astype(float), scene)
        autodiff = np.asarray(autodiff_fn(jnp.asarray(r), k)) / scene.mass
        blocks = np.asarray(blocks_fn(jnp.asarray(r), k))
        np.testing.assert_allclose(blocks, autodiff, atol=1e-10 * np.abs(autodiff).max(), rtol=0)
    # and evaluate's spectra are those of the autodiff matrices (the all-pairs table where unproven)
    expected = np.sort(np.linalg.eigvalsh(autodiff))
    np.testing.assert_allclose(np.sign(freqs[-1]) * freqs[-1] ** 2, expected, atol=1e-9 * np.abs(expected).max())


def test_hertzian_boxed_hessian_equals_autodiff_of_the_energy():
    """cgm2024 (Hertzian contacts, exponent 5/2, walls on all four sides, no periodic image): the pair
    blocks equal `jax.hessian` of `physics.energy_fn` to 1e-10 of the largest entry at FIRE's minima of
    two random continuous materials, and at a state pushed so that disks press into the x walls (whose
    curvature, unlike the harmonic one, depends on the overlap)."""
    scene = jaxgran.scene.preset("cgm2024")
    rng = np.random.default_rng(5)
    s = rng.uniform(0, 1, (2, scene.n_disks))
    relaxed, _ = relax(jaxgran.materials.Materials(scene.k_soft + (scene.k_stiff - scene.k_soft) * s, None, None), scene)
    energy = physics.energy_fn(scene)
    autodiff_fn = jax.jit(lambda r, k: jax.hessian(lambda q: energy(q.reshape(r.shape), k))(r.reshape(-1)))
    blocks_fn = jax.jit(spectra.dynamical_matrix_fn(scene, contacts.all_pairs(scene.n_disks)))
    squeezed = relaxed.position[0].copy()  # every disk moved 0.004 towards its nearer x wall
    squeezed[:, 0] += np.where(squeezed[:, 0] < 0.5 * scene.box[0], -0.004, 0.004)
    for si, r in zip([s[0], s[1], s[0]], [relaxed.position[0], relaxed.position[1], squeezed]):
        k = physics.stiffness(jnp.asarray(si), scene)
        autodiff = np.asarray(autodiff_fn(jnp.asarray(r), k)) / scene.mass
        blocks = np.asarray(blocks_fn(jnp.asarray(r), k))
        np.testing.assert_allclose(blocks, autodiff, atol=1e-10 * np.abs(autodiff).max(), rtol=0)
    x = squeezed[:, 0]
    assert (2 * np.minimum(x, scene.box[0] - x) < scene.diameter).sum() >= 4  # the x walls were pressed


# ---- gecco2022 with Verlet-list rebuilds against NumPy ------------------------------------------
def numpy_gains(r0, genome, scene, verlet_list):
    """Gains `[F, 3]` and rebuilds `[F, 3]` of one material from `numpy_reference` runs: the record's
    `|rfft|/window`, interpolated between the bins around each `w`, over the closed-form input."""
    gains, rebuilds = np.zeros((len(scene.frequencies), 3)), np.zeros((len(scene.frequencies), 3), int)
    for fi, w in enumerate(scene.frequencies):
        f = w * scene.window * scene.time_step / (2 * math.pi)
        low = math.floor(f)
        for ci, case in enumerate(("01", "10", "11")):
            amps = scene.amplitude * np.array([int(c) for c in case], float)
            out = numpy_driven_run(r0, genome, scene, w, amps, scene.steps, verlet_list=verlet_list)
            record, rebuilds[fi, ci] = out if verlet_list else (out, 0)
            spectrum = np.abs(np.fft.rfft(record[scene.record_start:])) / scene.window
            read = spectrum[low] + (spectrum[low + 1] - spectrum[low]) * (f - low)
            gains[fi, ci] = read / (closed_form_input(scene, w) * case.count("1"))
    return gains, rebuilds


@pytest.mark.slow
def test_gecco2022_verlet_rebuilds_equal_numpy(random_genomes):
    """Amplitude 0.03 (3x the paper's; the input disks alone move past the 0.2 D skin): every run
    rebuilds its list (measured 55-160 times in 3000 steps) and other pairs than the lattice bonds
    enter it, so the exact fallback runs. The NumPy transcription of the authors' list rule rebuilds at
    the same steps (counts equal exactly) and gives the same gains: measured to 2e-5 relative, the
    rounding difference amplified over 3000 steps of a loose, strongly driven sheet; bound 1e-3. All
    pairs without the list differ by 13-80 % (measured): the list rule, not only the contact law, is tested."""
    scene = jaxgran.gecco2022(steps=3000, record_start=1500, amplitude=0.03)
    genomes = random_genomes[[0, 2]]
    e = jaxgran.evaluate(genomes, scene, replicas=1)
    assert (e.rebuilds > 0).all() and e.retried.all(), (e.rebuilds, e.retried)
    for g, genome in enumerate(genomes):
        gains, rebuilds = numpy_gains(e.relaxation.position[g], genome, scene, verlet_list=True)
        np.testing.assert_array_equal(e.rebuilds[g, 0], rebuilds)
        np.testing.assert_allclose(e.gains[g], gains, rtol=1e-3)
        no_list, _ = numpy_gains(e.relaxation.position[g], genome, scene, verlet_list=False)
        assert np.abs(no_list / e.gains[g] - 1).max() > 0.1, g


# ---- rematerialised runs -------------------------------------------------------------------------
def remat_case(random_genomes):
    """Two materials on a 400-step record (20 steps, a multiple of the guard interval 10 that divides
    record_start and the window, 200 each, per checkpointed segment), driven at w = 20 (above the
    record's lowest bin, 11.9), one input and both inputs."""
    scene = jaxgran.physical(steps=400, record_start=200, frequencies=(20.0,))
    genomes = random_genomes[:2]
    r0 = physics.batch_last(relax(genomes, scene)[0].position)  # [N, 2, 2]
    args = (np.full((1, 2), 20.0), np.array([[scene.amplitude, 0.0], [scene.amplitude, scene.amplitude]]),
            np.full((1, 2), measurement.frequency_bins(scene, 20.0)[0]))
    return scene, genomes, r0, args


@pytest.mark.slow
def test_remat_run_equals_the_plain_run(random_genomes):
    """`drive_fn(remat=k)` scans the same steps in checkpointed segments: the same bins, end state and
    contact proof as the plain scan (the same arithmetic: measured bit for bit; bound 1e-13 relative)."""
    scene, genomes, r0, args = remat_case(random_genomes)
    k = physics.stiffness(genomes.T.astype(float), scene)
    a, b = physics.drive_fn(scene)(r0, k, *args), physics.drive_fn(scene, remat=20)(r0, k, *args)
    for name in ("bins", "position", "velocity"):
        np.testing.assert_allclose(getattr(b, name), getattr(a, name), rtol=1e-13, atol=0, err_msg=name)
    np.testing.assert_array_equal(b.finite, a.finite)
    np.testing.assert_array_equal(b.contacts.unproven, a.contacts.unproven)
    for bad in (0, 7, 300):  # not a positive divisor of record_start and the window (200)
        with pytest.raises(ValueError, match="remat must be a positive"):
            physics.drive_fn(scene, remat=bad)


@pytest.mark.slow
def test_remat_gradient_equals_the_plain_gradient(random_genomes):
    """What remat is for: reverse mode through the checkpointed segments gives the plain scan's
    gradient, here of `sum |bins|` in the stiffness fractions at interior values (measured: equal to
    1e-15 relative; bound 1e-10)."""
    scene, genomes, r0, args = remat_case(random_genomes)
    loss = lambda run: (lambda s: jnp.sum(jnp.abs(run(r0, physics.stiffness(s, scene), *args).bins)))
    s = jnp.asarray(genomes.T, float) * 0.6 + 0.2
    plain = jax.grad(loss(physics.drive_fn(scene)))(s)
    remat = jax.grad(loss(physics.drive_fn(scene, remat=20)))(s)
    assert np.abs(np.asarray(plain)).max() > 0
    np.testing.assert_allclose(remat, plain, rtol=1e-10, atol=1e-12 * np.abs(np.asarray(plain)).max())


# ---- FIRE's fallback ------------------------------------------------------------------------------
@pytest.mark.slow
def test_fire_fallback_equals_the_all_pairs_relaxation(random_genomes):
    """dphi = 0.2 (twice the paper's overcompression): FIRE rearranges some sheets so far that disks
    which are not lattice neighbours touch. Measured on `random_genomes`: genomes 3, 4 and 6 relaxed over
    the lattice bonds alone leave non-neighbours overlapping (by 30-90 % of D: forces the bonds-only
    computation never sees), and their all-pairs minima have real non-lattice contacts (closest at 0.78-0.99 D); genome 5
    is unproven by the conservative bound but has no such contact; genomes 0-2 and 7 are proven.

    The fallback's result is the all-pairs relaxation (`candidate_shells=None`), bit for bit, and a
    minimum of the all-pairs energy: its force residual, computed independently in NumPy over every
    pair (`numpy_residual`), is below the tolerance (to rounding)."""
    scene = jaxgran.physical(dphi=0.2, steps=2000, record_start=1000)
    genomes = random_genomes
    fallback, _ = relax(genomes, scene)
    exact, _ = relax(genomes, scene.replace(candidate_shells=None))
    assert fallback.unproven.tolist() == [False, False, False, True, True, True, True, False]
    assert not exact.unproven.any() and fallback.converged.all() and exact.converged.all()
    redone = fallback.unproven
    np.testing.assert_array_equal(fallback.position[redone], exact.position[redone])
    np.testing.assert_array_equal(fallback.steps[redone], exact.steps[redone])
    # a proven sheet: the lattice bonds are every contact, so the minimum is the same, summed over
    # other pairs (measured 3e-14 apart; bound 1e-12, 1e-11 D)
    np.testing.assert_allclose(fallback.position[~redone], exact.position[~redone], atol=1e-12, rtol=0)

    lattice = contacts.pair_table(contacts.lattice_shells(scene, 1), scene.n_disks)
    others = contacts.unlisted_pairs(scene, lattice)
    closest = lambda r: np.asarray(contacts.pair_distances(scene, physics.batch_last(r), others)).min(0) / scene.diameter
    touching = closest(fallback.position) < 1
    assert touching.tolist() == [False, False, False, True, True, False, True, False], closest(fallback.position)
    # FIRE over the lattice bonds alone (what the fallback replaced) lets non-neighbours overlap
    k = physics.stiffness(genomes.T.astype(float), scene)
    bonds_only = physics.batch_first(np.asarray(physics.relax_fn(scene)(k).position))
    assert (closest(bonds_only)[touching] < 1).all(), closest(bonds_only)

    residual = numpy_residual(fallback.position, genomes, scene)
    assert (residual < RESIDUAL_ROUNDING * scene.fire_tol).all(), residual
    assert (numpy_residual(bonds_only, genomes, scene)[touching] > 1e3 * scene.fire_tol).all()
