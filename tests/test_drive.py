"""The driven run as functions of a state (`physics.drive`, `physics.drive_loop`), its phase tables,
initial offsets, the offset frame that lets float32 resolve small motion, and the contact proofs linear
in the disks.

Provenance of the constants: "regular" runs are those of the uniform genomes (all soft, all stiff),
which are not chaotic, so two float64 paths that differ in rounding only agree to 1e-13 there (measured
4e-14 at the paper's amplitude; bound 1e-12); the float32 bounds are the goals of the offset frame,
measured with a margin (in each test); the genomes are `conftest.random_genomes`.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxgran
from jaxgran import contacts, evaluation, materials, measurement, physics
from jaxgran.scene import sheet
from numpy_reference import numpy_driven_run

UNIFORM = np.array([[0] * 30, [1] * 30])


def runs(scene, genomes, relaxed_in=None):
    """The sequential plan's runs of `genomes` (`[N, 2, R]`-style batch, R = 6 per genome): relaxed
    positions (float64 FIRE of `relaxed_in`, default `scene`), stiffness, tones, amplitudes, bins, and
    the interpolation fractions."""
    relaxed, _ = evaluation.relax(genomes, relaxed_in or scene)
    plan = measurement.drive_plan(scene)
    t = len(plan.w)
    r0 = np.repeat(physics.batch_last(relaxed.position), t, axis=-1)
    k = physics.stiffness(np.repeat(np.asarray(genomes).T, t, axis=-1).astype(scene.dtype), scene)
    tile = lambda a: np.tile(a.T, (1, len(genomes)))
    return r0, k, tile(plan.w), tile(plan.amplitudes), tile(plan.bin0), tile(plan.fraction)


def outputs(result, fraction, scene):
    """The interpolated output spectrum `[R]` of each run of a single-tone `DriveResult`."""
    magnitude = np.abs(np.asarray(result.bins, complex)) / scene.window  # [F, 2, R]
    return (magnitude[:, 0] + (magnitude[:, 1] - magnitude[:, 0]) * fraction)[0]


# ---- the driven run as init/step ------------------------------------------------------------------
def test_stepping_by_hand_equals_drive_fn(short):
    """`drive`'s functions in a hand-written `lax.scan` (direct `sin` drive, the guard closed every
    `guard_interval` steps) give `drive_fn`'s run with direct phases, to rounding (regular runs)."""
    scene = short.replace(steps=1000, record_start=500)
    r0, k, w, amplitudes, bin0, _ = runs(scene, UNIFORM)
    reference = jax.jit(physics.drive_fn(scene, direct_phases=True))(r0, k, w, amplitudes, bin0)

    @jax.jit
    def by_hand(r0, k, w, amplitudes):
        init_fn, step_fn, close_fn = physics.drive(scene, r0, k, amplitudes)

        def step(state, n):
            state = step_fn(state, jnp.sum(jnp.sin(w * n * scene.time_step), axis=0))
            return jax.lax.cond((n + 1) % scene.guard_interval == 0, close_fn, lambda s: s, state), None

        return jax.lax.scan(step, init_fn(), jnp.arange(scene.steps))[0]

    state = by_hand(r0, k, w, amplitudes)
    np.testing.assert_allclose(r0 + state.position, reference.position, rtol=0, atol=1e-15)
    np.testing.assert_allclose(state.velocity, reference.velocity, rtol=1e-12, atol=1e-18)
    np.testing.assert_array_equal(state.contacts.unproven, reference.contacts.unproven)


@pytest.mark.slow
def test_segments_by_hand_follow_the_numpy_reference():
    """`drive_loop`'s `(init_fn, segment_fn)` stepped segment by segment in a Python loop (each segment
    jitted): the output disk's trace is the NumPy reference run's and the DFT sums are `np.fft.fft` of its
    displacement at each tone's two bins; the proof holds on this regular run, so the checkpoint follows
    the run to its end. Tolerances: the trace as `tests/test_physics.py`'s (~1e3 ulps of O(0.5)), the sums
    400 such terms."""
    scene = jaxgran.physical(steps=400, record_start=0, frequencies=(10.0,))
    genome = np.random.default_rng(11).integers(0, 2, 30)
    r0 = evaluation.relax(genome[None], scene)[0].position[0]
    amplitudes, bin0 = np.full(2, scene.amplitude), np.array([measurement.frequency_bins(scene, 10.0)[0]])
    init_fn, segment_fn = physics.drive_loop(scene, r0, physics.stiffness(genome.astype(float), scene),
                                             np.array([10.0]), amplitudes, bin0, record=True)
    segment_fn = jax.jit(segment_fn, static_argnums=(2, 3))
    loop, traces = init_fn(), []
    for n0 in range(0, scene.steps, scene.guard_interval):
        loop, trace = segment_fn(loop, n0, scene.guard_interval, True)
        traces.append(trace)
    reference = numpy_driven_run(r0, genome, scene, 10.0, amplitudes, scene.steps)
    np.testing.assert_allclose(np.concatenate(traces), reference, atol=1e-13)
    spectrum = np.fft.fft(reference - r0[scene.output_disk, 0])[[bin0[0], bin0[0] + 1]]
    sums = np.asarray(loop.sums[0, :, 0] + 1j * loop.sums[0, :, 1])
    np.testing.assert_allclose(sums, spectrum, rtol=0, atol=400 * 1e-13)
    assert not loop.state.contacts.unproven and int(loop.proven.step) == scene.steps
    np.testing.assert_array_equal(loop.proven.position, loop.state.position)


