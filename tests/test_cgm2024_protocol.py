"""The gradient paper's protocol (`jaxgran.search.runs.cgm2024`): bad settings refused in one line before
any work, the loss and the target as train.py defines them (hand-computed sums, an independent NumPy
run), MultiStepLR's learning rate at the milestones as torch steps it (once per epoch), the gradient
against central differences (float64), and one seed's run resumed equal to an uninterrupted one.

Provenance of the constants: the tiny scene (a 3 x 4 sheet, the smooth pair table, w = 15, A = 1e-3)
and its windows (2 of 60 steps, loss from step 40) are arbitrary and small; rtol 1e-9 where the same
float64 numbers come by another path; the finite-difference steps bracket truncation against rounding
as in tests/test_relax.py (best of 1e-5, 1e-6 within 1e-5: measured 2e-6 .. 5e-7 at writing)."""

import math
import os
import shutil

import jax
import numpy as np
import pytest

import jaxgran
from jaxgran import measurement
from jaxgran.search.runs import budgeted, cgm2024, gradients_page, run_folder

from numpy_reference import numpy_forces

TINY_SCENE = dict(rows=3, cols=4, input_disks=[1, 2], output_disk=10, frequencies=[15.0], amplitude=1e-3,
                  steps=1000, record_start=500)
TINY_PROTOCOL = dict(steps=120, window=60, measured_from=40, remat=20)
TINY = dict(preset="physical", scene=TINY_SCENE, protocol=TINY_PROTOCOL)


@pytest.fixture(scope="module")
def tiny():
    config = cgm2024.default_config(**TINY)
    return cgm2024.scene_of(config), cgm2024.protocol_of(config)


@pytest.fixture(scope="module")
def value_and_grad(tiny):
    return cgm2024.loss_fn(*tiny)


# ---- refused before any work ---------------------------------------------------------------------
@pytest.mark.parametrize("change, message", [
    ({"learning_rate": 0.0}, r"^learning_rate must be a finite number > 0, got 0.0$"),
    ({"learning_rate": -1e-3}, r"^learning_rate must be a finite number > 0, got -0.001$"),
    ({"window": 7000}, r"^window must be an integer in \[1, 6000\] \(a window cannot be longer than the run, "
                       r"steps=6000\), got 7000$"),
    ({"epochs": 0}, r"^epochs must be an integer >= 1, got 0$"),
    ({"epochs": 0.5}, r"^epochs must be an integer >= 1, got 0.5$"),
])
def test_bad_protocol_settings_are_refused_in_one_line_before_any_work(tmp_path, change, message):
    config = dict(preset="physical", scene={"frequencies": [15.0]}, protocol=change)
    with pytest.raises(ValueError, match=message):
        cgm2024.default_config(**config)
    with pytest.raises(ValueError, match=message):
        cgm2024.train(tmp_path / "run", config)
    assert not (tmp_path / "run").exists()  # no folder, no compile, no run


def test_bad_comparison_settings_are_refused_before_any_work(tmp_path):
    scene = {"frequencies": [15.0]}
    for change, message in (({"epochs": 0}, r"^epochs must be an integer >= 1, got 0$"),
                            ({"seeds": 0}, r"^seeds must be an integer >= 1, got 0$"),
                            ({"methods": ["cmaes"]}, r"^methods must be 'adam_protocol' \(it sets the wall time\)")):
        with pytest.raises(ValueError, match=message):
            cgm2024.compare(tmp_path / "compare", dict(preset="physical", scene=scene, **change))
    cores = len(os.sched_getaffinity(0))
    with pytest.raises(ValueError, match=rf"^workers must be an integer in \[1, {cores}\] \(one core each; "):
        cgm2024.compare(tmp_path / "compare", dict(preset="physical", scene=scene), workers=cores + 1)
    assert not (tmp_path / "compare").exists()


def test_a_scene_the_protocol_cannot_drive_is_refused():
    with pytest.raises(ValueError, match="one tone at two sources"):
        cgm2024.default_config(preset="physical")  # two tones
    with pytest.raises(ValueError, match="unknown protocol fields"):
        cgm2024.default_config(**dict(TINY, protocol={"lr": 1.0}))


# ---- the loss and the schedule as train.py defines them ----------------------------------------------
def test_window_loss_is_the_l1_of_the_probe_energy_from_measured_from():
    x = np.array([5.0, -7.0, 1.0, -2.0, 3.0])  # a recorded trace; steps 0, 1 are not measured
    assert float(cgm2024.window_loss(x, 0.0, 2)) == 1 + 4 + 9
    assert float(cgm2024.window_loss(x, 20.0, 2)) == 20 - 14
    assert float(cgm2024.window_loss(x, 10.0, 0)) == 25 + 49 + 14 - 10


