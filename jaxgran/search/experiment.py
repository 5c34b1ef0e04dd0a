"""The paper's NSGA-II experiment, noise-aware: several independent runs advanced together,
checkpointed every generation into a run folder of plain files, resumable bit for bit.

Noise (docs/search.md, "Noise-aware search"): every driven case is chaotic for many materials, so one
trajectory's objective is one draw from a distribution, and selection on single draws picks the lucky
ones (the winner's curse). Here each new material is measured with `replicas` replicas; each material
that survives a generation on the first non-dominated front gets `replicas` more, up to `max_replicas`,
unless its replicas already show it regular (dynamic resampling by rank and by noise, after Siegmund, Ng
and Deb: the longer a material is trusted, the better it is measured, and only where noise can mislead
selection), and its objectives are re-scored from all its replicas before the next selection. `objective="lcb"` selects on `mean - lcb_k * sem` instead of the
mean. `replicas = max_replicas = 1` is the paper's protocol, the gecco2022 default. The cost unit is
the replica-run: one material measured once (all its driven cases); `budget` stops a run at that many.

Generation `g` of every run draws its randomness from `fold_in(PRNGKey(seed), g)`, and the replicas of
every simulated material are checkpointed with the populations, so a resumed or extended run simulates
the same replicas in the same batches, and repeats exactly what an uninterrupted one computes.

Folder (`run_folder`): `config.json`, `checkpoint.npz` (rewritten atomically each generation), and at
the end `history.npz`, `front.json`, `summary.json` and the figures of `jaxgran.plot`.
"""

from __future__ import annotations

import json
import pathlib
import time

import jax
import jax.numpy as jnp
import numpy as np
from tqdm import tqdm

import jaxgran
from jaxgran import measurement
from jaxgran.search import nsga2, run_folder
from jaxgran.search.hypervolume import hypervolume
from jaxgran.search.objectives import Objective

REFERENCE = 0.0  # hypervolume reference point: every objective 0


def default_config(**changes) -> dict:
    """The paper's experiment; `functions` (one gate per `Scene.frequencies` entry) and `measure`
    ("gain" or "contrast") say what is maximised (`jaxgran.search.objectives`)."""
    config = dict(population=50, generations=250, runs=5, seed=0, preset="physical", dtype=None,
                  crossover=0.2, bit_flip=0.05, distinct=False, functions=["AND", "XOR"], measure="gain",
                  replicas=None, max_replicas=None, objective="mean", lcb_k=2.0, budget=None, scene={})
    unknown = set(changes) - set(config)
    if unknown:
        raise ValueError(f"unknown experiment settings {sorted(unknown)}")
    config.update(changes)
    config["dtype"] = config["dtype"] or jaxgran.preset(config["preset"]).dtype  # given, else the preset's
    paper = config["preset"] == "gecco2022"
    config["replicas"] = 1 if config["replicas"] is None else config["replicas"]
    config["max_replicas"] = (1 if paper else 8) if config["max_replicas"] is None else config["max_replicas"]
    for name in ("population", "generations", "runs", "replicas", "max_replicas"):
        if not isinstance(config[name], int) or config[name] < 1:
            raise ValueError(f"{name} must be an integer >= 1, got {config[name]!r}")
    if config["max_replicas"] < config["replicas"]:
        raise ValueError(f"max_replicas must be >= replicas ({config['replicas']}), got {config['max_replicas']}")
    if config["objective"] not in ("mean", "lcb"):
        raise ValueError(f"objective must be 'mean' or 'lcb', got {config['objective']!r}")
    if config["objective"] == "lcb" and (config["replicas"] < 2 or config["measure"] != "gain"):
        raise ValueError("objective 'lcb' needs replicas >= 2 (a standard error) and measure 'gain' (a contrast "
                         f"is already the worst replica's), got replicas={config['replicas']}, "
                         f"measure={config['measure']!r}")
    if not (isinstance(config["lcb_k"], (int, float)) and config["lcb_k"] > 0):
        raise ValueError(f"lcb_k must be a number > 0, got {config['lcb_k']!r}")
    if config["budget"] is not None and (not isinstance(config["budget"], int) or config["budget"] < 1):
        raise ValueError(f"budget must be None or an integer >= 1 (replica-runs), got {config['budget']!r}")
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
    """The replicas of every genome simulated so far, pooled per genome, and the objectives scored from
    them: no replica is simulated twice, and a genome can be given more."""

    def __init__(self, scene, objective: Objective, seed: int, lcb_k: float):
        self.scene, self.objective, self.seed, self.k = scene, objective, seed, lcb_k
        self.values, self.sound, self.scores = {}, {}, {}
        self.replica_runs = 0

    def add(self, genomes: np.ndarray, replicas: int) -> None:
        """Measure `replicas` more replicas of each distinct genome of `genomes [n, L]` (the next replica
        indices of each), in one batched call."""
        keys = list(dict.fromkeys(g.tobytes() for g in genomes))
        batch = np.stack([np.frombuffer(k, np.int8) for k in keys])
        first = np.array([len(self.values.get(k, ())) for k in keys])
        values, sound = self.objective.sample(batch, self.scene, replicas, first, self.seed)
        self.replica_runs += len(keys) * replicas
        for k, v, ok in zip(keys, values, sound):
            self.restore(k, v, ok)

    def restore(self, key: bytes, values: np.ndarray, sound: bool) -> None:
        """Pool replica `values [R, F, K]` into genome `key`'s and re-score it."""
        self.values[key] = values if key not in self.values else np.concatenate([self.values[key], values])
        self.sound[key] = bool(sound) and self.sound.get(key, True)
        f, sem = self.objective.score(self.values[key][None], np.array([self.sound[key]]), self.k)
        self.scores[key] = (f[0], sem[0])

    def objectives(self, genomes: np.ndarray, replicas: int) -> np.ndarray:
        """`[n, M]` objectives of `genomes [n, L]` (`-inf` where invalid), measuring new ones first."""
        new = [g for g in genomes if g.tobytes() not in self.values]
        if new:
            self.add(np.stack(new), replicas)
        return np.stack([self.scores[g.tobytes()][0] for g in genomes])

    def resample(self, genomes: np.ndarray, replicas: int, most: int) -> None:
        """Give each genome of `genomes [n, L]` that needs it `replicas` more replicas (capped at `most`),
        grouped by how many it gets. A genome needs more while it is sound, has fewer than `most`, and
        is either measured once (chaotic or not is unknown) or chaotic in a case (`measurement`'s
        criterion): a regular material's replicas agree to ~1e-12, and more of them would buy nothing."""
        todo = {}
        for g in genomes:
            k = g.tobytes()
            n = len(self.values[k])
            if self.sound[k] and n < most and (n < 2 or self._chaotic(k)):
                todo.setdefault(min(replicas, most - n), {})[k] = g
        for extra, group in sorted(todo.items()):
            self.add(np.stack(list(group.values())), extra)

    def _chaotic(self, key: bytes) -> bool:
        floor = measurement.chaos_floor(self.scene, measurement.JITTER[self.scene.dtype])
        return bool(measurement.replica_summary(self.values[key], 0, floor).chaotic.any())

    def arrays(self) -> dict:
        keys = list(self.values)
        return dict(cache_genomes=np.stack([np.frombuffer(k, np.int8) for k in keys]),
                    cache_counts=np.array([len(self.values[k]) for k in keys]),
                    cache_values=np.concatenate([self.values[k] for k in keys]),
                    cache_sound=np.array([self.sound[k] for k in keys]), replica_runs=self.replica_runs)

    def load(self, saved: dict) -> None:
        splits = np.cumsum(saved["cache_counts"])[:-1]
        for g, v, ok in zip(saved["cache_genomes"], np.split(saved["cache_values"], splits), saved["cache_sound"]):
            self.restore(g.tobytes(), v, ok)
        self.replica_runs = int(saved["replica_runs"])


