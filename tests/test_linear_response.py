"""The linear response (`jaxgran.linear_response`): a hand-worked oscillator, the record's window read by
numpy's FFT, the driven runs at a tiny amplitude, the gradient against central differences (float64),
the AND-ness bound of a linear sheet, bad input refused.

Provenance of the constants: 1e-12 where the same float64 numbers come by another path (a closed form,
numpy's FFT); the driven-run tolerance is `5 * transient(scene)` of the material's largest gain, the
transient's share of the record (derived at `transient`; a 4x longer record brings the difference to
3e-6, docs/linear_response.md); the finite-difference steps h = 1e-4..1e-6 bracket the optimum of truncation
against rounding, and 1e-6 is 100x the worst agreement measured (5.6e-9, 2026-12-24); amplitudes, seeds
and sizes are arbitrary and fixed."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxgran
from jaxgran import linear_response, materials, measurement


def transient(scene) -> float:
    """A bound on the start's transient in the record, relative to the steady state: every mode of the
    free disks decays at least as `exp(-drag t/(2m))` (underdamped; damping `drag/m` on each disk), so at
    the record's start it is `exp(-drag t0/(2m))` of its start, and the window's DFT averages that envelope
    over `T`, a factor `2m/(drag T)`. It is a share of the material's response to the drive's start, at
    its own modes' frequencies, so a case or a tone of small output keeps its absolute size: `close`
    scales it by the material's largest gain."""
    rate = scene.drag / (2 * scene.mass)
    t0, window = scene.record_start * scene.time_step, scene.window * scene.time_step
    return math.exp(-rate * t0) / (rate * window)


@pytest.fixture(scope="module")
def tiny():
    """The paper's sheet and protocol at amplitude 1e-5 (no contact opens), on a record 4000 steps long
    from step 2000 and drag 3 (the transient 4.6e-5 of the record by `transient`, the paper's 2.1e-4):
    a fast test of the same model."""
    return jaxgran.physical(amplitude=1e-5, drag=3.0, steps=4000, record_start=2000)