def test_target_energies_are_the_sources_energy_in_case_11_only(tiny):
    scene, protocol = tiny
    t = cgm2024.target_energies(scene, protocol)
    assert t.shape == (3, 2) and (t[:2] == 0).all()  # cases 01 and 10: target 0
    for j in range(2):  # window j: steps j*60 + 40 .. j*60 + 59 of A sin(w n dt)
        hand = sum((1e-3 * math.sin(15.0 * n * scene.time_step)) ** 2 for n in range(j * 60 + 40, j * 60 + 60))
        assert t[2, j] == pytest.approx(hand, rel=1e-12)
    assert [p for p in cgm2024.samples(scene, protocol)] == [(0, 0), (0, 1), (1, 0), (1, 1), (2, 0), (2, 1)]


def test_schedule_steps_once_per_epoch_as_torch_multisteplr():
    """Epoch e (1-based: epoch 0 only measures, and the scheduler steps after it too) runs at
    1e-3 * 0.1^(milestones <= e); Adam step c belongs to epoch 1 + c // 6."""
    lr = cgm2024.schedule(cgm2024.Protocol(), 6)
    hand = {0: 1e-3, 893: 1e-3, 894: 1e-4, 1793: 1e-4, 1794: 1e-5, 2393: 1e-5, 2394: 1e-6, 2999: 1e-6}
    for step, value in hand.items():
        assert float(lr(step)) == pytest.approx(value, rel=1e-12), step


def test_sample_order_is_a_permutation_fixed_by_seed_and_epoch():
    a, b = cgm2024.order(3, 7, 6), cgm2024.order(3, 7, 6)
    assert sorted(a.tolist()) == list(range(6)) and a.tolist() == b.tolist()
    assert any(cgm2024.order(3, e, 6).tolist() != a.tolist() for e in range(8, 12))
    assert cgm2024.order(3, 7, 6, shuffle=False).tolist() == list(range(6))


# ---- the simulated loss and its gradient -------------------------------------------------------
@pytest.mark.slow  # one compile of a 60-step window's value and gradient: 20-40 s on 2 busy cores
def test_loss_of_window_2_is_that_of_an_independent_numpy_run(tiny, value_and_grad):
    """A binary material (the NumPy reference knows the pair table at 0/1): FIRE's state, then the
    second window from rest, steps 60 .. 119 of the drive, sources 01, in plain NumPy; the loss by hand."""
    scene, protocol = tiny
    genome = np.array([1, 0, 0, 1, 1, 1, 0, 0, 1, 0, 1, 0])
    relaxed, _ = jaxgran.evaluation.relax(genome[None], scene)
    r0 = relaxed.position[0]
    x, v, a_old = r0.copy(), np.zeros_like(r0), np.zeros_like(r0)
    dt, record = scene.time_step, []
    for n in range(60, 120):
        x = x + v * dt + a_old * dt ** 2 / 2
        x[[1, 2], 0] = r0[[1, 2], 0] + np.array([0.0, 1e-3]) * np.sin(15.0 * n * dt)
        x[[1, 2], 1] = r0[[1, 2], 1]
        a = numpy_forces(x, genome, scene) - scene.drag * v
        v, a_old = v + (a_old + a) * dt / 2, a
        record.append(x[10, 0] - r0[10, 0])
    hand = sum(u ** 2 for u in record[40:])
    (loss, ok), _ = value_and_grad(genome.astype(float), np.array([0.0, 1e-3]), 0.0, 60)
    assert bool(ok)
    assert float(loss) == pytest.approx(hand, rel=1e-9)
    target = cgm2024.target_energies(scene, protocol)[2, 1]
    (loss, _), _ = value_and_grad(genome.astype(float), np.array([1e-3, 1e-3]), target, 60)
    assert 0 < float(loss)


@pytest.mark.slow  # shares the compile above
@pytest.mark.parametrize("case", [0, 2])
def test_gradient_equals_central_differences(tiny, value_and_grad, case):
    scene, protocol = tiny
    rng = np.random.default_rng(11 + case)
    k = rng.uniform(0.3, 0.7, scene.n_disks)
    amplitudes = measurement.drive_plan(scene).amplitudes[case]
    target = cgm2024.target_energies(scene, protocol)[case, 1]
    (loss, ok), g = value_and_grad(k, amplitudes, target, 60)
    assert bool(ok) and np.isfinite(np.asarray(g)).all()
    v = rng.normal(size=k.shape)
    v /= np.linalg.norm(v)
    ad = float(np.asarray(g) @ v)
    f = lambda x: float(value_and_grad(x, amplitudes, target, 60)[0][0])
    errors = [abs((f(k + h * v) - f(k - h * v)) / (2 * h) / ad - 1) for h in (1e-5, 1e-6)]
    assert min(errors) < 1e-5, errors