def run(out: pathlib.Path, config: dict) -> dict:
    """Run (or resume, or extend: `generations` may grow) the experiment of `config` in folder `out`;
    returns the summary. A folder in use or holding other settings is refused (`run_folder.hold`)."""
    with run_folder.hold(out, config, may_change=("generations", "budget")) as folder:
        return _run(folder)


def _run(folder: run_folder.RunFolder) -> dict:
    config = folder.config
    sim = scene(config)
    params = nsga2.Params(config["crossover"], config["bit_flip"])
    runs, mu, length = config["runs"], config["population"], sim.n_disks
    base = jax.random.PRNGKey(config["seed"])
    ask = jax.jit(jax.vmap(nsga2.ask_distinct if config["distinct"] else nsga2.ask, (0, 0, None)))
    goal = objective(config)
    n_obj = len(goal.functions)
    cache = _Cache(sim, goal, config["seed"], config["lcb_k"] if config["objective"] == "lcb" else 0.0)
    r0, r_max = config["replicas"], config["max_replicas"]
    tell = jax.jit(jax.vmap(nsga2.tell, (0, 0, 0, 0, None)))

    saved = folder.load()
    if saved is not None:
        genomes, objectives = list(saved["genomes"]), list(saved["objectives"])
        wall, simulated = float(saved["wall_seconds"]), list(saved["simulated"])
        cost = list(saved["cost"])
        cache.load(saved)
    else:
        keys = jax.random.split(jax.random.fold_in(base, 0), runs)
        first = np.asarray(jax.vmap(lambda k: nsga2.init(k, mu, length))(keys))
        start = time.perf_counter()
        genomes, objectives = [first], [cache.objectives(first.reshape(-1, length), r0).reshape(runs, mu, n_obj)]
        wall, simulated, cost = time.perf_counter() - start, [len(cache.values)], [cache.replica_runs]
        _save_checkpoint(folder, cache, genomes, objectives, simulated, cost, wall)
    state = nsga2.State(jnp.asarray(genomes[-1]), jnp.asarray(objectives[-1]),
                        jnp.full(runs, len(genomes) - 1, jnp.int32))

    budget = config["budget"]
    bar = tqdm(total=budget or config["generations"], initial=cost[-1] if budget else len(genomes) - 1,
               unit="replica-runs" if budget else "generation", desc="NSGA-II")
    for g in range(len(genomes), config["generations"] + 1):
        if budget is not None and cache.replica_runs >= budget:
            break
        start, spent = time.perf_counter(), cache.replica_runs
        keys = jax.random.split(jax.random.fold_in(base, g), runs)
        offspring = np.asarray(ask(keys, state, params))
        f = cache.objectives(offspring.reshape(-1, length), r0)
        state = tell(keys, state, offspring, f.reshape(runs, mu, n_obj), params)
        population = np.asarray(state.population)
        front = np.asarray(jax.vmap(nsga2.non_dominated_rank)(state.objectives)) == 0
        cache.resample(population[front], r0, r_max)  # the surviving front: more replicas, re-scored
        state = state._replace(objectives=jnp.asarray(
            cache.objectives(population.reshape(-1, length), r0).reshape(runs, mu, n_obj)))
        wall += time.perf_counter() - start
        genomes.append(population)
        objectives.append(np.asarray(state.objectives))
        simulated.append(len(cache.values))
        cost.append(cache.replica_runs)
        _save_checkpoint(folder, cache, genomes, objectives, simulated, cost, wall)
        best = np.max(objectives[-1], axis=(0, 1))
        bar.update(cache.replica_runs - spent if budget else 1)
        bar.set_postfix(**{f"best {n}": f"{b:.3g}" for n, b in zip(goal.names(sim), best)},
                        HV=f"{np.mean([hypervolume(o, REFERENCE) for o in objectives[-1]]):.3g}",
                        generation=g, replica_runs=cache.replica_runs,
                        invalid=int((~np.isfinite(f).all(-1)).sum()))
    bar.close()
    return _finish(folder.out, config, np.stack(genomes), np.stack(objectives), np.array(simulated),
                   np.array(cost), wall, cache)


