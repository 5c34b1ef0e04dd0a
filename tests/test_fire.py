"""FIRE as an `(init_fn, step_fn)` pair: stepped by hand it is `relax_fn`, its defaults follow the
stiffness, its minima are minima of the energy, and gecco2022's list is checked beyond the table."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxgran
from jaxgran import evaluation, physics
from jaxgran.evaluation import relax
from jaxgran.scene import sheet

ATOL = {"float64": 1e-13, "float32": 1e-5}  # of relaxed positions, in a differently compiled loop
GENOMES = np.vstack([np.random.default_rng(7).integers(0, 2, (3, 30)), np.zeros(30, int), np.ones(30, int)])


def assert_relaxations_equal(a: physics.Relaxation, b: physics.Relaxation):
    for name in physics.Relaxation._fields:
        np.testing.assert_array_equal(np.asarray(getattr(a, name)), np.asarray(getattr(b, name)), err_msg=name)


@pytest.mark.slow  # FIRE stepped by hand in Python: half a minute or more on 2 cores
@pytest.mark.parametrize("dtype", ["float64", "float32"])
def test_stepping_by_hand_is_relax(dtype):
    """`step_fn` in a Python loop for `n` steps is `relax_fn` capped at `n` steps, and to the end it is
    `relax_fn`, bit for bit. In a `lax.scan` that records the residuals, past the end (stopped materials
    stay put), it is `relax_fn` to rounding: XLA compiles a scan's body differently (measured: positions
    apart by 1e-21 after one step, by up to ~1e-16 at the end)."""
    scene = jaxgran.physical(dtype=dtype)
    k = physics.stiffness(GENOMES.T.astype(dtype), scene)
    init_fn, step_fn = physics.fire_fn(scene)
    step = jax.jit(step_fn)
    state = jax.jit(init_fn)(k)
    assert state.position.dtype == dtype and state.position.shape == (30, 2, len(GENOMES))
    n = 50  # fewer than any material needs (float32: 90-190 steps)
    for _ in range(n):
        state = step(state)
    capped = jax.jit(physics.relax_fn(scene.replace(fire_max_steps=n)))(k)
    assert (np.asarray(capped.steps) == n).all()
    assert_relaxations_equal(physics.relaxation(scene, state), capped)

    while np.asarray(physics.fire_running(scene, state)).any():
        state = step(state)
    full = jax.jit(physics.relax_fn(scene))(k)
    assert np.asarray(full.converged).all()
    assert_relaxations_equal(physics.relaxation(scene, state), full)

    length = int(np.asarray(full.steps).max()) + 10
    scan = jax.jit(lambda s: jax.lax.scan(lambda s, _: (step_fn(s), s.residual), s, length=length))
    last, residuals = scan(init_fn(k))
    assert residuals.shape == (length, len(GENOMES))
    scanned = physics.relaxation(scene, last)
    assert np.asarray(scanned.converged).all()
    np.testing.assert_allclose(np.asarray(scanned.position), np.asarray(full.position), rtol=0, atol=ATOL[dtype])
    np.testing.assert_array_equal(np.asarray(residuals)[np.asarray(scanned.steps), range(len(GENOMES))],
                                  np.asarray(scanned.residual))


def stiffness_scene(ratio: float) -> jaxgran.Scene:
    """k_soft = 1, k_stiff = `ratio`, default FIRE; the driven runs' dt scaled like FIRE's (`sqrt(10/ratio)`,
    below the velocity-Verlet limit); at most 10^4 FIRE steps (all converge in ~300-5000)."""
    dt = jaxgran.physical().time_step * min(1.0, np.sqrt(10 / ratio))
    return jaxgran.physical(k_stiff=float(ratio), dt=dt, fire_max_steps=10_000)


@pytest.fixture(scope="module")
def paper_all_stiff_steps():
    return relax(GENOMES[-1], jaxgran.physical())[0].steps[0]


@pytest.mark.parametrize("ratio", [1, 10, 100, 1000])
def test_default_fire_converges_to_minima_at_every_stiffness_ratio(ratio, paper_all_stiff_steps):
    """The default `fire_dt0` (~1/sqrt(k_max)) and tolerance (~k_max) relax every genome to a minimum.

    Measured: ~270-540 steps at ratios 1 and 10, ~300-1600 at 100, ~570-4900 at 1000. With the authors'
    unscaled dt0 FIRE never converges at 100 (residuals 0.4-3.5 after 10^4 steps) and reaches NaN at 1000;
    with the unscaled tolerance 1e-11 the float64 residual floor (all-stiff ~2.4e-11 at 100, mixed
    ~1e-10 at 1000) stops it. The all-stiff material is the paper's all-stiff one with every stiffness
    times `ratio/10`: with both scalings FIRE takes the same steps.
    """
    scene = stiffness_scene(ratio)
    relaxed, spectrum = relax(GENOMES, scene)
    assert relaxed.converged.all(), (relaxed.steps, relaxed.residual)
    assert relaxed.steps[-1] == paper_all_stiff_steps
    assert spectrum.minimum.all()
    # the residual again, independently: -grad of the energy over every pair (jax-md soft_sphere)
    k = physics.stiffness(GENOMES.T.astype(float), scene)
    first = physics.batch_first(k)
    gradient = jax.jit(jax.vmap(jax.grad(physics.energy_fn(scene))))(jnp.asarray(relaxed.position), first)
    residual = np.abs(np.asarray(gradient)).sum(axis=(1, 2))
    np.testing.assert_allclose(residual, relaxed.residual, rtol=0.02)
    assert (residual < 1.02 * scene.fire_tol).all(), residual


def test_default_fire_step_is_the_authors_at_their_stiffnesses():
    """dt0 = 0.01*D*sqrt(10/11) and tolerance 1e-11 exactly at k_soft = 1, k_stiff = 10; scaled with k_max."""
    paper = jaxgran.physical()
    assert paper.fire_dt_initial == 0.01 * paper.diameter * np.sqrt(10 / 11) and paper.fire_tol == 1e-11
    stiff = stiffness_scene(1000)
    np.testing.assert_allclose(stiff.fire_dt_initial, paper.fire_dt_initial / 10, rtol=1e-15)
    np.testing.assert_allclose(stiff.fire_tol, 100 * paper.fire_tol, rtol=1e-15)
    assert stiff.replace(fire_dt0=1e-3).fire_dt_initial == 1e-3


def test_an_unproven_relaxation_climbs_the_wider_tables(monkeypatch):
    """The paper's sheet, physical model: genomes 96 and 2068 of `default_rng(5)`'s 4000 (found among
    them: 31 are unproven over the lattice bonds, 2 of those over two shells) are relaxed again over two
    lattice shells, and 2068, unproven there too, over three, as `evaluation.wider_tables` orders, and
    never over all pairs. Each result is that table's relaxation bit for bit; on this sheet that is also
    the all-pairs one (measured: a pair off the table adds exact zeros to the same sums)."""
    genomes = np.random.default_rng(5).integers(0, 2, (4000, 30))[[96, 2068]]
    scene = jaxgran.physical()
    over = {shells: relax(genomes, scene.replace(candidate_shells=shells))[0] for shells in (2, 3, None)}
    calls, relax_batch = [], evaluation._relax_batch

    def recorded(s, mass, sc, n_devices):  # each call's materials and table
        calls.append((len(s), sc.candidate_shells))
        return relax_batch(s, mass, sc, n_devices)

    monkeypatch.setattr(evaluation, "_relax_batch", recorded)
    out = relax(genomes, scene)[0]
    size = evaluation.per_device(evaluation.RELAX_CHUNK, scene) * jax.local_device_count()  # a call's, padded
    assert calls == [(size, 1), (size, 2), (size, 3)], calls
    assert out.unproven.all() and over[2].unproven.tolist() == [False, True] and not over[3].unproven.any()
    for i, shells in enumerate((2, 3)):
        for name in ("position", "converged", "steps", "residual"):
            np.testing.assert_array_equal(getattr(out, name)[i], getattr(over[shells], name)[i], err_msg=name)
            np.testing.assert_array_equal(getattr(out, name)[i], getattr(over[None], name)[i], err_msg=name)


@pytest.mark.slow  # FIRE over all pairs: half a minute or more on 2 cores
def test_gecco2022_list_beyond_the_lattice_bonds_is_checked():
    """With `verlet_cutoff*D` past the second neighbours (`sqrt(3)*d0`, cutoff 1.64), the authors' FIRE list
    holds pairs outside the lattice bonds: FIRE over the bonds reports every material `unproven`, and
    `relax` relaxes them again over wider tables until one is proven, so its result is the all-pairs
    emulation's, bit for bit (a pair off the authors' list feels no force). The two
    genomes (found among 4000 random ones) are rearranged until second neighbours touch: without the
    all-pairs re-run their relaxed positions would be off by ~0.1."""
    genomes = np.array([[int(c) for c in g] for g in ("111011101101001101011111001111",
                                                      "110010101111011111111111011001")])
    genomes = np.vstack([genomes, GENOMES[:2]])
    scene = jaxgran.gecco2022(verlet_cutoff=1.8)
    checked = relax(genomes, scene)[0]
    exact = relax(genomes, scene.replace(candidate_shells=None))[0]
    assert checked.unproven.all() and not exact.unproven.any()
    assert_relaxations_equal(checked._replace(unproven=exact.unproven), exact)
    bonds_only = physics.relax_fn(scene)(physics.stiffness(genomes.T.astype(float), scene))
    missed = np.abs(physics.batch_first(np.asarray(bonds_only.position)) - exact.position).max(axis=(1, 2))
    assert (missed[:2] > 0.05).all(), missed
    # the check is that of the list's build: no pair outside the bonds is that close below 1.64
    k = physics.stiffness(GENOMES.T.astype(float), scene)
    for cutoff, outside in ((1.2, False), (1.6, False), (1.7, True)):
        state = physics.fire_fn(scene.replace(verlet_cutoff=cutoff))[0](k)
        assert (np.asarray(state.contacts.unproven) == outside).all(), cutoff


def test_fire_tolerance_per_disk_keeps_its_meaning_as_the_sheet_grows():
    """FIRE's default tolerance is the authors' L1 1e-11 on their 30 disks, scaled by `n_disks/30`
    ("per_disk"): on their sheet it is their tolerance exactly; the old rule ("sum", 1e-11 for the whole
    sheet) stays available. On a 12x10 sheet the per-disk tolerance (4x looser in total) relaxes to the
    positions that the 4x tighter total reaches, within 1e-11 D."""
    paper = jaxgran.physical()
    assert paper.fire_tol == paper.replace(fire_tolerance_rule="sum").fire_tol == 1e-11
    big = sheet(12, 10)
    assert big.fire_tol == pytest.approx(4e-11, rel=1e-15) and big.replace(fire_tolerance_rule="sum").fire_tol == 1e-11
    genomes = np.random.default_rng(0).integers(0, 2, (3, big.n_disks))
    per_disk, _ = relax(genomes, big)
    total, _ = relax(genomes, big.replace(fire_tolerance_rule="sum"))
    assert np.asarray(per_disk.converged).all() and np.asarray(total.converged).all()
    assert (np.asarray(per_disk.residual) < 4e-11).all() and (np.asarray(total.residual) < 1e-11).all()
    np.testing.assert_allclose(per_disk.position, total.position, rtol=0, atol=1e-11 * big.diameter)
    with pytest.raises(ValueError, match="fire_tolerance_rule must be one of"):
        paper.replace(fire_tolerance_rule="mean")
