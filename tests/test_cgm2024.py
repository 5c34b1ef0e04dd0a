"""The gradient paper's crystal, preset `cgm2024` (CGM-Torch, arXiv 2404.04825; docs/protocol.md, "CGM-Torch
2024"): its boxed hexagonal sheet against the authors' `XY_init` and the spec's formulas worked by hand, the
Hertzian contact law and the walls on four sides against plain numpy, bad settings refused in one line,
and a few materials evaluated."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax_md import energy as jax_md_energy

import jaxgran
import jaxgran.__main__ as main
from jaxgran import contacts, evaluation, materials, physics
from jaxgran.scene import Scene

SCENE = jaxgran.preset("cgm2024")


def authors_sites(n_x=10, n_y=11, d=0.1):
    """CGM-Torch's `VariableStiffnessParticles.XY_init` (hex lattice, no padding), transcribed: rows
    `i_row = 1..n_y`, odd rows `n_x` disks from `d/2`, even rows `n_x - 1` from `d`."""
    x, y = [], []
    for i_row in range(1, n_y + 1):
        cols = range(1, n_x + 1) if i_row % 2 == 1 else range(1, n_x)
        for i_col in cols:
            x.append((i_col - 1) * d + (0.5 * d if i_row % 2 == 1 else d))
            y.append((i_row - 1) * np.sqrt(3) / 2 * d + 0.5 * d)
    return np.stack([x, y], 1)


def test_the_sheet_is_theirs():
    """105 disks in 11 rows of 10, 9, 10, ... numbered row by row from the bottom, as their `XY_init`
    places them; box `Lx = 1`, `Ly = 10*sqrt(3)/2*0.1 + 0.1`; the diameter grown by dphi = 0.1; the ports
    their 0-based disks 19, 76 (first disks of rows 3 and 9, 1-based) and 56 (last of row 6)."""
    sites = contacts.lattice(SCENE)
    assert SCENE.n_disks == len(sites) == 105
    np.testing.assert_allclose(sites, authors_sites(), atol=1e-15, rtol=0)
    _, counts = np.unique(np.round(sites[:, 1], 12), return_counts=True)
    assert counts.tolist() == [10, 9] * 5 + [10]
    ly = 10 * math.sqrt(3) / 2 * 0.1 + 0.1  # 0.96602540...
    assert SCENE.box == pytest.approx((1.0, ly), abs=1e-15)
    phi0 = 105 * math.pi * 0.1 ** 2 / 4 / (1.0 * ly)  # 0.85373...
    assert SCENE.diameter == pytest.approx(0.1 * math.sqrt(1 + 0.1 / phi0), abs=1e-15)
    assert SCENE.diameter == pytest.approx(0.105695, abs=1e-6)  # the spec's "about 0.1057"
    h = math.sqrt(3) / 2 * 0.1
    np.testing.assert_allclose(sites[[0, 9, 10, 18, 19, 56, 76, 104]],
                               [[0.05, 0.05], [0.95, 0.05], [0.1, h + 0.05], [0.9, h + 0.05], [0.05, 2 * h + 0.05],
                                [0.9, 5 * h + 0.05], [0.05, 8 * h + 0.05], [0.95, 10 * h + 0.05]], atol=1e-15)
    assert (SCENE.input_disks, SCENE.output_disk) == ((19, 76), 56)
    # every row ends d0/2 from the x walls, and the lattice is d0/2 from the y walls
    assert sites[:, 0].min() == pytest.approx(0.05) and sites[:, 0].max() == pytest.approx(0.95)
    assert sites[:, 1].min() == pytest.approx(0.05) and ly - sites[:, 1].max() == pytest.approx(0.05)


def numpy_energy_forces(r, k, scene):
    """Plain numpy: `U = sum (k_ij/alpha) o^alpha`, `o = 1 - r/D` over every overlapping pair (no periodic
    image) and `(k_w/alpha) (1 - d/(D/2))^alpha` for each of the four walls, with its forces `-grad U`."""
    alpha, d, (lx, ly), kw = scene.contact_exponent, scene.diameter, scene.box, scene.wall_stiffness
    n = len(r)
    ki, kj = k[:, None], k[None, :]
    kij = np.where(np.abs(ki - kj) < 1e-3, ki, ki * kj / (ki + kj))  # their rule, equal within 1e-3
    sep = r[:, None] - r[None, :]
    dist = np.hypot(sep[..., 0], sep[..., 1]) + np.eye(n)
    o = np.where(~np.eye(n, dtype=bool) & (dist < d), 1 - dist / d, 0.0)
    u = 0.5 * np.sum(kij / alpha * o ** alpha)
    f = np.sum((kij * o ** (alpha - 1) / d / dist)[..., None] * sep, axis=1)
    for axis, length in ((0, lx), (1, ly)):
        low, high = np.maximum(1 - 2 * r[:, axis] / d, 0), np.maximum(1 - 2 * (length - r[:, axis]) / d, 0)
        u += np.sum(kw / alpha * (low ** alpha + high ** alpha))
        f[:, axis] += 2 * kw / d * (low ** (alpha - 1) - high ** (alpha - 1))
    return u, f


@pytest.mark.slow
def test_hertzian_contacts_and_four_walls_against_numpy():
    """A disordered sheet (contacts open and closed, disks pushed into all four walls): energy, its
    gradient and the written-out forces (plain and in offsets from a rest state) all equal the numpy
    transcription of the Hertzian law; the pair law is jax-md's soft_sphere at alpha 2.5."""
    rng = np.random.default_rng(0)
    k = 1 + 9 * rng.random(105)
    r = contacts.lattice(SCENE) + rng.normal(0, 0.006, (105, 2))
    u_ref, f_ref = numpy_energy_forces(r, k, SCENE)
    stiff = physics.stiffness(jnp.asarray((k - 1) / 9), SCENE)
    energy = physics.energy_fn(SCENE)
    assert float(energy(jnp.asarray(r), stiff)) == pytest.approx(u_ref, rel=1e-12)
    np.testing.assert_allclose(-jax.grad(energy)(jnp.asarray(r), stiff), f_ref, atol=1e-11 * np.abs(f_ref).max())
    table = contacts.all_pairs(105)
    kp = physics.pair_stiffness(stiff, table)
    forces = physics.force_fn(SCENE, table)
    np.testing.assert_allclose(forces(jnp.asarray(r), kp, stiff.wall), f_ref, atol=1e-11 * np.abs(f_ref).max())
    origin = contacts.lattice(SCENE)[..., None]
    frame = contacts.offset_frame(SCENE, origin, table, contacts.unlisted_pairs(SCENE, table), jnp.float64)
    offsets = forces(jnp.asarray(r[..., None] - origin), kp[:, None], stiff.wall[:, None], frame=frame)[..., 0]
    np.testing.assert_allclose(offsets, f_ref, atol=1e-11 * np.abs(f_ref).max())
    o = 0.04  # one pair: (k/alpha) o^alpha, jax-md's form
    assert float(jax_md_energy.soft_sphere(jnp.asarray([(1 - o) * 0.1]), 0.1, 3.0, np.float64(2.5))[0]) == \
        pytest.approx(3.0 / 2.5 * o ** 2.5, rel=1e-12)


