"""The gradient-relaxed design experiment: a sweep of scalarisation weights, one design per weight,
optimised together with optax, rounded and polished, checkpointed every step into a run folder.

Two ways to binary materials (`binarize`, `BINARIZE`):

- `"penalty"` (the default): Adam on logits `theta` (`s = sigmoid(theta)`), the objectives read at the
  continuous `s`, and an annealed penalty `penalty * 4 s (1 - s)` pushing `s` to 0/1
  (`gradient.design_step`); the end rounds `s > 0.5`.
- `"straight_through"`: the gradient paper's `binarize` (CGM-Torch, `CGMtorch/binarize.py`), a
  straight-through estimator (`straight_through`): Adam on `s` itself, the objectives read at the
  binary material `s >= 0.5` only, their gradient there passed to `s` unchanged (the identity backward),
  and `s` clipped to [0, 1] after each step, as theirs (`straight_through_step`). The start is today's:
  `s = sigmoid(theta)` of `gradient.design_init`'s logits, so the same seed starts from the same
  rounding (theirs starts every disk at 0.5 or at random bits). `penalty` is not used; every material
  simulated is binary, and the end takes `s >= 0.5`, the last material stepped from.

Folder (`run_folder`): `config.json`, `checkpoint.npz` (logits, optimiser state leaves, per-step
objectives; rewritten atomically each step), and at the end `designs.json` (per design: weights,
genome, `valid`, the exact objectives the polish saw (`objective`: `andness` and `xorness` of two inputs,
`and3ness` and `xor3ness` of three ...), null where not valid, and its
`confirmed` record: `confirm` fresh replicas, `jaxgran.search.confirm`), `history.npz`, `summary.json`
(the polish's and the confirmed hypervolume of the binary designs, budget used, wall time) and
`front.png`, all strict JSON. Re-running on the same folder resumes; a different configuration is
refused.
"""

from __future__ import annotations

import pathlib
import time

import jax
import jax.numpy as jnp
import numpy as np
from tqdm import tqdm

import jaxgran
from jaxgran import physics
from jaxgran.search import confirm
from jaxgran.search.algorithms import gradient
from jaxgran.search.runs import run_folder
from jaxgran.search.algorithms.hypervolume import hypervolume
from jaxgran.search.objectives import Objective

REFERENCE = 0.0  # hypervolume reference point, as the NSGA-II experiment's
BINARIZE = ("penalty", "straight_through")  # how designs become binary (module docstring)


def default_config(**changes) -> dict:
    config = dict(designs=8, steps=60, learning_rate=0.1, clip=1.0, penalty=1.0, polish=2, seed=0,
                  dtype="float64", log=True, remat=100, polish_replicas=None, confirm=confirm.REPLICAS,
                  confirm_seed=None, confirm_adaptive=None, binarize="penalty", scene={})
    unknown = set(changes) - set(config)
    if unknown:
        raise ValueError(f"unknown relaxed-design settings {sorted(unknown)}")
    config.update(changes)
    confirm.settle(config)
    for name in ("designs", "steps"):
        if not isinstance(config[name], int) or config[name] < 1:
            raise ValueError(f"{name} must be an integer >= 1, got {config[name]!r}")
    for name in ("learning_rate", "clip"):
        if not config[name] > 0:
            raise ValueError(f"{name} must be > 0, got {config[name]!r}")
    if isinstance(config["penalty"], bool) or not isinstance(config["penalty"], (int, float)) \
            or not 0 <= config["penalty"] < np.inf:
        raise ValueError(f"penalty must be a finite number >= 0, got {config['penalty']!r}")
    if isinstance(config["polish"], bool) or not isinstance(config["polish"], int) or config["polish"] < 0:
        raise ValueError(f"polish must be an integer >= 0 (bit-flip passes), got {config['polish']!r}")
    replicas = config["polish_replicas"]
    if replicas is not None and (isinstance(replicas, bool) or not isinstance(replicas, int) or replicas < 1):
        raise ValueError(f"polish_replicas must be None or an integer >= 1, got {replicas!r}")
    if not isinstance(config["log"], bool):
        raise ValueError(f"log must be True or False, got {config['log']!r}")
    if config["binarize"] not in BINARIZE:
        raise ValueError(f"binarize must be one of {BINARIZE}, got {config['binarize']!r}")
    sim = scene(config)
    Objective.paper(sim).check(sim)
    if config["remat"] is not None:
        physics.drive_fn(sim, remat=config["remat"])  # refuses a remat that does not divide the record
    return config


def scene(config: dict):
    changes = {k: tuple(v) if isinstance(v, list) else v for k, v in config["scene"].items()}
    return jaxgran.physical(dtype=config["dtype"], **changes)


