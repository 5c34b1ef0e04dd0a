"""The gradient paper's protocol on its crystal, and its claim tested at equal wall time.

The paper: Parsa, O'Hern, Kramer-Bottiglio and Bongard, "Gradient-based Design of Computational Granular
Crystals" (2024, arXiv 2404.04825); its code AtoosaParsa/CGM-Torch at commit 5878754, whose
`CGMtorch/dynamics.py` is missing (so no number of theirs can be rerun). The scene is the `cgm2024` preset.
Their protocol, as `train.py` and `loadData.py` run it (not as the paper's prose summarises it):

- Samples: each driven case (01, 10, 11 of the sources, the scene's `input_disks`) is a `steps = 6000`-step
  drive `A sin(w n dt)`, cut into `steps / window = 2` windows of `window = 3000` steps
  (`make_dataset2`): 6 samples. The DataLoader shuffles them every epoch (`shuffle=True`, one per batch):
  here a permutation drawn from `(seed, epoch)` (`order`).
- One sample: the state is zeroed (`X, V, A = 0`: at rest at the FIRE state), FIRE is redone with the
  current stiffness (`fire_reset`), the window's steps `n0 .. n0 + window - 1` are run (window 2 from
  `n0 = 3000`, so its drive starts at phase `w*3000*dt`), the probe's x-displacement recorded.
  No state is carried from one window to the next: train.py zeroes the state before every batch, and a
  batch is one whole window (its inner chunk loop, `miniBatch = 3000`, runs once).
- Loss of a sample (`window_loss`): `|sum_{n >= measured_from} x(n)^2 - sum_{n >= measured_from} y(n)^2|`
  over the window's steps `measured_from = 2000 .. 2999`, `y = A sin(w n dt)` where the gate (AND) reads 1
  (case 11) and 0 elsewhere (`L1Loss` of one element). The probe records after each step.
- One Adam step per sample (6 per epoch), then `K` clipped to [0, 1]. Epoch 0 only measures (no_grad);
  epochs 1..E train. `MultiStepLR` is stepped once per epoch, after epoch 0 too, so epoch `e` runs at
  `lr * gamma^(number of milestones <= e)` (`schedule`: optax, over Adam steps `c`, epoch `1 + c // 6`).
  torch's Adam and optax's are the same update (b1 0.9, b2 0.999, eps 1e-8 added to the root).

Gradients: reverse mode through the window's steps (`physics.drive_loop`, rematerialised every `remat`
steps); the relaxation by the implicit gradient at the FIRE minimum (`adjoint.relaxed_positions`), the
exact derivative of the loss (`spectra.dynamical_matrix_fn` is the scene's Hessian: Hertzian, walled on
four sides). Their FIRE is in the missing file, so whether their gradient went through it is unknown. A
sample whose simulation is not sound (FIRE not converged to a minimum, a contact search unproven, a run
not finite) or whose gradient is not finite moves nothing (Adam's state included) and is counted.

`train(out, config)` runs one seed in a run folder (`run_folder`: `config.json`, `checkpoint.npz` after
every epoch, resumed from; then `history.npz`, `summary.json` with the final design's confirmed AND-ness
at the preset (`budgeted.confirmed`: fresh replicas, chaos flags), `loss.png`). `compare(out, config)` is the
equal-wall-time comparison: per seed, the protocol, then our Adam (below), CMA-ES, a real-coded GA and
random search, each for the protocol's wall time of that seed, every best confirmed alike (`results.json`,
per (method, seed), resumed from); `write_results` writes its problem file, the row of
docs/gradients/summary.json.

Our gradient method there (`adam`): Adam (optax, learning rate `ADAM_LEARNING_RATE`, large_sheet's, not
tuned) on the logits of one design along the exact gradient of log AND-ness as the black-box methods
measure it (`gradient.objective_fn`: FIRE's implicit gradient, autodiff through the driven runs in groups
of 100 steps; the hand-written adjoint is for harmonic sheets), from `K` near 0.5, for the protocol's
wall time of that seed (`budgeted.adam`).
"""

from __future__ import annotations

import functools
import json
import math
import multiprocessing
import os
import pathlib
import queue
import time
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from tqdm import tqdm

import jaxgran
from jaxgran import adjoint, measurement, physics
from jaxgran.materials import Materials
from jaxgran.scene import Scene
from jaxgran.search import confirm
from jaxgran.search.objectives import Objective
from jaxgran.search.runs import budgeted, run_folder