def test_a_disk_pushed_into_an_x_wall_feels_it():
    """Disk 0 moved to x = 0.04 (left wall) and disk 9 to x = 0.96 (right wall), one pair apart computed: the
    force is `2 k_w o^1.5 / D` out of the wall, `o = 1 - 0.08/D`, with k_w = 1 whatever the disk's
    stiffness; the periodic sheet has no x walls."""
    r = contacts.lattice(SCENE).copy()
    r[0, 0], r[9, 0] = 0.04, 0.96
    none = contacts.pair_table(np.array([[40, 60]]), 105)  # two disks far apart: no pair force
    stiff = physics.stiffness(jnp.ones(105), SCENE)  # every disk k = 10; the wall stays 1
    f = np.asarray(physics.force_fn(SCENE, none)(jnp.asarray(r), jnp.ones(1), stiff.wall))
    d = SCENE.diameter
    push = 2 * 1.0 * (1 - 0.08 / d) ** 1.5 / d  # 2.2e-2 ... a Hertzian wall
    assert f[0, 0] == pytest.approx(push, rel=1e-13) and f[9, 0] == pytest.approx(-push, rel=1e-13)
    bottom_top = 2 * (1 - 0.1 / d) ** 1.5 / d  # rows 0 and 10 sit d0/2 from the y walls
    assert f[0, 1] == pytest.approx(bottom_top, rel=1e-13) and f[104, 1] == pytest.approx(-bottom_top, rel=1e-13)
    assert np.all(f[50, :] == 0)  # a disk inside feels no wall
    periodic = jaxgran.physical()
    x = contacts.lattice(periodic).copy()
    x[0, 0] = -0.04  # past x = 0: nothing there in a periodic sheet
    k = physics.stiffness(jnp.zeros(30), periodic)
    none = contacts.pair_table(np.array([[10, 20]]), 30)
    f = physics.force_fn(periodic, none)(jnp.asarray(x), jnp.ones(1), k.wall)
    assert float(f[0, 0]) == 0.0