def weights(n: int) -> np.ndarray:
    """`[n, 2]` scalarisation weights `(a, 1 - a)`, `a` evenly in [0, 1]."""
    a = np.linspace(0.0, 1.0, n) if n > 1 else np.array([0.5])
    return np.stack([a, 1 - a], axis=-1)


def straight_through(s: jax.Array) -> jax.Array:
    """`s [...]` in [0, 1] thresholded forward (1 where `s >= 0.5`, else 0: the gradient paper's `binarize`
    at the midpoint of its range), the identity backward: `s + stop_gradient(hard - s)`, whose value is
    `hard` exactly (`1 - s` is exact for s in [0.5, 1], Sterbenz)."""
    return s + jax.lax.stop_gradient(jnp.where(s >= 0.5, 1.0, 0.0).astype(s.dtype) - s)


def straight_through_init(key: jax.Array, n_designs: int, sim, params: gradient.DesignParams) -> gradient.DesignState:
    """`gradient.design_init`'s designs as fractions: `theta` holds `s = sigmoid(theta) [B, N]` itself, and
    each design's optax state is that of `s`."""
    state = gradient.design_init(key, n_designs, sim, params)
    s = jax.nn.sigmoid(state.theta)
    return gradient.DesignState(s, jax.vmap(gradient.optimiser(params).init)(s), state.step)


def straight_through_step(state: gradient.DesignState, grad_fn, weights: jax.Array, params: gradient.DesignParams):
    """One Adam step of the straight-through estimator for every design: the objectives and their gradient
    at the binary `straight_through(s)`, the gradient taken as that of `s` (its identity backward), Adam
    ascending `weights . f`, then `s` clipped to [0, 1]. `state.theta` holds `s` (`straight_through_init`).
    A design whose runs were not sound or whose gradient is not finite is frozen this step, `s` and Adam
    state, as in `gradient.design_step`. Returns `(state, RelaxedObjectives, moved [B])`."""
    import optax

    s = state.theta
    out, grad = grad_fn(straight_through(s), weights)
    moved = out.ok & jnp.all(jnp.isfinite(grad), axis=-1)
    updates, opt_state = jax.vmap(gradient.optimiser(params).update)(-grad, state.opt_state, s)
    kept = lambda new, old: jnp.where(moved.reshape(moved.shape + (1,) * (new.ndim - 1)), new, old)
    stepped = kept(jnp.clip(optax.apply_updates(s, updates), 0.0, 1.0), s)
    return gradient.DesignState(stepped, jax.tree.map(kept, opt_state, state.opt_state), state.step + 1), out, moved


def fractions(state: gradient.DesignState, binarize: str) -> np.ndarray:
    """The stiffness fractions `s [B, N]` of a state of `binarize`'s."""
    return np.asarray(jax.nn.sigmoid(state.theta) if binarize == "penalty" else state.theta)


def rounded(state: gradient.DesignState, binarize: str) -> np.ndarray:
    """The binary materials `[B, N]` (int8) a state ends at: `s > 0.5` (penalty), the forward `s >= 0.5`
    (straight-through)."""
    s = fractions(state, binarize)
    return (s > 0.5 if binarize == "penalty" else s >= 0.5).astype(np.int8)


def run(out: pathlib.Path, config: dict) -> dict:
    """Run or resume the relaxed-design experiment of `config` in `out`; returns the summary. A folder in
    use or holding other settings is refused (`run_folder.hold`)."""
    with run_folder.hold(out, config) as folder:
        return _run(folder)