def _save_checkpoint(folder, cache, genomes, objectives, simulated, cost, wall):
    folder.save(genomes=np.stack(genomes), objectives=np.stack(objectives), simulated=np.array(simulated),
                cost=np.array(cost), wall_seconds=wall, **cache.arrays())


def _finish(out, config, genomes, objectives, simulated, cost, wall, cache) -> dict:
    from jaxgran import plot

    sim, goal = scene(config), objective(config)
    names, labels = goal.names(sim), goal.labels(sim)
    valid = np.isfinite(objectives).all(-1)  # invalid individuals carry -inf objectives
    hv = np.array([[hypervolume(o, REFERENCE) for o in gen] for gen in objectives])
    replicas = np.array([[len(cache.values[g.tobytes()]) for g in run] for run in genomes[-1]])  # [runs, mu]
    np.savez(out / "history.npz", genomes=genomes, objectives=objectives, valid=valid, hypervolume=hv,
             simulated=simulated, replica_runs=cost, final_replicas=replicas)
    front = []
    for r in range(config["runs"]):
        f = objectives[-1, r]
        rank = np.asarray(nsga2.non_dominated_rank(f))
        seen = set()
        for i in np.flatnonzero((rank == 0) & np.isfinite(f).all(-1)):
            genome = "".join(map(str, genomes[-1, r, i]))
            if genome not in seen:
                seen.add(genome)
                key = genomes[-1, r, i].tobytes()  # reported: the replica means (lcb selects on a bound)
                mean, sem = (a[0] for a in goal.score(cache.values[key][None], np.array([cache.sound[key]])))
                front.append({"run": r, "genome": genome, **{n: float(v) for n, v in zip(names, mean)},
                              **{f"{n}_sem": float(e) if np.isfinite(e) else None for n, e in zip(names, sem)},
                              "replicas": int(replicas[r, i])})
    (out / "front.json").write_text(json.dumps(front, indent=1, allow_nan=False))
    n_generations = len(genomes) - 1
    best = np.max(objectives[-1], axis=(0, 1))  # -inf: no valid individual
    summary = {
        "hypervolume_reference_point": {n: REFERENCE for n in names},
        "final_hypervolume": {"per_run": hv[-1].tolist(), "mean": float(hv[-1].mean()), "std": float(hv[-1].std())},
        **{f"best_{n}": float(b) if np.isfinite(b) else None for n, b in zip(names, best)},
        "generations": n_generations,
        "evaluations": int(config["runs"] * config["population"] * (n_generations + 1)),
        "distinct_materials_simulated": int(simulated[-1]),
        "replica_runs": int(cost[-1]),
        "distinct_final_materials_per_run": [len({g.tobytes() for g in genomes[-1, r]}) for r in range(config["runs"])],
        "wall_seconds": wall,
        "devices": [str(d) for d in jax.devices()],
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=1, allow_nan=False))
    plot.progress(objectives, labels, out / "progress.png")
    if len(names) >= 2:
        plot.fronts(objectives[:, 0], labels, out / "fronts.png")
    plot.pareto_configs(front, names, sim, out / "pareto_configs.png")
    return summary