@pytest.mark.parametrize("changes,words", [
    (dict(lattice="square"), ["lattice", "periodic", "boxed"]),
    (dict(contact_exponent=1.5), ["contact_exponent", ">= 2"]),
    (dict(wall_stiffness=0.0), ["wall_stiffness", "> 0"]),
    (dict(dt=0.05), ["dt", "stability"]),
])
def test_bad_settings_are_refused_in_one_line(changes, words):
    with pytest.raises(ValueError) as error:
        jaxgran.preset("cgm2024", **changes)
    message = str(error.value)
    assert len(message.splitlines()) == 1 and all(w in message for w in words), message


@pytest.mark.parametrize("value", ["0.5", "10.5", "nan"])
def test_stiffness_outside_k_range_is_refused_before_any_work(monkeypatch, capsys, value):
    """K outside [0, 1] is a stiffness outside [1, 10]: refused on the command line in one line."""
    def refuse(*args, **kwargs):
        raise AssertionError("the command simulated before refusing")

    monkeypatch.setattr(evaluation, "evaluate", refuse)
    monkeypatch.setattr(evaluation, "relax", refuse)
    k = ",".join(["5"] * 104 + [value])
    assert main.main(["evaluate", "--preset", "cgm2024", "--stiffness", k]) == 2
    out, err = capsys.readouterr()
    assert out == "" and len(err.strip().splitlines()) == 1 and "[1, 10]" in err and "K" in err, err


def test_defaults_keep_the_periodic_harmonic_sheet():
    """The new fields' defaults are the paper's sheet: periodic, harmonic, walls of each disk's stiffness."""
    s = Scene()
    assert (s.lattice, s.contact_exponent, s.wall_stiffness, s.n_disks, s.wall_axes) == ("periodic", 2.0, None, 30, (1,))
    k = physics.stiffness(jnp.asarray([0.0, 1.0] * 15), s)
    np.testing.assert_array_equal(k.wall, [1.0, 10.0] * 15)


def _evaluated(scene, replicas=2):
    rng = np.random.default_rng(2024)
    stiffness = 1 + 9 * np.vstack([np.full(105, 0.5), rng.random((2, 105))])  # K: uniform-01 start, 2 random
    return evaluation.evaluate(materials.Materials(stiffness), scene, replicas=replicas)


def test_the_preset_evaluates_a_few_materials():
    """K = 0.5 everywhere (their start) and two random materials, on a record shortened to 1000 steps
    (window 500): FIRE converges, every gain is finite and positive, every run proven over the lattice
    shells, and the materials are valid. The sheet is symmetric about its middle row (rows i and 10 - i;
    disks 19 and 76 mirror images, 56 on the mirror), so a uniform material has G01 = G10."""
    e = _evaluated(SCENE.replace(steps=1000, record_start=500))
    assert e.relaxation.converged.all() and (e.relaxation.steps < SCENE.fire_max_steps).all()
    assert np.isfinite(e.gains).all() and (e.gains > 0).all() and e.valid.all() and not e.retried.any()
    assert np.isfinite(e.andness).all() and e.gains.shape == (3, 1, 3)
    assert e.gains[0, 0, 0] == pytest.approx(e.gains[0, 0, 1], rel=1e-9)  # measured: 0.0629252 both
    assert abs(e.gains[1, 0, 0] - e.gains[1, 0, 1]) > 1e-3  # a random material is not symmetric


@pytest.mark.slow  # the full protocol: 6000 steps per case, over lattice shells and over all pairs
def test_the_full_protocol_and_the_guard_equal_all_pairs():
    """The preset's own protocol on the same three materials: valid, finite, and the lattice-shell
    search with its proof gives the gains of all 5460 pairs (to rounding)."""
    guarded, exact = _evaluated(SCENE, replicas=1), _evaluated(SCENE.replace(candidate_shells=None), replicas=1)
    assert guarded.valid.all() and guarded.relaxation.converged.all()
    np.testing.assert_allclose(guarded.gains, exact.gains, rtol=1e-9)