def _run(folder: run_folder.RunFolder) -> dict:
    config = folder.config
    sim = scene(config)
    params = gradient.DesignParams(config["learning_rate"], config["clip"], config["penalty"], config["steps"])
    w = jnp.asarray(weights(config["designs"]))
    goal = Objective.paper(sim)
    grad_fn = gradient.scalarised_grad_fn(sim, goal.functions, log=config["log"], remat=config["remat"])
    penalty = config["binarize"] == "penalty"
    init, step = (gradient.design_init, gradient.design_step) if penalty else (straight_through_init,
                                                                               straight_through_step)
    state = init(jax.random.PRNGKey(config["seed"]), config["designs"], sim, params)
    leaves, treedef = jax.tree.flatten(state.opt_state)
    history, moved_log, wall = [], [], 0.0
    saved = folder.load()
    if saved is not None:
        opt = jax.tree.unflatten(treedef, [jnp.asarray(saved[f"opt_{i}"]) for i in range(len(leaves))])
        state = gradient.DesignState(jnp.asarray(saved["theta"]), opt, jnp.asarray(saved["step"]))
        history, moved_log = list(saved["objectives"]), list(saved["moved"])
        wall = float(saved["wall_seconds"])
    bar = tqdm(range(int(state.step), params.steps), initial=int(state.step), total=params.steps, desc="step")
    for _ in bar:
        start = time.perf_counter()
        state, objectives, moved = step(state, grad_fn, w, params)
        value = np.asarray(objectives.value)
        history.append(np.exp(value) if config["log"] else value)
        moved_log.append(np.asarray(moved))
        wall += time.perf_counter() - start
        folder.save(theta=np.asarray(state.theta), step=np.asarray(state.step), objectives=np.stack(history),
                    moved=np.stack(moved_log), wall_seconds=wall,
                    **{f"opt_{i}": np.asarray(x) for i, x in enumerate(jax.tree.leaves(state.opt_state))})
        f = history[-1]
        bar.set_postfix(**{g: f"{f[:, i].max():.3g}" for i, g in enumerate(goal.functions)}, stuck=int((~moved).sum()),
                        s_binary=f"{np.mean(np.abs(fractions(state, config['binarize']) - 0.5) > 0.45):.2f}")
    start = time.perf_counter()
    binary = rounded(state, config["binarize"])
    genomes, f, polish_runs = gradient.polish(binary, np.asarray(w), sim, goal.functions, passes=config["polish"],
                                              replicas=config["polish_replicas"])
    wall += time.perf_counter() - start
    confirmed = confirm.confirm(genomes, sim, goal, config["confirm"], config["confirm_seed"], config["confirm_adaptive"])
    return _finish(folder, config, np.asarray(w), binary, genomes, f, confirmed, np.stack(history),
                   np.stack(moved_log), polish_runs, wall, goal.names(sim), goal.labels(sim))


def _finish(folder, config, w, rounded, genomes, f, confirmed, history, moved, polish_runs, wall, names,
            labels) -> dict:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from jaxgran import plot

    valid = np.isfinite(f).all(-1)  # invalid designs carry -inf objectives
    value = lambda x, ok: float(x) if ok else None  # strict JSON: null where not valid
    out = folder.out
    designs = [{"weights": wi.tolist(), "genome": "".join(map(str, g)), "rounded": "".join(map(str, r)),
                "valid": bool(ok), **{n: value(x, ok) for n, x in zip(names, fi)}, "confirmed": c}
               for wi, g, r, fi, ok, c in zip(w, genomes, rounded, f, valid, confirmed)]
    run_folder.write_json(out / "designs.json", designs)
    folder.write("history.npz", lambda file: np.savez(file, objectives=history, moved=moved, genomes=genomes,
                                                      rounded=rounded))
    best = {n: max((c[n] for c in confirmed if c["valid"]), default=None) for n in names}
    summary = {
        "hypervolume": hypervolume(f, REFERENCE),
        "confirmed_hypervolume": confirm.hypervolumes(confirmed, np.zeros(len(confirmed)), 1, names, REFERENCE)[0],
        "hypervolume_reference_point": {n: REFERENCE for n in names},
        **{f"best_{n}": best[n] for n in names},
        "valid_designs": int(valid.sum()),
        "confirmed_valid_designs": sum(c["valid"] for c in confirmed),
        "confirmation": {"replicas": config["confirm"], "seed": config["confirm_seed"],
                         "replica_runs": sum(c["replicas"] for c in confirmed)},  # each record its own (adaptive)
        "gradient_evaluations": int(config["designs"] * len(history)),
        "polish_replica_runs": int(polish_runs),
        "steps_where_a_design_could_not_move": int((~moved).any(-1).sum()),
        "wall_seconds": wall,
        "devices": [str(d) for d in jax.devices()],
    }
    run_folder.write_json(out / "summary.json", summary)
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    relaxed = history[-1]
    ax.scatter(relaxed[:, 0], relaxed[:, 1], marker="x", label="continuous s, last step")
    ax.scatter(f[valid, 0], f[valid, 1], c=w[valid, 0], cmap="viridis", vmin=0, vmax=1,
               label=f"binary, polished, valid (colour: weight of {labels[0]})")
    ax.set_xlabel(labels[0])
    ax.set_ylabel(labels[1])
    plot.log_axes(ax)
    ax.legend(fontsize=8)
    for i in range(history.shape[1]):
        bx.plot(w[i, 0] * np.log(history[:, i, 0]) + w[i, 1] * np.log(history[:, i, 1]), lw=0.8)
    bx.set_xlabel("Adam step")
    bx.set_ylabel("weighted log-objective of each design")
    folder.write("front.png", lambda file: fig.savefig(file, dpi=120, format="png"))  # atomic, as every file
    plt.close(fig)
    return summary
