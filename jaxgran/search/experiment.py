"""The paper's NSGA-II experiment: several independent runs advanced together, checkpointed every
generation into a run folder of plain files, resumable bit for bit.

Generation `g` of every run draws its randomness from `fold_in(PRNGKey(seed), g)`, and the cache of
simulated materials is checkpointed with the populations, so a resumed or extended run simulates the
same new materials in the same batches, and repeats exactly what an uninterrupted one computes.

Folder: `config.json`, `checkpoint.npz` (rewritten atomically each generation), and at the end
`history.npz`, `front.json`, `summary.json` and the figures of `jaxgran.plot`.
"""

from __future__ import annotations

import json
import os
import pathlib
import time

import jax
import jax.numpy as jnp
import numpy as np
from tqdm import tqdm

import jaxgran
from jaxgran import evaluation
from jaxgran.search import nsga2
from jaxgran.search.objectives import Objective

REFERENCE = 0.0  # hypervolume reference point: every objective 0


def default_config(**changes) -> dict:
    """The paper's experiment; `functions` (one gate per `Scene.frequencies` entry) and `measure`
    ("gain" or "contrast") say what is maximised (`jaxgran.search.objectives`)."""
    config = dict(population=50, generations=250, runs=5, seed=0, preset="physical", dtype="float64",
                  crossover=0.2, bit_flip=0.05, distinct=False, functions=["AND", "XOR"], measure="gain",
                  scene={})
    unknown = set(changes) - set(config)
    if unknown:
        raise ValueError(f"unknown experiment settings {sorted(unknown)}")
    config.update(changes)
    for name in ("population", "generations", "runs"):
        if not isinstance(config[name], int) or config[name] < 1:
            raise ValueError(f"{name} must be an integer >= 1, got {config[name]!r}")
    for name in ("crossover", "bit_flip"):
        if not 0.0 <= config[name] <= 1.0:
            raise ValueError(f"{name} must be a probability in [0, 1], got {config[name]!r}")
    objective(config).check(scene(config))  # validates the scene and objective settings
    return config


def scene(config: dict):
    """The Scene of an experiment: its preset and dtype, with the `scene` field changes applied."""
    changes = {k: tuple(v) if isinstance(v, list) else v for k, v in config["scene"].items()}
    return jaxgran.preset(config["preset"], dtype=config["dtype"], **changes)


def objective(config: dict) -> Objective:
    return Objective(tuple(config["functions"]), config["measure"])


class _Cache:
    """Objectives of every genome simulated so far: no material is simulated twice."""

    def __init__(self, scene, objective: Objective):
        self.scene, self.objective, self.known = scene, objective, {}

    def objectives(self, genomes: np.ndarray) -> np.ndarray:
        """`[n, M]` objectives of `genomes [n, L]`, `-inf` where invalid."""
        keys = [g.tobytes() for g in genomes]
        new = list(dict.fromkeys(k for k in keys if k not in self.known))
        if new:
            batch = np.stack([np.frombuffer(k, np.int8) for k in new])
            size = evaluation.bucket(len(batch))
            padded = np.concatenate([batch, np.repeat(batch[:1], size - len(batch), axis=0)])
            self.known.update(zip(new, self.objective(padded, self.scene)[: len(new)]))
        return np.stack([self.known[k] for k in keys])


def save_atomic(path: pathlib.Path, **arrays):
    """Write an NPZ so that a kill leaves either the old file or the new one, never half of one."""
    tmp = path.with_name(path.stem + ".tmp.npz")
    np.savez(tmp, **arrays)
    os.replace(tmp, path)