Array = jax.Array

PROBLEM = "cgm2024"
GATE = "AND"
METHODS = ("adam_protocol", "adam", "cmaes", "real_coded_ga", "random")
KINDS = {"adam_protocol": "gradient", "adam": "gradient", "cmaes": "black-box", "real_coded_ga": "black-box",
         "random": "black-box"}
ADAM_LEARNING_RATE = 0.05


class Protocol(NamedTuple):
    """train.py's settings: Adam's `learning_rate`, MultiStepLR's `milestones` (epochs) and `gamma`,
    `epochs` of training (after the measuring epoch 0), the `steps` of each case cut into windows of
    `window` steps, the loss summed from step `measured_from` of each window; `remat` (steps per
    `jax.checkpoint` group of the backward pass, None: none) and `shuffle` (the samples' order drawn per
    epoch; False: case-major, window-minor) are ours."""

    learning_rate: float = 1e-3
    milestones: tuple = (150, 300, 400)
    gamma: float = 0.1
    epochs: int = 500
    steps: int = 6000
    window: int = 3000
    measured_from: int = 2000
    remat: int | None = 100
    shuffle: bool = True


def _integer(value, name: str, low: int, high: int | None = None, why: str = "") -> None:
    ok = isinstance(value, (int, np.integer)) and not isinstance(value, bool) and value >= low
    if not (ok and (high is None or value <= high)):
        bound = f"in [{low}, {high}]" if high is not None else f">= {low}"
        raise ValueError(f"{name} must be an integer {bound}{why}, got {value!r}")


def check(protocol: Protocol, scene: Scene) -> None:
    """Refuse settings the protocol cannot run, one line each, before any work."""
    lr = protocol.learning_rate
    if isinstance(lr, bool) or not isinstance(lr, (int, float)) or not math.isfinite(lr) or lr <= 0:
        raise ValueError(f"learning_rate must be a finite number > 0, got {lr!r}")
    _integer(protocol.epochs, "epochs", 1)
    _integer(protocol.steps, "steps", 1)
    _integer(protocol.window, "window", 1, protocol.steps, f" (a window cannot be longer than the run, steps="
             f"{protocol.steps!r})")
    if protocol.steps % protocol.window:
        raise ValueError(f"window must divide steps ({protocol.steps}) into whole windows, got {protocol.window}")
    _integer(protocol.measured_from, "measured_from", 0, protocol.window - 1, " (a step of the window)")
    milestones = list(protocol.milestones)
    for m in milestones:
        _integer(m, "milestones", 1)
    if milestones != sorted(set(milestones)):
        raise ValueError(f"milestones must be increasing epochs, got {protocol.milestones!r}")
    g = protocol.gamma
    if isinstance(g, bool) or not isinstance(g, (int, float)) or not 0 < g <= 1:
        raise ValueError(f"gamma must be a number in (0, 1], got {g!r}")
    seg = scene.guard_interval
    if protocol.remat is not None:
        _integer(protocol.remat, "remat", 1)
        if protocol.remat % seg or protocol.window % protocol.remat:
            raise ValueError(f"remat must be a multiple of guard_interval ({seg}) that divides the window "
                             f"({protocol.window}), got {protocol.remat}")
    if protocol.window % seg:
        raise ValueError(f"window must be a multiple of Scene.guard_interval ({seg}), got {protocol.window}")
    if not isinstance(protocol.shuffle, bool):
        raise ValueError(f"shuffle must be True or False, got {protocol.shuffle!r}")
    if len(scene.frequencies) != 1 or len(scene.input_disks) != 2 or scene.source_disks:
        raise ValueError(f"the protocol drives one tone at two sources, no other driven disk; the scene has "
                         f"frequencies {scene.frequencies}, inputs {scene.input_disks}, sources {scene.source_disks}")
    if scene.contact_model != "physical":
        raise ValueError(f"gradients need the physical contact model, got {scene.contact_model!r}")