@pytest.mark.slow  # two compiles (both windows) and a tiny confirmation
def test_one_seed_resumed_equals_one_uninterrupted(tmp_path, monkeypatch):
    """Two epochs (the measuring epoch 0, then 6 Adam steps): the loss falls, the strict-JSON summary
    holds the curve and the confirmed final design; a run stopped after epoch 1 and resumed is the same."""
    config = dict(TINY, protocol=dict(TINY_PROTOCOL, epochs=2), confirm=2)
    whole = cgm2024.train(tmp_path / "whole", config)
    assert len(whole["loss_per_epoch"]) == 3 and whole["loss_per_epoch"][2] < whole["loss_per_epoch"][0]
    assert whole["unsound_samples"] == 0 and whole["confirmed"]["replicas"] == 2
    assert whole["confirmed"]["valid"] and whole["confirmed"]["andness"] > 0
    assert run_folder.read_json(tmp_path / "whole" / "summary.json") == whole

    saves = []
    save = run_folder.RunFolder.save

    def stopping(self, **arrays):
        if len(saves) == 2:
            raise KeyboardInterrupt
        saves.append(1)
        save(self, **arrays)

    monkeypatch.setattr(run_folder.RunFolder, "save", stopping)
    with pytest.raises(KeyboardInterrupt):
        cgm2024.train(tmp_path / "part", config)
    monkeypatch.setattr(run_folder.RunFolder, "save", save)
    part = cgm2024.train(tmp_path / "part", config)
    assert part["k_fraction"] == whole["k_fraction"] and part["loss_per_epoch"] == whole["loss_per_epoch"]
    with pytest.raises(ValueError, match="other settings"):
        cgm2024.train(tmp_path / "part", dict(config, seed=1))


@pytest.mark.slow  # the 105-disk crystal: a compile and five value-and-gradients, a minute on 2 cores
def test_backward_pass_on_the_cgm2024_crystal_equals_central_differences(monkeypatch):
    """On the preset itself (Hertzian contacts, walls on four sides, the authors' pair rule at interior K
    whose disks all differ), a short window of the protocol from rest positions held fixed: the backward
    pass through the driven steps agrees with central differences (measured 1.5e-7 at h = 1e-6). The
    relaxation's implicit gradient is the next test's."""
    from jaxgran import adjoint

    config = cgm2024.default_config(protocol=dict(steps=200, window=100, measured_from=50, remat=None))
    scene, protocol = cgm2024.scene_of(config), cgm2024.protocol_of(config)
    rng = np.random.default_rng(2024)
    k = rng.uniform(0.3, 0.7, scene.n_disks)
    relaxed = adjoint.relaxed_positions(k[:, None], scene)
    fixed = (jax.lax.stop_gradient(relaxed[0]),) + tuple(relaxed[1:])
    monkeypatch.setattr(adjoint, "relaxed_positions", lambda s, sc: fixed)
    value_and_grad = cgm2024.loss_fn(scene, protocol)
    amplitudes = measurement.drive_plan(scene).amplitudes[2]
    (loss, ok), g = value_and_grad(k, amplitudes, 0.0, 100)
    assert bool(ok) and float(loss) > 0
    v = rng.normal(size=k.shape)
    v /= np.linalg.norm(v)
    ad = float(np.asarray(g) @ v)
    f = lambda x: float(value_and_grad(x, amplitudes, 0.0, 100)[0][0])
    errors = [abs((f(k + h * v) - f(k - h * v)) / (2 * h) / ad - 1) for h in (1e-5, 1e-6)]
    assert min(errors) < 1e-6, errors


@pytest.mark.slow  # FIRE's compile on the 105-disk crystal and five relaxations
def test_the_relaxations_implicit_gradient_on_the_cgm2024_crystal_equals_central_differences():
    """FIRE's minimum `R*(K)` and its implicit gradient (`adjoint.relaxed_positions`, through the scene's
    Hessian: Hertzian, walled on four sides) against central differences of a fixed linear functional
    of `R*` (measured 1.9e-7 at h = 1e-5 at writing). Larger steps can land FIRE in another minimum of
    this multistable crystal (at h = 1e-3 and 1e-4 the difference quotient jumps by 70x and 700x: a
    contact made or lost), so h is small."""
    import jax.numpy as jnp

    from jaxgran import adjoint

    scene = jaxgran.preset("cgm2024")
    rng = np.random.default_rng(2024)
    k, c = rng.uniform(0.3, 0.7, scene.n_disks), rng.normal(size=(scene.n_disks, 2))

    def functional(x):
        r, converged, minimum, proven = adjoint.relaxed_positions(jnp.asarray(x)[:, None], scene)
        return jnp.sum(c * r[..., 0]), converged & minimum & proven

    value_and_grad = jax.jit(jax.value_and_grad(functional, has_aux=True))
    (_, ok), g = value_and_grad(k)
    assert bool(ok[0])
    v = rng.normal(size=k.shape)
    v /= np.linalg.norm(v)
    ad = float(np.asarray(g) @ v)
    f = lambda x: float(value_and_grad(x)[0][0])
    errors = [abs((f(k + h * v) - f(k - h * v)) / (2 * h) / ad - 1) for h in (1e-5, 1e-6)]
    assert min(errors) < 1e-5, errors


