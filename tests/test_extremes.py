"""Stability at the extremes of the parameter space: stiffness ratios, soft stiffness, amplitudes,
frequencies, time steps, float32 FIRE and blow-ups.

At every extreme each genome ends either valid, with finite and positive results, or reported invalid
with its reason (FIRE did not converge, a run did not stay finite, an objective not finite or not
positive); never a NaN in a valid result, never a hang, never a crash. Short scenes (2000 steps,
window 1000), one trajectory per case and a few random mixed genomes keep the file at a few minutes
on two cores; every test that simulates is marked slow (the refusals are the fast subset's part).

Provenance of the constants: every "measured" number was measured with jaxgran in float64 on these
genomes (seed 7, arbitrary and fixed), and each bound is that number with the margin stated; the
physical limits (the velocity-Verlet limit `Scene.max_stable_dt`, the rest overlap D - d0 = 0.0055,
the DFT range) are derived from the Scene's geometry.
"""

import functools
import json
import os
import re
import subprocess
import sys

import numpy as np
import pytest

import jaxgran
from jaxgran import evaluation, physics
from jaxgran.evaluation import relax
from jaxgran.search.objectives import Objective
from numpy_reference import numpy_residual

SHORT = dict(steps=2000, record_start=1000)
GENOMES = np.random.default_rng(7).integers(0, 2, (4, 30))  # mixed: 15 to 19 stiff disks each
ALL_SOFT, ALL_STIFF = np.zeros(30, int), np.ones(30, int)
WITH_UNIFORM = np.vstack([GENOMES, ALL_SOFT, ALL_STIFF])


def scene(**changes):
    return jaxgran.physical(**{**SHORT, **changes})


@functools.lru_cache(maxsize=None)
def evaluated(s, which="random"):
    """`evaluate` of a fixed population (`random`: GENOMES; `uniform`: GENOMES, all-soft, all-stiff), once
    per scene, one trajectory per case (these tests are about each run's validity, not its replicas)."""
    return jaxgran.evaluate(GENOMES if which == "random" else WITH_UNIFORM, s, replicas=1)


def stable_dt(fraction, **changes):
    """`fraction` of the velocity-Verlet limit `Scene.max_stable_dt` of the physical scene with `changes`
    (asked of a scene with a tiny dt and a record long enough for the default frequencies)."""
    return fraction * jaxgran.physical(dt=1e-5, steps=200_000, record_start=100_000, **changes).max_stable_dt


# FIRE's residual and the independent NumPy one sum the same forces in another order, from another
# distance formula (and, for float32 positions, in float64): measured apart by up to 1.2 % (float64) and
# 4 % (float32) near the tolerance, so "converged" is checked to within these factors
RESIDUAL_ROUNDING = {"float64": 1.1, "float32": 1.25}