def samples(scene: Scene, protocol: Protocol) -> list[tuple[int, int]]:
    """The samples `(case, window)` in train.py's dataset order (case-major: `measurement.measured_cases`,
    01, 10, 11), `C * W` of them."""
    return [(c, j) for c in range(len(measurement.measured_cases(scene))) for j in range(protocol.steps
                                                                                         // protocol.window)]


def order(seed: int, epoch: int, n: int, shuffle: bool = True) -> np.ndarray:
    """The samples' order `[n]` in `epoch` of seed `seed`: a permutation drawn from `(seed, epoch)`
    (the DataLoader's reshuffle; torch's own draws cannot be reproduced), or `0 .. n-1`."""
    return np.random.default_rng((seed, epoch)).permutation(n) if shuffle else np.arange(n)


def schedule(protocol: Protocol, per_epoch: int):
    """MultiStepLR as train.py steps it, over Adam's step count `c` (0 at the first training step):
    `lr * gamma^(number of milestones m <= 1 + c // per_epoch)`: `optax.piecewise_constant_schedule` with a
    boundary at step `per_epoch * (m - 1)` for each milestone `m`."""
    import optax

    return optax.piecewise_constant_schedule(protocol.learning_rate,
                                             {per_epoch * (m - 1): protocol.gamma for m in protocol.milestones})


def target_energies(scene: Scene, protocol: Protocol) -> np.ndarray:
    """`[C, W]` the target's energy per (case, window): `sum (A sin(w n dt))^2` over the window's steps
    `n = j*window + measured_from .. (j+1)*window - 1` where AND reads 1 (case 11), 0 elsewhere
    (`A = Scene.amplitude`, the sources' own drive)."""
    table = measurement.truth_table(GATE)
    w, a, dt = scene.frequencies[0], scene.tone_amplitude(0), scene.time_step
    n = np.arange(protocol.steps).reshape(-1, protocol.window)[:, protocol.measured_from:]
    energy = np.sum((a * np.sin(w * n * dt)) ** 2, axis=1)  # [W]
    return np.array([energy * table[case] for case in measurement.measured_cases(scene)])


def window_loss(x: Array, target: Array, measured_from: int) -> Array:
    """train.py's loss of one window: `|sum_{n >= measured_from} x_n^2 - target|`, `x [window]` the
    probe's x-displacement after each step, `target` the target's energy (`target_energies`)."""
    return jnp.abs(jnp.sum(x[measured_from:] ** 2) - target)


def loss_fn(scene: Scene, protocol: Protocol) -> Callable:
    """Jitted `value_and_grad(K [N], amplitudes [2], target, n0) -> ((loss, ok), dloss/dK [N])`: one
    sample's loss (`window_loss`) of the material of stiffness fractions `K` (`k = k_soft + (k_stiff -
    k_soft) K`), FIRE redone from the lattice, then `window` steps from rest from step `n0` (static) of
    the drive, the sources at `amplitudes` (`measurement.drive_plan`'s row of the case). `ok`: FIRE
    converged to a minimum with its contacts proven (`adjoint.relaxed_positions`), the run finite with
    its contacts proven."""
    plan = measurement.drive_plan(scene)
    w, bin0 = jnp.asarray(plan.w[:1].T), jnp.asarray(plan.bin0[:1].T)  # [F=1, B=1]
    out, axis, seg = scene.output_disk, scene.axis, scene.guard_interval

    def loss(k_fraction, amplitudes, target, n0: int):
        s = jnp.asarray(k_fraction, scene.dtype)[:, None]  # [N, 1]
        r, converged, minimum, proven = adjoint.relaxed_positions(s, scene)
        init_fn, segment_fn = physics.drive_loop(scene, r, physics.stiffness(s, scene), w,
                                                 jnp.asarray(amplitudes, scene.dtype)[:, None], bin0, record=True)
        loop, trace = physics.scan_segments(segment_fn, init_fn(), n0, n0 + protocol.window, True, seg, protocol.remat)
        x = trace[:, 0] - r[out, axis, 0]
        ok = (converged & minimum & proven & ~loop.state.contacts.unproven)[0] & jnp.all(jnp.isfinite(x))
        return window_loss(x, target, protocol.measured_from), ok

    return jax.jit(jax.value_and_grad(loss, has_aux=True), static_argnums=3)


# ---- one seed of the protocol --------------------------------------------------------------------
def scene_of(config: dict) -> Scene:
    changes = {k: tuple(v) if isinstance(v, list) else v for k, v in config["scene"].items()}
    return jaxgran.preset(config["preset"], **changes)


def protocol_of(config: dict) -> Protocol:
    p = dict(config["protocol"])
    if "milestones" in p:
        p["milestones"] = tuple(p["milestones"])
    return Protocol(**p)


def default_config(**changes) -> dict:
    """One seed of the protocol: `protocol` (`Protocol` fields to change), `preset` and `scene` (fields
    to change), `seed` (the samples' order), `confirm` fresh replicas of the final design (seed
    `confirm_seed`, default `seed + confirm.SEED_OFFSET`). Checked before any work."""
    config = dict(preset=PROBLEM, scene={}, protocol={}, seed=0, confirm=confirm.REPLICAS, confirm_seed=None)
    unknown = set(changes) - set(config)
    if unknown:
        raise ValueError(f"unknown cgm2024 protocol settings {sorted(unknown)}")
    config.update(changes)
    unknown = set(config["protocol"]) - set(Protocol._fields)
    if unknown:
        raise ValueError(f"unknown protocol fields {sorted(unknown)}; known: {list(Protocol._fields)}")
    _integer(config["seed"], "seed", 0)
    confirm.settle(config)
    check(protocol_of(config), scene_of(config))
    return config


def train(out: pathlib.Path, config: dict) -> dict:
    """Run or resume one seed of the protocol (`default_config`) in run folder `out`; returns the summary."""
    config = default_config(**config)
    with run_folder.hold(out, config) as folder:
        return _train(folder)


def _train(folder: run_folder.RunFolder) -> dict:
    import optax

    config = folder.config
    scene, protocol = scene_of(config), protocol_of(config)
    pairs = samples(scene, protocol)
    amplitudes = measurement.drive_plan(scene).amplitudes  # [C, 2]
    targets = target_energies(scene, protocol)
    opt = optax.adam(schedule(protocol, len(pairs)))
    update = jax.jit(lambda g, state, k: opt.update(g, state, k))
    value_and_grad = loss_fn(scene, protocol)
    k = jnp.full(scene.n_disks, 0.5, jnp.float64)  # uniform-01
    state = opt.init(k)
    leaves, treedef = jax.tree.flatten(state)
    n_epochs = protocol.epochs + 1  # epoch 0 measures only
    losses, oks = np.full((n_epochs, len(pairs)), np.nan), np.zeros((n_epochs, len(pairs)), bool)
    epoch_s, epoch = np.zeros(n_epochs), 0
    saved = folder.load()
    if saved is not None:
        k, epoch = jnp.asarray(saved["k"]), int(saved["epoch"])
        state = jax.tree.unflatten(treedef, [jnp.asarray(saved[f"opt_{i}"]) for i in range(len(leaves))])
        losses, oks, epoch_s = saved["losses"], saved["ok"], saved["epoch_s"]
    for j in {j for _, j in pairs}:  # compile outside the timed epochs
        jax.block_until_ready(value_and_grad(k, amplitudes[0], targets[0, j], j * protocol.window))
    bar = tqdm(range(epoch, n_epochs), initial=epoch, total=n_epochs, desc="cgm2024 epoch")
    for e in bar:
        start = time.perf_counter()
        for i in order(config["seed"], e, len(pairs), protocol.shuffle):
            c, j = pairs[i]
            (value, ok), g = value_and_grad(k, amplitudes[c], targets[c, j], j * protocol.window)
            moved = bool(ok) and bool(jnp.all(jnp.isfinite(g))) and e > 0
            if moved:
                updates, state = update(g, state, k)
                k = jnp.clip(optax.apply_updates(k, updates), 0.0, 1.0)
            losses[e, i], oks[e, i] = float(value), bool(ok)
        epoch_s[e] = time.perf_counter() - start
        folder.save(k=np.asarray(k), epoch=np.int64(e + 1), losses=losses, ok=oks, epoch_s=epoch_s,
                    **{f"opt_{i}": np.asarray(x) for i, x in enumerate(jax.tree.leaves(state))})
        bar.set_postfix(loss=f"{np.nanmean(losses[e]):.3g}", unsound=int((~oks[:e + 1]).sum()))
    return _finish(folder, scene, protocol, np.asarray(k), losses, oks, epoch_s)


def _finish(folder, scene, protocol, k, losses, oks, epoch_s) -> dict:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    config = folder.config
    start, final = budgeted.confirmed(np.stack([np.full(scene.n_disks, 0.5), k]), scene, GATE, config["confirm"],
                                      config["confirm_seed"])
    curve = np.nanmean(losses, axis=1)
    folder.write("history.npz", lambda file: np.savez(file, losses=losses, ok=oks, epoch_s=epoch_s, k=k))
    number = lambda v: float(v) if np.isfinite(v) else None
    summary = {
        "loss_per_epoch": [number(v) for v in curve],  # mean over the epoch's samples; epoch 0 before training
        "unsound_samples": int((~oks).sum()),
        "k_fraction": k.tolist(),
        "stiffness": budgeted.stiffness_of(k, scene).tolist(),
        "confirmed": final,
        "confirmed_start": start,  # K = 0.5 everywhere, the protocol's start
        "wall_s": float(epoch_s[1:].sum()),  # the training epochs 1..E; epoch 0 measures, compile excluded
        "epoch_0_s": float(epoch_s[0]),
        "devices": [str(d) for d in jax.devices()],
    }
    run_folder.write_json(folder.out / "summary.json", summary)
    fig, ax = plt.subplots(figsize=(6, 4), constrained_layout=True)
    ax.plot(np.arange(len(curve)), curve)
    ax.set_yscale("log")
    ax.set_xlabel("epoch (0: before training)")
    ax.set_ylabel("mean L1 loss of the epoch's 6 windows")
    ax.set_title(f"cgm2024, train.py's protocol, seed {config['seed']}")
    folder.write("loss.png", lambda file: fig.savefig(file, dpi=120, format="png"))
    plt.close(fig)
    return summary


# ---- what the other methods maximise (`budgeted.blackbox`, `budgeted.adam`) -----------------------
def andness_fn(scene: Scene) -> Callable[[np.ndarray], np.ndarray]:
    """`f(K [G, N]) -> [G]`: AND-ness at the scene's tone, one unperturbed trajectory per case
    (`evaluate`'s replica 0), `-inf` where invalid: what the black-box methods maximise."""
    goal = Objective((GATE,))
    return lambda k: goal(Materials(budgeted.stiffness_of(k, scene)), scene, replicas=1)[:, 0]


@functools.cache
def log_andness_grad_fn(scene: Scene) -> Callable:
    """`g(theta [N]) -> ((log AND-ness, ok), its gradient [N])` of one design `K = sigmoid(theta)`, AND-ness
    as `andness_fn` measures it (`gradient.objective_fn`, autodiff through the runs): what `adam` climbs.
    Jitted once per scene (`budgeted` compiles before its clock)."""
    from jaxgran.search.algorithms import gradient

    f = gradient.objective_fn(scene, (GATE,), adjoint="autodiff")

    def value(theta):
        out = f(jax.nn.sigmoid(theta)[None])
        return out.value[0, 0], out.ok[0]

    return jax.jit(jax.value_and_grad(value, has_aux=True))


# ---- the comparison ------------------------------------------------------------------------------
def compare_config(**changes) -> dict:
    """The comparison: `seeds` seeds of every method of `methods` (`METHODS`), the protocol at `epochs`
    (the rest of `Protocol` as train.py's), the black-box methods at `population` materials per
    generation, each best confirmed on `confirm` fresh replicas (seed: the seed + `confirm.SEED_OFFSET`)."""
    config = dict(seeds=10, epochs=Protocol().epochs, population=16, confirm=confirm.REPLICAS, methods=list(METHODS),
                  preset=PROBLEM, scene={})
    unknown = set(changes) - set(config)
    if unknown:
        raise ValueError(f"unknown cgm2024 comparison settings {sorted(unknown)}")
    config.update(changes)
    _integer(config["seeds"], "seeds", 1)
    _integer(config["population"], "population", 2)
    config["methods"] = list(config["methods"])
    if not config["methods"] or set(config["methods"]) - set(METHODS) or config["methods"][0] != METHODS[0]:
        raise ValueError(f"methods must be {METHODS[0]!r} (it sets the wall time) then any of {list(METHODS[1:])}, "
                         f"got {config['methods']!r}")
    default_config(**_seed_config(config, 0))  # the protocol's settings, checked before any work
    return config


def _seed_config(config: dict, seed: int) -> dict:
    return dict(preset=config["preset"], scene=config["scene"], protocol={"epochs": config["epochs"]}, seed=seed,
                confirm=config["confirm"])


def compare(out: pathlib.Path, config: dict, workers: int = 1, mirror: pathlib.Path | None = None) -> dict:
    """Every (method, seed) of `compare_config` in run folder `out` (more seeds and methods may be added
    later): per seed the protocol (its own run folder `adam_protocol/seed<s>`, resumable by epoch), then
    each other method for the protocol's wall time of that seed (`Found.wall_s`), each best confirmed
    (`confirmed`). A seed's methods run one after another in one process; `workers` processes (spawned,
    each pinned to its own core of this process's and given one CPU device) take the seeds in turn, so
    that each seed runs alone on its core and its wall time is its own. Results per (method, seed) in
    `results.json` as they finish (each entry records `workers`), and in `mirror` too where given: a file
    to commit, `{"config", "results"}` (the folder's `config.json` with its provenance, and its results),
    from which a folder without `results.json` (on a new machine) is rebuilt first (`_restore`), so that
    finished seeds outlive the folder; returns them."""
    config = compare_config(**config)
    cores = sorted(os.sched_getaffinity(0))
    _integer(workers, "workers", 1, len(cores), f" (one core each; this process may run on {len(cores)})")
    _restore(out, mirror, config)
    with run_folder.hold(out, config, may_change=("seeds", "methods")):
        path = out / "results.json"
        results = run_folder.read_json(path) if path.exists() else {}
        if mirror is not None:
            mirror.parent.mkdir(parents=True, exist_ok=True)
            held = run_folder.read_json(out / run_folder.CONFIG)  # as this session's hold wrote it

        def record(label, entry):
            results[label] = dict(entry, workers=workers)
            run_folder.write_json(path, results)
            if mirror is not None:
                run_folder.write_json(mirror, {"config": held, "results": results})
            print(label, {k: v for k, v in entry.items() if k not in ("k_fraction", "loss_per_epoch")}, flush=True)

        todo = [s for s in range(config["seeds"]) if any(f"{m}/{s}" not in results for m in config["methods"])]
        if workers == 1:
            for seed in todo:
                _seed(out, config, seed, results, record)
            return results
        spawn = multiprocessing.get_context("spawn")
        messages = spawn.Queue()
        processes = [spawn.Process(target=_worker, args=(out, config, todo[w::workers], results, messages))
                     for w in range(min(workers, len(todo)))]
        for w, p in enumerate(processes):
            with jaxgran.config.children(1, {cores[w]}):  # one CPU device, pinned to its core from its start
                p.start()
        try:
            while any(p.is_alive() for p in processes) or not messages.empty():
                try:
                    record(*messages.get(timeout=5))
                except queue.Empty:
                    failed = [p.exitcode for p in processes if p.exitcode not in (None, 0)]
                    if failed:
                        raise RuntimeError(f"a worker of the cgm2024 comparison failed (exit codes {failed}); "
                                           "rerun to resume") from None
        finally:
            for p in processes:
                if p.is_alive():
                    p.terminate()
                p.join()
        return results


def _restore(out: pathlib.Path, mirror: pathlib.Path | None, config: dict) -> None:
    """Rebuild run folder `out` from `compare`'s `mirror` (its `config.json`, provenance included, and
    `results.json`) where the mirror exists and the folder has no `results.json`; a mirror of other
    settings (seeds and methods aside) is refused before any work."""
    if mirror is None or not mirror.exists() or (out / "results.json").exists():
        return
    saved = run_folder.read_json(mirror)
    settings = lambda c: {k: v for k, v in json.loads(json.dumps(c)).items()
                          if k not in ("seeds", "methods", run_folder.PROVENANCE)}
    if settings(saved["config"]) != settings(config):
        raise ValueError(f"{mirror} holds a comparison with other settings ({settings(saved['config'])}); use "
                         "another --mirror")
    out.mkdir(parents=True, exist_ok=True)
    if not (out / run_folder.CONFIG).exists():
        run_folder.write_json(out / run_folder.CONFIG, saved["config"])
    run_folder.write_json(out / "results.json", saved["results"])


def _worker(out: pathlib.Path, config: dict, seeds: list, done: dict, messages) -> None:
    """One worker of `compare` (started on one core with one CPU device): its `seeds` in turn, entries to
    `messages`."""
    jaxgran.configure(cpu_devices=1)
    for seed in seeds:
        _seed(out, config, seed, done, lambda label, entry: messages.put((label, entry)))


def _seed(out: pathlib.Path, config: dict, seed: int, done: dict, record: Callable) -> None:
    """The methods of one seed not in `done` (the protocol first: it sets the wall time), each entry to `record`."""
    scene = scene_of(config)
    label = f"{METHODS[0]}/{seed}"
    protocol = done.get(label)
    if protocol is None:
        s = train(out / METHODS[0] / f"seed{seed}", _seed_config(config, seed))
        protocol = {"confirmed": s["confirmed"], "wall_s": s["wall_s"], "loss_per_epoch": s["loss_per_epoch"],
                    "k_fraction": s["k_fraction"]}
        record(label, protocol)
    budget = protocol["wall_s"]
    for method in config["methods"][1:]:
        if f"{method}/{seed}" in done:
            continue
        if method == "adam":
            found = budgeted.adam(seed, budget, log_andness_grad_fn(scene), scene.n_disks, ADAM_LEARNING_RATE)
        else:
            found = budgeted.blackbox(method, seed, budget, andness_fn(scene), scene.n_disks, config["population"])
        record(f"{method}/{seed}", budgeted.entry(found, scene, GATE, config["confirm"], seed + confirm.SEED_OFFSET))


def _parallel(results: dict) -> str:
    """How the seeds ran, from the `workers` their entries record (entries of before it: one at a time)."""
    most = max((r.get("workers", 1) for r in results.values()), default=1)
    return ("one seed at a time" if most == 1 else
            f"up to {most} seeds at once, in processes pinned to their own cores, one CPU device each")


def write_results(path: pathlib.Path, out: pathlib.Path, results: dict, config: dict, pilot: bool) -> dict:
    """The comparison's problem file (`gradients_page`'s row schema, strict JSON) at `path`: per method
    the confirmed AND-ness of each seed's best (None where not valid), its confirmed gains (None where not
    valid) and chaotic cases, and each seed's wall time,
    `budget_s` the protocol's mean wall time per seed; beside them `pilot` (a reduced budget, not the
    claim's test), a `note` saying what is measured and how wall time is counted, the `provenance` of
    every session that held run folder `out`, the settings, the protocol's loss per epoch of each seed
    and the load average when written. Returns the row."""
    scene = scene_of(config)
    methods, seeds = {}, range(config["seeds"])
    for m in config["methods"]:
        runs = [results[f"{m}/{s}"] for s in seeds if f"{m}/{s}" in results]
        methods[m] = {"kind": KINDS[m], "confirmed": [r["confirmed"]["andness"] for r in runs],
                      "wall_s": [r["wall_s"] for r in runs], "gains": [r["confirmed"]["gains"] for r in runs],
                      "chaotic": [int(np.sum(r["confirmed"]["chaotic"])) for r in runs]}
    note = (f"Confirmed AND-ness at w = {scene.frequencies[0]:g} of the {config['preset']} preset (evaluate's gains "
            f"over steps {scene.record_start}..{scene.steps - 1} of one run per case from rest) on {config['confirm']} "
            "fresh replicas of each seed's best: for adam_protocol its final design after "
            f"{config['epochs']} epochs of CGM-Torch's train.py protocol (its own L1 energy loss), for the other "
            "methods their best by their own one-trajectory AND-ness (adam: Adam at learning rate "
            f"{ADAM_LEARNING_RATE:g} on the logits of one design along the exact gradient of log AND-ness, not tuned). "
            f"Each seed ran alone on its core ({_parallel(results)}); a seed's wall_s is the protocol's training "
            "epochs (epoch 0, which only measures, and compilation excluded), and each other method ran as many "
            f"steps (Adam steps, or generations of {config['population']}) as fit in that seed's protocol time "
            "(compilation excluded); confirmation is not counted.")
    curves = {str(s): results[f"{METHODS[0]}/{s}"]["loss_per_epoch"] for s in seeds if f"{METHODS[0]}/{s}" in results}
    adam_wall = methods[METHODS[0]]["wall_s"]
    row = {"name": PROBLEM, "parameters": scene.n_disks, "budget_s": float(np.mean(adam_wall)), "better": "higher",
           "methods": methods, "pilot": pilot, "note": note,
           "provenance": run_folder.read_json(out / run_folder.CONFIG)[run_folder.PROVENANCE],
           "settings": config, "loss_per_epoch": curves, "loss_of": METHODS[0], "load_average": list(os.getloadavg())}
    run_folder.write_json(path, row)
    return row