def run(out: pathlib.Path, config: dict) -> dict:
    """Run (or resume, or extend) the experiment of `config` in folder `out`; returns the summary."""
    out.mkdir(parents=True, exist_ok=True)
    config = json.loads(json.dumps(config))  # as it reads back from config.json (tuples become lists)
    config_path = out / "config.json"
    if config_path.exists():
        previous = json.loads(config_path.read_text())
        differ = {k: (previous.get(k), v) for k, v in config.items() if k != "generations" and previous.get(k) != v}
        if differ:
            raise ValueError(f"{out} holds a run with other settings (old, new): {differ}; "
                             "use another --out")
    config_path.write_text(json.dumps(config, indent=1))
    sim = scene(config)
    params = nsga2.Params(config["crossover"], config["bit_flip"])
    runs, mu, length = config["runs"], config["population"], sim.n_disks
    base = jax.random.PRNGKey(config["seed"])
    ask = jax.jit(jax.vmap(nsga2.ask_distinct if config["distinct"] else nsga2.ask, (0, 0, None)))
    goal = objective(config)
    n_obj = len(goal.functions)
    cache = _Cache(sim, goal)
    tell = jax.jit(jax.vmap(nsga2.tell, (0, 0, 0, 0, None)))

    checkpoint = out / "checkpoint.npz"
    if checkpoint.exists():
        saved = dict(np.load(checkpoint))
        genomes, objectives = list(saved["genomes"]), list(saved["objectives"])
        wall, simulated = float(saved["wall_seconds"]), list(saved["simulated"])
        cache.known.update((g.tobytes(), f) for g, f in zip(saved["cache_genomes"], saved["cache_objectives"]))
    else:
        keys = jax.random.split(jax.random.fold_in(base, 0), runs)
        first = np.asarray(jax.vmap(lambda k: nsga2.init(k, mu, length))(keys))
        start = time.perf_counter()
        genomes, objectives = [first], [cache.objectives(first.reshape(-1, length)).reshape(runs, mu, n_obj)]
        wall, simulated = time.perf_counter() - start, [len(cache.known)]
        _save_checkpoint(checkpoint, cache, genomes, objectives, simulated, wall)
    state = nsga2.State(jnp.asarray(genomes[-1]), jnp.asarray(objectives[-1]),
                        jnp.full(runs, len(genomes) - 1, jnp.int32))

    done = len(genomes) - 1
    bar = tqdm(range(done + 1, config["generations"] + 1), initial=done, total=config["generations"],
               desc="generation")
    for g in bar:
        start = time.perf_counter()
        keys = jax.random.split(jax.random.fold_in(base, g), runs)
        offspring = np.asarray(ask(keys, state, params))
        f = cache.objectives(offspring.reshape(-1, length))
        state = tell(keys, state, offspring, f.reshape(runs, mu, n_obj), params)
        wall += time.perf_counter() - start
        genomes.append(np.asarray(state.population))
        objectives.append(np.asarray(state.objectives))
        simulated.append(len(cache.known))
        _save_checkpoint(checkpoint, cache, genomes, objectives, simulated, wall)
        best = np.max(objectives[-1], axis=(0, 1))
        bar.set_postfix(**{f"best {n}": f"{b:.3g}" for n, b in zip(goal.names(sim), best)},
                        HV=f"{np.mean([nsga2.hypervolume(o, REFERENCE) for o in objectives[-1]]):.3g}",
                        evals_per_s=f"{runs * mu / (time.perf_counter() - start):.0f}",
                        invalid=int((~np.isfinite(f).all(-1)).sum()))
    return _finish(out, config, np.stack(genomes), np.stack(objectives), np.array(simulated), wall)


def _save_checkpoint(path, cache, genomes, objectives, simulated, wall):
    known = list(cache.known.items())
    save_atomic(path, genomes=np.stack(genomes), objectives=np.stack(objectives),
          simulated=np.array(simulated), wall_seconds=wall,
          cache_genomes=np.stack([np.frombuffer(k, np.int8) for k, _ in known]),
          cache_objectives=np.stack([f for _, f in known]))


def _finish(out, config, genomes, objectives, simulated, wall) -> dict:
    from jaxgran import plot

    sim, goal = scene(config), objective(config)
    names, labels = goal.names(sim), goal.labels(sim)
    valid = np.isfinite(objectives).all(-1)  # invalid individuals carry -inf objectives
    hv = np.array([[nsga2.hypervolume(o, REFERENCE) for o in gen] for gen in objectives])
    np.savez(out / "history.npz", genomes=genomes, objectives=objectives, valid=valid, hypervolume=hv,
             simulated=simulated)
    front = []
    for r in range(config["runs"]):
        f = objectives[-1, r]
        rank = np.asarray(nsga2.non_dominated_rank(f))
        seen = set()
        for i in np.flatnonzero((rank == 0) & np.isfinite(f).all(-1)):
            genome = "".join(map(str, genomes[-1, r, i]))
            if genome not in seen:
                seen.add(genome)
                front.append({"run": r, "genome": genome, **{n: float(v) for n, v in zip(names, f[i])}})
    (out / "front.json").write_text(json.dumps(front, indent=1))
    n_generations = len(genomes) - 1
    summary = {
        "hypervolume_reference_point": {n: REFERENCE for n in names},
        "final_hypervolume": {"per_run": hv[-1].tolist(), "mean": float(hv[-1].mean()), "std": float(hv[-1].std())},
        **{f"best_{n}": float(np.max(objectives[-1, ..., i])) for i, n in enumerate(names)},
        "generations": n_generations,
        "evaluations": int(config["runs"] * config["population"] * (n_generations + 1)),
        "distinct_materials_simulated": int(simulated[-1]),
        "distinct_final_materials_per_run": [len({g.tobytes() for g in genomes[-1, r]}) for r in range(config["runs"])],
        "wall_seconds": wall,
        "devices": [str(d) for d in jax.devices()],
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    plot.progress(objectives, labels, out / "progress.png")
    if len(names) >= 2:
        plot.fronts(objectives[:, 0], labels, out / "fronts.png")
    plot.pareto_configs(front, names, sim, out / "pareto_configs.png")
    return summary