def explicit_objectives(gains):
    """The paper's AND-ness `G11/((G01+G10)/2)` at w1 and XOR-ness `((G01+G10)/2)/G11` at w2, written
    out from gains `[G, F, 3]` (cases 01, 10, 11)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return (gains[:, 0, 2] / ((gains[:, 0, 0] + gains[:, 0, 1]) / 2),
                ((gains[:, -1, 0] + gains[:, -1, 1]) / 2) / gains[:, -1, 2])


def assert_valid_or_flagged(e, s):
    """Every genome valid with finite, positive results, or invalid for a reason seen independently.

    The facts are recomputed, not the flags: FIRE's convergence from the force residual over all pairs
    in NumPy (`numpy_residual`, which also sees a contact FIRE's lattice table missed), finiteness from
    the raw replica gains and positions, the objectives from their formulas over the gains.
    """
    residual = numpy_residual(e.relaxation.position, e.genomes, s)  # NaN where positions are not finite
    slack = RESIDUAL_ROUNDING[s.dtype]
    relaxed = residual < slack * s.fire_tol
    converged = e.relaxation.converged
    assert relaxed[converged].all(), ("converged, but the all-pairs residual is", residual[converged])
    stalled = residual[~converged]
    assert (~np.isfinite(stalled) | (stalled > s.fire_tol / slack)).all(), ("not converged, but", stalled)
    assert (e.relaxation.steps <= s.fire_max_steps).all()
    raw_finite = np.isfinite(e.replica_gains).all((1, 2, 3))
    assert (raw_finite == e.finite).all(), (raw_finite, e.finite)  # a run that blew up has NaN/inf gains
    andness, xorness = explicit_objectives(e.gains)
    np.testing.assert_allclose(e.andness, andness, rtol=1e-12)
    np.testing.assert_allclose(e.xorness, xorness, rtol=1e-12)
    objectives_ok = np.isfinite(andness) & np.isfinite(xorness) & (andness > 0) & (xorness > 0)
    # valid <=> relaxed, runs finite, objectives finite and positive (each seen independently); an
    # invalid genome fails one of them beyond rounding
    valid = e.valid
    assert (relaxed & raw_finite & objectives_ok)[valid].all(), (residual, raw_finite, andness, xorness)
    clearly_relaxed = residual < s.fire_tol / slack
    assert not (clearly_relaxed & raw_finite & objectives_ok)[~valid].any(), (residual, e.finite, andness)
    for name, x in [("gains", e.replica_gains), ("eigenfrequencies", e.eigenfrequencies),
                    ("band gap", e.band_gap.width), ("positions", e.relaxation.position)]:
        assert np.isfinite(x[valid]).all(), f"non-finite {name} in a valid genome: {x[valid]}"
    assert (e.replica_gains[valid] > 0).all() and (e.band_gap.width[valid] > 0).all()


# ---- stiffness ---------------------------------------------------------------------------------
def ratio_scene(ratio, **changes):
    """The short scene with `k_stiff = ratio * k_soft`; dt halved below the limit where the default
    D/40 is refused, and the record lengthened until it holds the default frequencies."""
    dt = None if scene().time_step < stable_dt(1.0, k_stiff=ratio) else stable_dt(0.5, k_stiff=ratio)
    window = SHORT["steps"] - SHORT["record_start"]
    while 2 * np.pi / (window * (dt or scene().time_step)) > min(jaxgran.Scene.frequencies):
        window *= 2
    return jaxgran.physical(k_stiff=float(ratio), dt=dt, steps=2 * window, record_start=window, **changes)


@pytest.mark.slow
@pytest.mark.parametrize("ratio", [1, 10, 100, 1000])
def test_stiffness_ratios_are_valid_with_the_default_fire(ratio):
    """k_stiff/k_soft from 1 to 1000, FIRE at its defaults (step ~1/sqrt(k_max), tolerance ~k_max; the
    authors' fixed step never converges at 100 and diverges at 1000, `tests/test_fire.py`): every genome
    relaxes (checked independently by `assert_valid_or_flagged`), every run is finite, every genome valid.
    Measured FIRE steps: 270-370 at ratio 1, 270-540 at 10, 270-1620 at 100, 270-4940 at 1000 (bounds:
    the largest with a margin of 40-80 %). The all-stiff sheet is the all-soft one with every k times
    `ratio`: its spectrum is sqrt(ratio) times the all-soft one (measured to 2e-12; bound 1e-9).
    """
    s = ratio_scene(ratio, fire_max_steps=20_000)
    e = evaluated(s, "uniform")
    assert_valid_or_flagged(e, s)
    assert e.valid.all(), (e.relaxation.steps, e.relaxation.residual, e.finite)
    most_steps = {1: 600, 10: 900, 100: 2500, 1000: 7000}[ratio]
    assert (e.relaxation.steps < most_steps).all(), e.relaxation.steps
    np.testing.assert_allclose(e.eigenfrequencies[-1, 1:], np.sqrt(ratio) * e.eigenfrequencies[-2, 1:], rtol=1e-9)


@pytest.mark.slow
def test_ratio_one_is_one_material():
    """k_stiff = k_soft = k_mixed: every genome is the same material, so every result is the same."""
    s = scene(k_stiff=1.0, k_mixed=1.0)
    e = evaluated(s, "uniform")
    assert e.valid.all()
    np.testing.assert_allclose(e.gains, np.broadcast_to(e.gains[:1], e.gains.shape), rtol=1e-12, atol=0)
    np.testing.assert_allclose(e.eigenfrequencies[:, 1:], np.broadcast_to(e.eigenfrequencies[:1, 1:],
                               (len(e.gains), 59)), rtol=1e-9)
    # With the default mixing law k_mix = k_soft*k_stiff/(k_soft + k_stiff), a soft-stiff pair is half as
    # stiff as either at ratio 1: only the genomes without mixed pairs (all-soft, all-stiff) agree.
    d = ratio_scene(1, fire_max_steps=20_000)  # as in test_stiffness_ratios_are_valid_with_the_default_fire
    assert d.k_mix == 0.5 and d.k_mixed is None
    default = evaluated(d, "uniform")
    np.testing.assert_allclose(default.gains[-1], default.gains[-2], rtol=1e-12)
    np.testing.assert_allclose(default.gains[-2], e.gains[0], rtol=1e-12)
    assert (np.abs(default.gains[:4] / e.gains[:4] - 1).max(axis=(1, 2)) > 0.05).all()


@pytest.mark.slow
def test_soft_stiffness_down_to_1e_3():
    """k_soft = 1e-3, k_stiff = 1e-2: the default material with every k divided by 1000. FIRE's default
    step (~1/sqrt(k_max)) and tolerance (~k_max) scale with it, so it converges in about the default's
    steps (measured: 460-540 against 480-540); the spectrum is sqrt(1e-3) times the default one, so
    w = 7 and 10 lie far above it and the gains are tiny (measured <= 9e-5), but finite and positive."""
    s = scene(k_soft=1e-3, k_stiff=1e-2)
    e = evaluated(s)
    assert_valid_or_flagged(e, s)
    assert e.valid.all(), (e.relaxation.steps, e.relaxation.residual)
    assert (e.gains > 0).all() and e.gains.max() < 1e-3
    reference = evaluated(scene())
    assert (e.relaxation.steps < 1.2 * reference.relaxation.steps).all(), (e.relaxation.steps, reference.relaxation.steps)
    np.testing.assert_allclose(e.eigenfrequencies[:, 1:], np.sqrt(1e-3) * reference.eigenfrequencies[:, 1:],
                               rtol=1e-6)
    assert (e.eigenfrequencies[:, -1] < min(s.frequencies) / 2).all()


# ---- amplitude ---------------------------------------------------------------------------------
@pytest.mark.slow
def test_amplitudes_linear_regime_and_loose_contacts():
    """From 1e-5 to 0.05: nothing crashes, all valid. 1e-5 and 1e-4 are in the linear regime (gains
    independent of the amplitude; measured to 1.4e-3); at 0.05, far past the rest overlap D - d0 = 0.0055,
    contacts open and disks meet pairs beyond the lattice bonds (the exact fallback runs), and the gains
    differ by factors (measured up to 6x)."""
    runs = {a: evaluated(scene(amplitude=a)) for a in (1e-5, 1e-4, 0.05)}
    for a, e in runs.items():
        assert_valid_or_flagged(e, scene(amplitude=a))
        assert e.valid.all(), (a, e.relaxation.converged, e.finite)
        assert (e.gains > 0).all()
    np.testing.assert_allclose(runs[1e-5].gains, runs[1e-4].gains, rtol=1e-2)
    assert np.abs(runs[0.05].gains / runs[1e-4].gains - 1).max() > 0.5
    assert not runs[1e-5].retried.any() and runs[0.05].retried.any()


# ---- frequency ---------------------------------------------------------------------------------
@pytest.mark.slow
def test_band_edges_and_above_the_spectrum():
    """Driven at its band-gap edges, in its pass band and above its highest eigenfrequency, one genome
    runs; above the spectrum the output barely moves (measured ~2e-4 of the in-band gain)."""
    linear = scene(amplitude=1e-4)
    e = evaluated(linear)
    i = 2
    start, end, top = e.band_gap.start[i], e.band_gap.end[i], e.eigenfrequencies[i, -1]
    assert linear.min_frequency < 0.5 * start and 1.5 * top < linear.nyquist
    s = linear.replace(frequencies=(start, end, 0.5 * start, 1.5 * top))
    out = jaxgran.evaluate(GENOMES[i], s, replicas=1)
    assert_valid_or_flagged(out, s)
    assert out.valid.all() and (out.gains > 0).all()
    at_start, at_end, in_band, above = out.gains[0]
    assert above.max() < 1e-2 * in_band.max(), (above, in_band)
    assert above.max() < 1e-2 * at_start.max(), (above, at_start)
    # the spectrum is a property of the relaxed material, not of the drive
    np.testing.assert_allclose(out.eigenfrequencies[0], e.eigenfrequencies[i], rtol=1e-10)


def test_frequency_past_nyquist_is_refused():
    s = scene()
    s.replace(frequencies=(7.0, s.nyquist))  # the limit itself is allowed
    for w in (s.nyquist * (1 + 1e-9), 1.01 * s.nyquist, np.pi / s.time_step):
        with pytest.raises(ValueError, match="frequencies.*Nyquist"):
            s.replace(frequencies=(7.0, w))
    with pytest.raises(ValueError, match="frequencies"):
        s.replace(frequencies=(0.5 * s.min_frequency, 10.0))


# ---- time step ---------------------------------------------------------------------------------
@pytest.mark.slow
def test_dt_just_below_the_stability_limit_runs():
    """dt = 0.95 of the Gershgorin limit (6.4x the default D/40): stiff-ish genomes stay finite."""
    s = scene(dt=stable_dt(0.95))
    e = evaluated(s, "uniform")
    assert_valid_or_flagged(e, s)
    assert e.valid.all() and e.finite.all(), e.finite
    assert (e.gains > 0).all()


@pytest.mark.parametrize("changes", [dict(dt=stable_dt(1.0)), dict(dt=stable_dt(1.05)),
                                     dict(dt=stable_dt(0.5, k_stiff=100.0), k_stiff=1000.0),
                                     dict(k_stiff=1000.0)])
def test_dt_past_the_stability_limit_is_refused_with_what_to_change(changes):
    with pytest.raises(ValueError, match=r"Scene\.dt") as refused:
        scene(**changes)
    message = str(refused.value)
    assert "stability limit" in message and "set dt below" in message, message
    suggested = float(re.search(r"e\.g\. dt=([0-9.e+-]+)", message).group(1))
    # the suggestion is accepted (with a record long enough for w = 7 at the smaller dt)
    assert scene(**{**changes, "dt": suggested, "steps": 4000, "record_start": 2000}).time_step == suggested


# ---- float32 FIRE ------------------------------------------------------------------------------
@pytest.mark.slow
def test_float32_fire_below_its_floor_stops_and_reports():
    """A tolerance float32 cannot reach (measured residual floor ~5e-4) ends at `fire_max_steps`,
    reported not converged and invalid, with a finite residual: no hang, no NaN."""
    s = scene(dtype="float32", fire_tolerance=1e-12, fire_max_steps=3000)
    e = evaluated(s)
    assert_valid_or_flagged(e, s)
    assert not e.relaxation.converged.any() and not e.valid.any()
    assert (e.relaxation.steps == 3000).all(), e.relaxation.steps
    assert np.isfinite(e.relaxation.residual).all() and (e.relaxation.residual > 1e-12).all()
    assert e.finite.all() and np.isfinite(e.gains).all()  # the runs from the unrelaxed states still ran


@pytest.mark.slow
def test_float32_default_tolerance_converges(random_genomes):
    s = scene(dtype="float32")
    e = jaxgran.evaluate(random_genomes, s, replicas=1)
    assert_valid_or_flagged(e, s)
    assert e.relaxation.converged.all() and e.valid.all(), e.relaxation.residual
    assert (e.relaxation.residual < s.fire_tol).all() and (e.relaxation.steps < 1000).all()


# ---- blow-ups ----------------------------------------------------------------------------------
@pytest.mark.slow
def test_diverging_run_is_caught_per_run():
    """Through the physics API, one run of a batch gets 1e4x the stiffness its scene's dt was validated
    for: velocity Verlet diverges there (non-finite), and its neighbour is untouched, bit for bit."""
    s = scene()
    r = physics.batch_last(relax(GENOMES[:2], s)[0].position)  # [N, 2, 2]
    k = physics.stiffness(GENOMES[:2].T.astype(float), s)
    unstable = physics.Stiffness(k.pair * np.array([1.0, 1e4]), k.wall * np.array([1.0, 1e4]))
    args = (np.array([[7.0, 7.0]]), np.full((2, 2), s.amplitude), np.array([[22, 22]]))
    out = physics.drive_fn(s)(r, unstable, *args)
    assert out.finite.tolist() == [True, False]
    alone = physics.drive_fn(s)(r[..., :1], physics.Stiffness(k.pair[..., :1], k.wall[..., :1]),
                                *(a[..., :1] for a in args))
    np.testing.assert_allclose(np.asarray(out.bins)[..., 0], np.asarray(alone.bins)[..., 0], rtol=1e-12)


def blow_up_scene():
    """k_stiff = 1000 with its stable dt but FIRE's step pinned at the value for k_stiff = 10, the
    authors' `0.01*D*sqrt(10/11)` (pinned: the default is to scale with the stiffness): FIRE diverges to
    NaN for the mixed genomes (measured: in ~170 steps; `tests/test_fire.py`), while the all-soft genome
    (k = 1 throughout) relaxes and runs."""
    return ratio_scene(1000, fire_dt0=float(0.01 * jaxgran.physical().diameter * np.sqrt(10 / 11)),
                       fire_max_steps=5000)


BLOW_UP_GENOMES = np.vstack([ALL_SOFT, GENOMES[:3]])


@pytest.mark.slow
def test_blow_up_is_per_individual_and_minus_inf_in_the_search():
    s = blow_up_scene()
    e = jaxgran.evaluate(BLOW_UP_GENOMES, s)  # replicas as Objective()
    assert_valid_or_flagged(e, s)
    assert e.valid.tolist() == [True, False, False, False], (e.relaxation.residual, e.finite)
    assert not e.relaxation.converged[1:].any() and not e.finite[1:].any()
    for objective in (Objective(), Objective(("AND", "XOR"), "contrast")):
        f = objective(BLOW_UP_GENOMES, s)
        assert not np.isnan(f).any(), (objective, f)
        assert np.isfinite(f[0]).all() and (f[0] > 0).all(), (objective, f)
        assert (f[1:] == -np.inf).all(), (objective, f)
        if objective.measure == "gain":  # the paper's AND-ness and XOR-ness, as evaluated
            np.testing.assert_allclose(f[0], [e.andness[0], e.xorness[0]], rtol=1e-12)


@pytest.mark.slow
def test_cli_json_of_an_invalid_genome_has_no_nan():
    """`python -m jaxgran evaluate --json` prints strict JSON: an invalid genome says valid=false and
    its non-finite measurements are null, never NaN or Infinity."""
    s = blow_up_scene()
    sets = [f"{k}={getattr(s, k)!r}" for k in ("k_stiff", "dt", "steps", "record_start", "fire_dt0", "fire_max_steps")]
    genomes = ["".join(map(str, g)) for g in BLOW_UP_GENOMES[:2]]
    out = subprocess.run([sys.executable, "-m", "jaxgran", "evaluate", *genomes, "--json",
                          *(a for kv in sets for a in ("--set", kv))],
                         capture_output=True, text=True, env=dict(os.environ), timeout=600)
    assert out.returncode == 0, out.stderr

    def refuse(constant):
        raise AssertionError(f"non-JSON constant {constant} in the CLI output")

    valid, invalid = json.loads(out.stdout, parse_constant=refuse)
    assert valid["valid"] and valid["relaxation"]["converged"] and valid["andness"] > 0
    assert invalid["valid"] is False and invalid["finite"] is False
    assert invalid["relaxation"]["converged"] is False and invalid["andness"] is None


def test_a_scene_that_cannot_fit_in_memory_is_refused_before_it_starts(capsys):
    """A 400x400 sheet (160,000 disks) would hold its dynamical matrix alone in ~1.6 TB: `evaluate` and
    the command line refuse it at once with one line giving the memory it needs and what to change."""
    import jaxgran.__main__ as cli
    from jaxgran.scene import sheet

    scene = sheet(400, 400)
    with pytest.raises(ValueError, match=r"needs about [0-9.]+ GiB, more than this machine's"):
        jaxgran.evaluate(np.zeros((1, scene.n_disks), np.int8), scene, replicas=1)
    assert cli.main(["evaluate", "--sheet", "400x400", "0" * scene.n_disks]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "GiB" in err and "smaller sheet" in err, err
    # the paper's sheet and 20x24 are far from the limit (about 1 GiB of process baseline)
    assert evaluation.memory_needed(jaxgran.physical(), 250, 2) < 2 * 2 ** 30
    assert evaluation.memory_needed(sheet(20, 24), 1, 2) < 2 * 2 ** 30