def test_initial_offset(short):
    """`u0`: None and zeros give the same run bit for bit, and so does an offset of the input disks
    only (they are prescribed); an offset of the other disks changes the run."""
    scene = short.replace(steps=1000, record_start=500)
    r0, k, w, amplitudes, bin0, _ = runs(scene, UNIFORM[:1])
    run = jax.jit(physics.drive_fn(scene))
    plain = run(r0, k, w, amplitudes, bin0)
    u0 = np.zeros_like(r0)
    inputs_only = u0 + 1e-3 * np.isin(np.arange(30), scene.input_disks)[:, None, None]
    for name, result in (("zeros", run(r0, k, w, amplitudes, bin0, u0)),
                         ("inputs only", run(r0, k, w, amplitudes, bin0, inputs_only))):
        for field in ("bins", "position", "velocity"):
            np.testing.assert_array_equal(getattr(result, field), getattr(plain, field), err_msg=f"{name}: {field}")
    moved = u0.copy()
    moved[scene.output_disk, 0] = 1e-4 * scene.diameter
    jittered = run(r0, k, w, amplitudes, bin0, moved)
    assert np.abs(np.asarray(jittered.bins) - np.asarray(plain.bins)).max() > 0


def test_phase_tables_equal_direct_phases(short):
    """Tabulated phases (`sin(a + b) = sin a cos b + cos a sin b` from each segment's start) against sin
    and cos of every step's phase: the same DFT bins, end states and records to rounding on regular
    runs (over the 1500-step window; no drift: the tables' error does not grow with the step)."""
    r0, k, w, amplitudes, bin0, _ = runs(short, UNIFORM)
    tables, direct = (jax.jit(physics.drive_fn(short, record=True, direct_phases=d))(r0, k, w, amplitudes, bin0)
                      for d in (False, True))
    np.testing.assert_allclose(tables.bins, direct.bins, rtol=1e-12, atol=0)
    np.testing.assert_allclose(tables.record, direct.record, rtol=0, atol=1e-12 * np.abs(direct.record).max())
    np.testing.assert_allclose(tables.velocity, direct.velocity, rtol=0, atol=1e-12 * np.abs(direct.velocity).max())


@pytest.mark.slow
def test_offsets_agree_with_absolute_positions_in_float64():
    """float64: forces from offsets and exact rest separations against the plain path (absolute positions):
    the gains of regular runs agree to 1e-12 at the paper's amplitude over its whole protocol."""
    scene = jaxgran.physical()
    r0, k, w, amplitudes, bin0, fraction = runs(scene, UNIFORM)
    offsets, plain = (outputs(jax.jit(physics.drive_fn(scene, offsets=o))(r0, k, w, amplitudes, bin0), fraction, scene)
                      for o in (True, False))
    np.testing.assert_allclose(offsets, plain, rtol=1e-12)