@pytest.mark.slow  # evaluate's compile on the tiny sheet, then one generation per method
@pytest.mark.parametrize("method", ["cmaes", "real_coded_ga", "random"])
def test_a_black_box_method_runs_one_generation_on_no_budget_and_reports_its_best(tiny, method):
    scene, _ = tiny
    found = budgeted.blackbox(method, 0, 0.0, cgm2024.andness_fn(scene), scene.n_disks, 4)
    assert found.evaluations == 4 and found.steps == 1 and found.wall_s > 0
    assert found.k_fraction.shape == (scene.n_disks,) and (0 <= found.k_fraction).all() and (found.k_fraction <= 1).all()
    again = cgm2024.andness_fn(scene)(found.k_fraction[None])[0]
    assert again == found.value  # its own measure of its best, as evaluate gives it


@pytest.mark.slow  # two spawned workers, each compiling the protocol, Adam's gradient and evaluate: minutes
def test_seeds_run_by_two_workers_are_the_seeds_run_alone(tmp_path):
    """`compare(workers=2)`: two seeds at once, one process each on its own core. Every (method, seed)
    is recorded with `workers`; each seed's protocol is the one `train` runs here alone, bit for bit
    (the same steps from the same seed); our Adam's reported best is `andness_fn`'s value of the design
    it returns (rtol 1e-9: the gradient path's forward arithmetic is evaluate's). The run folder lost,
    its mirror rebuilds it: nothing runs again, and its provenance keeps the first session's. Its problem
    file holds each best's confirmed gains and chaotic cases, and the protocol's loss curves, for the page."""
    config = dict(preset="physical", scene=TINY_SCENE, seeds=2, epochs=1, population=4, confirm=2,
                  methods=["adam_protocol", "adam", "random"])
    mirror = tmp_path / "kept" / "results.json"
    results = cgm2024.compare(tmp_path / "compare", config, workers=2, mirror=mirror)
    assert sorted(results) == [f"{m}/{s}" for m in ("adam", "adam_protocol", "random") for s in (0, 1)]
    assert all(r["workers"] == 2 and r["confirmed"]["valid"] and r["wall_s"] > 0 for r in results.values())
    full = cgm2024.compare_config(**config)
    alone = cgm2024.train(tmp_path / "alone", cgm2024._seed_config(full, 1))
    assert results["adam_protocol/1"]["k_fraction"] == alone["k_fraction"]
    scene = cgm2024.scene_of(full)
    for s in (0, 1):
        adam = results[f"adam/{s}"]
        np.testing.assert_allclose(adam["search_andness"],
                                   cgm2024.andness_fn(scene)(np.array([adam["k_fraction"]]))[0], rtol=1e-9)
    assert cgm2024.compare(tmp_path / "compare", config, workers=2) == results  # all done: read back
    shutil.rmtree(tmp_path / "compare")
    assert cgm2024.compare(tmp_path / "compare", config, mirror=mirror) == results
    sessions = run_folder.read_json(tmp_path / "compare" / run_folder.CONFIG)[run_folder.PROVENANCE]
    assert len(sessions) == 2  # the first session's, kept by the mirror, and this one's
    row = cgm2024.write_results(tmp_path / "cgm2024.json", tmp_path / "compare", results, full, True)
    assert gradients_page.check(row)["methods"]["adam"]["gains"] == [results[f"adam/{s}"]["confirmed"]["gains"]
                                                                     for s in (0, 1)]
    assert row["methods"]["random"]["chaotic"] == [int(np.sum(results[f"random/{s}"]["confirmed"]["chaotic"]))
                                                   for s in (0, 1)]
    assert "adam_protocol's own loss over its epochs (median over 2 seeds" in gradients_page.page([row], "test")


def test_a_mirror_of_other_settings_is_refused_before_any_work(tmp_path):
    mirror = tmp_path / "results.json"
    config = dict(preset="physical", scene={"frequencies": [15.0]}, epochs=1)
    run_folder.write_json(mirror, {"config": cgm2024.compare_config(**dict(config, epochs=2)), "results": {}})
    with pytest.raises(ValueError, match=r"holds a comparison with other settings .*use another --mirror$"):
        cgm2024.compare(tmp_path / "compare", config, mirror=mirror)
    assert not (tmp_path / "compare").exists()