def test_one_free_degree_of_freedom_is_the_damped_oscillator():
    """One free degree of freedom tied by a spring k to a driven one and by k2 to the ground, mass m,
    drag c: `U = k A / (k + k2 - w^2 m + i w c)` (continuous); the velocity-Verlet steady state (`dt`)
    is that of a numpy loop of `physics.drive`'s step, fitted over its last periods."""
    k, k2, m, c, dt, w = 3.0, 2.0, 1.5, 0.7, 0.01, 1.3
    h = jnp.array([[k, -k], [-k, k + k2]])
    mass = jnp.array([m, m])
    exact = k / (k + k2 - w ** 2 * m + 1j * w * c)
    u = linear_response.imposed_response(linear_response.dynamic_stiffness(h, mass, c, [w]), np.array([1]),
                                         np.array([0]), 1)
    np.testing.assert_allclose(np.asarray(u)[0, 0], exact, rtol=1e-12)

    steps = 40_000  # 52 periods of decay 1/c: the start is gone to e^-140
    x = v = a_old = 0.0
    record = np.empty(steps)
    for n in range(steps):
        x += v * dt + a_old * dt * dt / 2
        driven = math.sin(w * n * dt)
        a = (-(k + k2) * x + k * driven - c * v) / m  # the drag on the previous step's velocity
        v += (a_old + a) * dt / 2
        a_old = a
        record[n] = x
    t = np.arange(steps // 2, steps) * dt  # x_n = Im(U e^{iwn dt}) = Re U sin + Im U cos
    fit = np.linalg.lstsq(np.stack([np.sin(w * t), np.cos(w * t)], 1), record[steps // 2:], rcond=None)[0]
    discrete = linear_response.imposed_response(linear_response.dynamic_stiffness(h, mass, c, [w], dt),
                                                np.array([1]), np.array([0]), 1)
    np.testing.assert_allclose(np.asarray(discrete)[0, 0], fit[0] + 1j * fit[1], rtol=1e-9)
    assert abs(fit[0] + 1j * fit[1] - exact) > 1e-4 * abs(exact)  # the time step's effect is resolved


def test_window_bins_read_a_record_as_numpy_fft(tiny):
    """A record `Im(U e^{iwn dt})` of any phase reads `|U alpha - conj(U) beta| / 2` at the two bins,
    as numpy's FFT of the record over `Scene.window` does; at U = 1 that is the input's own spectrum."""
    w = tiny.frequencies[0]
    alpha, beta = linear_response.window_bins(tiny, w)
    bin0, _ = measurement.frequency_bins(tiny, w)
    n = np.arange(tiny.record_start, tiny.steps)
    for u in (1.0, 0.3 - 2j, -1j):
        fft = np.abs(np.fft.rfft(np.imag(u * np.exp(1j * w * n * tiny.time_step))))[[bin0, bin0 + 1]] / tiny.window
        np.testing.assert_allclose(np.abs(u * alpha - np.conj(u) * beta) / 2, fft, rtol=1e-12)
    fraction = measurement.frequency_bins(tiny, w)[1]
    read = np.abs(alpha - beta) / 2
    np.testing.assert_allclose(read[0] + (read[1] - read[0]) * fraction, measurement.input_magnitude(tiny, w, 1.0),
                               rtol=1e-12)


@pytest.fixture(scope="module")
def linear(tiny, random_genomes):
    """The measured linear gains on `tiny` (one compile for the module's tests) of 16 materials: the 8
    random genomes, then 8 uniform random continuous ones, `(s [16, 30], LinearGains)`."""
    s = np.concatenate([random_genomes, np.random.default_rng(11).uniform(0, 1, (8, tiny.n_disks))])
    return s, jax.jit(linear_response.gains_fn(tiny))(s)


def close(linear: np.ndarray, runs: np.ndarray, scene) -> None:
    """Gains `[G, F, C]` agree within `5 * transient(scene)` of each material's largest gain."""
    bound = 5 * transient(scene) * np.abs(runs).max((-2, -1), keepdims=True)
    assert (np.abs(linear - runs) <= bound).all(), np.max(np.abs(linear - runs) / bound)


def test_agrees_with_the_driven_runs_at_a_tiny_amplitude(tiny, random_genomes, linear):
    """At amplitude 1e-5 the measured linear gains are `evaluate`'s (one trajectory) within 5x the
    transient's share of the record (2.3e-4 of the material's largest gain)."""
    e = jaxgran.evaluate(random_genomes[:2], tiny, replicas=1)
    gains, ok = np.asarray(linear[1].gains)[:2], np.asarray(linear[1].ok)[:2]
    assert ok.all() and e.sound.all()
    close(gains, e.gains, tiny)


@pytest.mark.slow  # 6 driven runs of 1e4 steps per material, and two compiles: about 40 s on 2 cores
def test_agrees_with_the_paper_protocol_at_a_tiny_amplitude(random_genomes):
    """The paper's protocol (1e4 steps, record from 5000, drag 1) at amplitude 1e-5: the measured
    reading within 5x the transient's share (1.05e-3 of the material's largest gain: 1.8e-3 relative on a
    case of gain 0.03 at a tone whose gains are all below 0.04, measured 2026-12-24); the continuous amplitude ratio differs by more
    (the time step's added stiffness and the window's reading of the output's phase, up to 0.9 %)."""
    scene = jaxgran.physical(amplitude=1e-5)
    genomes = random_genomes[2:5]
    e = jaxgran.evaluate(genomes, scene, replicas=1)
    s = materials.fractions(materials.validate(genomes, scene), scene)
    measured = jax.jit(linear_response.gains_fn(scene))(s)
    assert np.asarray(measured.ok).all() and e.sound.all()
    close(np.asarray(measured.gains), e.gains, scene)
    continuous = np.asarray(jax.jit(linear_response.gains_fn(scene, measured=False))(s).gains)
    assert np.abs(continuous / e.gains - 1).max() > 10 * transient(scene)


@pytest.mark.slow  # FIRE and the gradient's compile, twice: about 70 s on 2 cores
@pytest.mark.parametrize("measured", [True, False])
def test_gradient_equals_central_differences(measured):
    """d/ds of a weighted sum of log-gains at interior continuous materials, along a random direction,
    equals central differences (float64): the best of h = 1e-4, 1e-5, 1e-6 within 1e-6 relative."""
    scene = jaxgran.physical()
    rng = np.random.default_rng(3)
    s = rng.uniform(0.2, 0.8, (2, scene.n_disks))
    weights = rng.normal(size=(2, len(scene.frequencies), 3))
    f = linear_response.gains_fn(scene, measured=measured)
    objective = jax.jit(lambda x: jnp.sum(weights * jnp.log(f(x).gains)))
    grad = np.asarray(jax.jit(jax.grad(objective))(s))
    v = rng.normal(size=s.shape)
    v /= np.linalg.norm(v)
    ad = np.sum(grad * v)
    errors = [abs((float(objective(s + h * v)) - float(objective(s - h * v))) / (2 * h) / ad - 1)
              for h in (1e-4, 1e-5, 1e-6)]
    assert min(errors) < 1e-6, errors


def test_a_linear_sheet_has_andness_at_most_one(linear):
    """`G11 = |T1 + T2|/2 <= (|T1| + |T2|)/2`: AND-ness <= 1 at every tone, on random binary and
    continuous materials; XOR-ness is not so bounded (it exceeds 1 on some of them)."""
    gains, ok = np.asarray(linear[1].gains), np.asarray(linear[1].ok)
    assert ok.sum() >= 12
    andness = measurement.gateness(gains[ok], "AND")  # [B, F]
    assert (andness <= 1 + 1e-12).all(), andness.max()
    assert (measurement.gateness(gains[ok], "XOR") > 1).any()


def test_bad_input_is_refused(tiny):
    with pytest.raises(ValueError, match="frequencies must be angular frequencies finite and > 0"):
        linear_response.gains_fn(tiny, frequencies=(7.0, 0.0), measured=False)
    with pytest.raises(ValueError, match=r"frequencies must be angular frequencies in \["):
        linear_response.gains_fn(tiny, frequencies=(-7.0,))
    with pytest.raises(ValueError, match="frequencies must be a sequence"):
        linear_response.gains_fn(tiny, frequencies=7.0)
    with pytest.raises(ValueError, match="physical contact model"):
        linear_response.gains_fn(jaxgran.gecco2022())
    f = linear_response.gains_fn(tiny)
    with pytest.raises(ValueError, match=r"s must be stiffness fractions \[B, 30\]"):
        f(np.zeros(30))
    with pytest.raises(ValueError, match="mass must be per-disk masses"):
        f(np.zeros((2, 30)), np.ones((2, 29)))