@pytest.mark.slow  # driven runs in three float types: half a minute or more on 2 cores
def test_float32_resolves_small_drives(short, random_genomes):
    """Drive amplitude 1e-5 (1e-4 D): float32 against float64 from the same (float64) relaxed state.
    The offset frame keeps the gains within 1e-4 (median) and 1e-2 (worst) of float64 (measured here on
    24 runs of `short`: 8e-6 and 6e-5; on 96 runs of the full protocol 7e-6 and 6e-5), and every run is
    `resolved`. Absolute float32 positions (`offsets=False`) are at least 3x worse (measured 14x: 1e-4
    and 1e-3). At amplitude 1e-9 float32 resolves no run's output (float64 does)."""
    small = short.replace(amplitude=1e-5)
    genomes = np.vstack([UNIFORM, random_genomes[:2]])
    r0, _, w, amplitudes, bin0, fraction = runs(small, genomes)
    s = np.repeat(genomes.T, 6, axis=-1).astype(float)
    gains = {}
    for name, scene, kw in (("float64", small, {}), ("float32", small.replace(dtype="float32"), {}),
                            ("plain float32", small.replace(dtype="float32"), {"offsets": False})):
        result = jax.jit(physics.drive_fn(scene, **kw))(r0, physics.stiffness(s.astype(scene.dtype), scene), w,
                                                       amplitudes, bin0)
        assert np.asarray(result.resolved).all() and np.asarray(result.finite).all(), name
        gains[name] = outputs(result, fraction, small)
    error = lambda name: np.abs(gains[name] / gains["float64"] - 1)
    assert np.median(error("float32")) < 1e-4 and error("float32").max() < 1e-2, error("float32")
    assert np.median(error("plain float32")) > 3 * np.median(error("float32"))

    tiny = short.replace(amplitude=1e-9)
    for dtype, resolved in (("float32", False), ("float64", True)):
        scene = tiny.replace(dtype=dtype)
        result = jax.jit(physics.drive_fn(scene))(r0[..., :6], physics.stiffness(s[:, :6].astype(dtype), scene),
                                                  w[:, :6], amplitudes[:, :6] * 1e-4, bin0[:, :6])
        assert (np.asarray(result.resolved) == resolved).all(), dtype


# ---- proofs linear in the disks ------------------------------------------------------------------
@pytest.mark.parametrize("rows, cols", [(5, 6), (20, 24)])
def test_unlisted_pairs_are_linear_in_the_disks(rows, cols):
    """The pairs checked one by one grow like N, the rest are proven by one bound; `exact=True` lists
    every unlisted pair. Every unlisted pair beyond the listed ones is at least `reach` apart on the
    lattice, and the bound leaves each disk at least D/2 to move."""
    scene = sheet(rows, cols)
    table = contacts.candidate_pairs(scene)
    n = scene.n_disks
    linear, exact = contacts.unlisted_pairs(scene, table), contacts.unlisted_pairs(scene, table, exact=True)
    assert len(linear.i) <= 6 * n and len(exact.i) == n * (n - 1) // 2 - len(table.i) and exact.reach == np.inf
    listed = {*zip(table.i.tolist(), table.j.tolist()), *zip(linear.i.tolist(), linear.j.tolist())}
    far = np.array([(a, b) for a, b in zip(exact.i.tolist(), exact.j.tolist()) if (a, b) not in listed])
    distance = contacts.pair_distances(scene, contacts.lattice(scene)[..., None], contacts.pair_table(far, n))
    np.testing.assert_allclose(np.min(distance), linear.reach)
    assert (linear.reach - scene.diameter) / 2 >= scene.diameter / 2


def proofs(scene, r, max_move):
    """`unproven [*B]` of `close_segment` from positions `r [N, 2, *B]` with moves `max_move [N, *B]`:
    (linear, exact)."""
    table = contacts.candidate_pairs(scene)
    record = contacts.contacts_at(scene, r, table)._replace(max_move2=max_move ** 2)
    others = (contacts.unlisted_pairs(scene, table, exact) for exact in (False, True))
    return tuple(np.asarray(contacts.close_segment(scene, o, record, r).unproven) for o in others)


def test_linear_proof_implies_the_exact_one():
    """On random sheets (disks up to 0.3 D from their sites, moves up to 0.1 D) the linear proof never
    proves what the all-pairs one cannot, and it flags a contact beyond the lattice bonds, of a listed
    pair and of a far one alike. It is conservative where a disk strays past its budget with no contact."""
    scene = jaxgran.physical()
    rng = np.random.default_rng(0)
    spread = np.geomspace(1e-3, 0.3, 400) * scene.diameter
    r = contacts.lattice(scene)[..., None] + rng.normal(0, 1, (30, 2, 400)) * spread
    max_move = rng.uniform(0, 0.1, (30, 400)) * scene.diameter
    linear, exact = proofs(scene, r, max_move)
    assert not (exact & ~linear).any() and exact.any() and (~linear).any()
    sites = contacts.lattice(scene)
    near, far = sites.copy(), sites.copy()
    near[7] = sites[0] + [0.0, 0.9 * scene.diameter]  # disks 0 and 7 are second neighbours
    far[14] = sites[0] + [0.0, 0.9 * scene.diameter]  # disks 0 and 14 are farther apart on the lattice
    stray = sites.copy()  # two disks 0.8 D from their sites, toward a bonded neighbour: no new contact
    stray[8, 0] += 0.8 * scene.diameter
    stray[27, 0] -= 0.8 * scene.diameter
    r = np.stack([near, far, stray], axis=-1)
    linear, exact = proofs(scene, r, np.zeros((30, 3)))
    assert linear.tolist() == [True, True, True] and exact.tolist() == [True, True, False]


def test_gecco2022_list_check_covers_the_exact_one():
    """gecco2022: a pair outside the table on the authors' list (closer than 1.2 D) is flagged by the
    linear check wherever the all-pairs check flags it."""
    scene = jaxgran.gecco2022()
    table = contacts.candidate_pairs(scene)
    rng = np.random.default_rng(1)
    spread = np.geomspace(1e-3, 0.3, 400) * scene.diameter
    r = contacts.lattice(scene)[..., None] + rng.normal(0, 1, (30, 2, 400)) * spread
    linear, exact = (np.asarray(contacts.contacts_at(scene, r, table, contacts.unlisted_pairs(scene, table, e)).unproven)
                     for e in (False, True))
    assert not (exact & ~linear).any() and exact.any() and (~exact).any()


@pytest.mark.slow
@pytest.mark.parametrize("changes", [{"dphi": 0.2}, {"amplitude": 0.03, "guard_interval": 500}],
                         ids=["FIRE rearranges", "coarse guard"])
def test_unproven_runs_fall_back_to_all_pairs(short, random_genomes, changes):
    """Sheets where contacts beyond the lattice bonds form (dphi = 0.2: FIRE rearranges the disks,
    `tests/test_references.py`) or where the proof is loose (a strong drive, one proof every 500
    steps): some runs are unproven and re-run with all pairs, and from the same relaxed states the
    guarded runs give the all-pairs numbers (proven runs sum the same forces with zeros between)."""
    scene = short.replace(**changes)
    relaxed, _ = evaluation.relax(random_genomes, scene)
    plan = measurement.drive_plan(scene)
    m = materials.validate(random_genomes, scene)
    guarded = evaluation.drive(m, relaxed.position, plan, scene)
    exact = evaluation.drive(m, relaxed.position, plan, scene.replace(candidate_shells=None))
    assert guarded.retried.any() and not exact.retried.any()
    np.testing.assert_allclose(guarded.bins, exact.bins, rtol=1e-12, atol=0)


@pytest.mark.slow
@pytest.mark.parametrize("preset", ["physical", "gecco2022"])
def test_resumed_run_equals_the_run_from_the_start(preset, random_genomes):
    """A run resumed over all pairs from the checkpoint its lattice-bond pass proved (`DriveResult.proven`)
    is the all-pairs run from the start, bit for bit (bins, end state, list rebuilds), at every step
    where it resumes; a batch resumes each run at its own step. A strong drive (0.03 D) leaves contacts
    beyond the lattice bonds in some runs, at a few hundred to a few thousand steps."""
    scene = getattr(jaxgran, preset)(steps=3000, record_start=1500, amplitude=0.03)
    r0, k, w, amplitudes, bin0, _ = runs(scene, random_genomes)
    lattice = jax.jit(physics.drive_fn(scene))(r0, k, w, amplitudes, bin0)
    exact = physics.drive_fn(scene.replace(candidate_shells=None))
    start = jax.jit(exact)(r0, k, w, amplitudes, bin0)
    resumed = jax.jit(exact)(r0, k, w, amplitudes, bin0, resume=lattice.proven)
    unproven, step = np.asarray(lattice.contacts.unproven), np.asarray(lattice.proven.step)
    assert 0 < unproven.sum() < len(unproven) and (step[~unproven] == scene.steps).all()
    assert len(np.unique(step[unproven])) > 2 and (0 < step[unproven]).any()
    for a, b in [(start.bins, resumed.bins), (start.position, resumed.position), (start.velocity, resumed.velocity),
                 (start.contacts.rebuilds, resumed.contacts.rebuilds)]:
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    with pytest.raises(ValueError, match="resume"):
        physics.drive_fn(scene, record=True)(r0, k, w, amplitudes, bin0, resume=lattice.proven)


@pytest.mark.slow
def test_resumed_reruns_keep_the_numbers(short, random_genomes, monkeypatch):
    """`evaluation.drive`'s cascade of re-runs gives the same numbers bit for bit whether each re-run
    resumes from its last proven guard segment (`RESUME_RERUNS`, the default) or starts again."""
    scene = short.replace(amplitude=0.03)
    relaxed, _ = evaluation.relax(random_genomes, scene)
    plan, m = measurement.drive_plan(scene), materials.validate(random_genomes, scene)
    resumed = evaluation.drive(m, relaxed.position, plan, scene)
    monkeypatch.setattr(evaluation, "RESUME_RERUNS", False)
    again = evaluation.drive(m, relaxed.position, plan, scene)
    assert resumed.retried.any()
    for a, b in zip(resumed, again):
        np.testing.assert_array_equal(a, b)
