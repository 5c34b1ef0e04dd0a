"""The paper's NSGA-II experiment: several independent runs advanced together, logged every generation
into a run folder of plain files, resumable bit for bit, and ended by a confirmation of every final
front with fresh replicas (`confirm`).

Noise (docs/search.md, "Noise-aware search"): many driven cases are chaotic, so one trajectory's
objective is one draw from a distribution, and selection on single draws keeps the lucky ones (the
winner's curse). Each new material is measured with `replicas` replicas. With `max_replicas` above
`replicas`, survival is guarded: after the (mu + lambda) selection, every entrant (a survivor that was
not a parent) on the new first front that dominates a member of the previous first front, that is,
an entrant about to demote or evict a member, is measured again before the selection stands, while it
has fewer than `max_replicas` replicas and is either measured once or chaotic in a case
(`measurement`'s criterion: a regular material's replicas agree to ~1e-12, and more would buy nothing).
Its replicas double each time, its objectives are re-scored from all of them, and the selection is
made again, until no such entrant is left. Replicas go only where a single draw could remove a
material from the front. `objective="lcb"` selects on the one-sided lower confidence bound at
`lcb_level` (Student-t) instead of the mean. `replicas = max_replicas = 1`, the paper's protocol, is the
default: at an equal budget neither noise-aware protocol found better confirmed fronts (docs/search.md).
The cost unit is the replica-run, one material measured once (all its driven cases): every one the
search simulates counts, and `budget` stops a run at that many.

Generation `g` of every run draws its randomness from `fold_in(PRNGKey(seed), g)`, and the replicas of
every material simulated in a generation are logged with that generation, so a resumed or extended
run simulates the same replicas in the same batches, and repeats exactly what an uninterrupted one
computes.

Folder (`run_folder`): `config.json`, `generations/` (one file per generation, each written once,
atomically), and at the end `history.npz`, `front.json` (the final front: the search's values, null
for a material invalid in the search, which a front holds only where a run has no valid member, and
the `confirmed` record of each material), the figures of `jaxgran.plot`, and last `summary.json` (the
search's and the confirmed hypervolumes), whose presence marks the run finished.
"""

from __future__ import annotations

import pathlib
import time

import jax
import jax.numpy as jnp
import numpy as np
from tqdm import tqdm

import jaxgran
from jaxgran import measurement
from jaxgran.search import confirm
from jaxgran.search.algorithms import nsga2
from jaxgran.search.runs import run_folder
from jaxgran.search.algorithms.hypervolume import hypervolume
from jaxgran.search.objectives import Objective

REFERENCE = 0.0  # hypervolume reference point: every objective 0


def default_config(**changes) -> dict:
    """The paper's experiment; `functions` (one gate per `Scene.frequencies` entry) and `measure`
    ("gain" or "contrast") say what is maximised (`jaxgran.search.objectives`). `confirm` replicas
    (seed `confirm_seed`, by default `seed + confirm.SEED_OFFSET`) re-measure the final fronts.
    `budget` (replica-runs) and `wall_budget` (seconds of the generations' wall time, over every session
    of a resumed run) stop the search early: no generation starts once the replica-runs are spent, or
    where, at the last generation's cost, it would end past `wall_budget`."""
    config = dict(population=50, generations=250, runs=5, seed=0, preset="physical", dtype=None,
                  crossover=0.2, bit_flip=0.05, distinct=False, functions=["AND", "XOR"], measure="gain",
                  replicas=None, max_replicas=None, objective="mean", lcb_level=0.975, budget=None,
                  wall_budget=None, confirm=confirm.REPLICAS, confirm_seed=None, confirm_adaptive=None, scene={})
    unknown = set(changes) - set(config)
    if unknown:
        raise ValueError(f"unknown experiment settings {sorted(unknown)}")
    config.update(changes)
    config["dtype"] = config["dtype"] or jaxgran.preset(config["preset"]).dtype  # given, else the preset's
    config["replicas"] = 1 if config["replicas"] is None else config["replicas"]
    config["max_replicas"] = config["replicas"] if config["max_replicas"] is None else config["max_replicas"]
    confirm.settle(config)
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
    if not (isinstance(config["lcb_level"], float) and 0.5 <= config["lcb_level"] < 1):
        raise ValueError(f"lcb_level must be a confidence level in [0.5, 1), got {config['lcb_level']!r}")
    if config["budget"] is not None and (not isinstance(config["budget"], int) or config["budget"] < 1):
        raise ValueError(f"budget must be None or an integer >= 1 (replica-runs), got {config['budget']!r}")
    wall = config["wall_budget"]
    if wall is not None and (isinstance(wall, bool) or not isinstance(wall, (int, float)) or not np.isfinite(wall)
                             or wall <= 0):
        raise ValueError(f"wall_budget must be None or a finite number of seconds > 0, got {wall!r}")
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
    them: no replica is simulated twice, and a genome can be given more. What was added since the last
    `take_new` is kept in order, so that a log of it rebuilds the cache exactly (`restore`)."""

    def __init__(self, scene, objective: Objective, seed: int, lcb_level: float | None):
        self.scene, self.objective, self.seed, self.lcb_level = scene, objective, seed, lcb_level
        self.values, self.sound, self.scores, self.new = {}, {}, {}, []
        self.replica_runs = 0

    def add(self, genomes: np.ndarray, replicas: np.ndarray | int) -> None:
        """Measure `replicas` more replicas (one count for all, or one per genome) of each distinct genome
        of `genomes [n, L]`, the next replica indices of each, in one batched call per count."""
        replicas = np.broadcast_to(replicas, len(genomes))
        todo = {}
        for g, r in zip(genomes, replicas):
            todo.setdefault(int(r), {})[g.tobytes()] = None
        for r, group in sorted(todo.items()):
            keys = list(group)
            batch = np.stack([np.frombuffer(k, np.int8) for k in keys])
            first = np.array([len(self.values.get(k, ())) for k in keys])
            values, sound = self.objective.sample(batch, self.scene, r, first, self.seed)
            for k, v, ok in zip(keys, values, sound):
                self.restore(k, v, ok)
                self.new.append((k, v, bool(ok)))

    def restore(self, key: bytes, values: np.ndarray, sound: bool) -> None:
        """Pool replica `values [R, F, K]` into genome `key`'s and re-score it."""
        self.values[key] = values if key not in self.values else np.concatenate([self.values[key], values])
        self.sound[key] = bool(sound) and self.sound.get(key, True)
        self.replica_runs += len(values)
        f, sem = self.objective.score(self.values[key][None], np.array([self.sound[key]]), self.lcb_level)
        self.scores[key] = (f[0], sem[0])

    def objectives(self, genomes: np.ndarray, replicas: int) -> np.ndarray:
        """`[n, M]` objectives of `genomes [n, L]` (`-inf` where invalid), measuring new ones first."""
        new = [g for g in genomes if g.tobytes() not in self.values]
        if new:
            self.add(np.stack(new), replicas)
        return np.stack([self.scores[g.tobytes()][0] for g in genomes])

    def count(self, genome: np.ndarray) -> int:
        return len(self.values[genome.tobytes()])

    def needs_more(self, genome: np.ndarray, most: int) -> bool:
        """Sound, fewer than `most` replicas, and measured once (chaotic or not is unknown) or chaotic
        in a case."""
        k = genome.tobytes()
        n = len(self.values[k])
        if not self.sound[k] or n >= most:
            return False
        if n < 2:
            return True
        return bool(measurement.replica_summary(self.values[k], 0, measurement.chaos_floor(self.scene)).chaotic.any())

    def take_new(self) -> dict:
        """The additions since the last call, as arrays for the log (and forgets them)."""
        new, self.new = self.new, []
        length, shape = self.scene.n_disks, next(iter(self.values.values())).shape[1:]
        return dict(new_genomes=np.array([np.frombuffer(k, np.int8) for k, _, _ in new], np.int8).reshape(-1, length),
                    new_counts=np.array([len(v) for _, v, _ in new], np.int64),
                    new_values=np.concatenate([v for _, v, _ in new]) if new else np.zeros((0, *shape)),
                    new_sound=np.array([ok for _, _, ok in new], bool))

    def replay(self, entry: dict) -> None:
        """Restore the additions of one log entry (`take_new`), in their order."""
        splits = np.cumsum(entry["new_counts"])[:-1]
        for g, v, ok in zip(entry["new_genomes"], np.split(entry["new_values"], splits), entry["new_sound"]):
            self.restore(g.tobytes(), v, ok)


def run(out: pathlib.Path, config: dict) -> dict:
    """Run (or resume, or extend: `generations`, `budget` or `wall_budget` may grow) the experiment of
    `config` in folder `out`; returns the summary. A finished run (every generation done, or a budget
    spent, and its summary written, the last file a run writes) is read back, not confirmed or written
    again. A folder in use or holding other settings is refused (`run_folder.hold`)."""
    with run_folder.hold(out, config, may_change=("generations", "budget", "wall_budget")) as folder:
        return _run(folder)


_ranks = jax.jit(jax.vmap(nsga2.non_dominated_rank))  # of each run's population, `[runs, mu]`


def _guarded(state, previous_front, offspring, f, cache, select, r_max):
    """`select(state, f)`, the selection of `offspring [runs, mu, L]` (objectives `f [runs * mu, M]`)
    into `state`, made again after measuring more each entrant that would demote a member of
    `previous_front [runs, mu]` (bool; module docstring); returns the new state and the offspring
    objectives as re-scored."""
    runs, mu, length = offspring.shape
    while True:
        new = select(state, f)
        population, objectives = np.asarray(new.population), np.asarray(new.objectives)
        if r_max <= 1:
            return new, f
        rank = np.asarray(_ranks(new.objectives))
        suspects = []
        for r in range(runs):
            parents = {g.tobytes() for g in np.asarray(state.population[r])}
            members = np.asarray(state.objectives[r])[previous_front[r]]
            for i in np.flatnonzero(rank[r] == 0):
                g = population[r, i]
                if g.tobytes() in parents or not cache.needs_more(g, r_max):
                    continue
                if np.any(np.all(objectives[r, i] >= members, -1) & np.any(objectives[r, i] > members, -1)):
                    suspects.append(g)
        if not suspects:
            return new, f
        suspects = np.stack(suspects)
        cache.add(suspects, [min(cache.count(g), r_max - cache.count(g)) for g in suspects])
        f = cache.objectives(offspring.reshape(-1, length), 1).reshape(f.shape)
        state = state._replace(objectives=jnp.asarray(
            cache.objectives(np.asarray(state.population).reshape(-1, length), 1).reshape(runs, mu, -1)))


def _run(folder: run_folder.RunFolder) -> dict:
    config = folder.config
    sim = scene(config)
    params = nsga2.Params(config["crossover"], config["bit_flip"])
    runs, mu, length = config["runs"], config["population"], sim.n_disks
    base = jax.random.PRNGKey(config["seed"])
    ask = jax.jit(jax.vmap(nsga2.ask_distinct if config["distinct"] else nsga2.ask, (0, 0, None)))
    goal = objective(config)
    n_obj = len(goal.functions)
    cache = _Cache(sim, goal, config["seed"], config["lcb_level"] if config["objective"] == "lcb" else None)
    r0, r_max = config["replicas"], config["max_replicas"]
    tell = jax.jit(jax.vmap(nsga2.tell, (0, 0, 0, 0, None)))
    keys_of = lambda g: jax.random.split(jax.random.fold_in(base, g), runs)

    log = folder.log()
    for entry in log:
        cache.replay(entry)
    budget, wall_budget = config["budget"], config["wall_budget"]

    def out_of_time() -> bool:  # the next generation, at the last one's cost, would end past wall_budget
        if wall_budget is None or len(log) < 2:
            return False
        return 2 * float(log[-1]["wall_seconds"]) - float(log[-2]["wall_seconds"]) > wall_budget

    spent = budget is not None and cache.replica_runs >= budget
    done = len(log) > config["generations"] or spent or out_of_time()
    summary = folder.out / "summary.json"
    if log and done and summary.exists() and run_folder.read_json(summary)["generations"] == len(log) - 1:
        return run_folder.read_json(summary)  # finished: confirmed and written, left as it is
    if not log:
        start = time.perf_counter()
        first = np.asarray(jax.vmap(lambda k: nsga2.init(k, mu, length))(keys_of(0)))
        f = cache.objectives(first.reshape(-1, length), r0).reshape(runs, mu, n_obj)
        log.append(_log(folder, cache, 0, first, f, time.perf_counter() - start))
    state = nsga2.State(jnp.asarray(log[-1]["population"]), jnp.asarray(log[-1]["objectives"]),
                        jnp.full(runs, len(log) - 1, jnp.int32))

    bar = tqdm(total=budget or config["generations"], initial=cache.replica_runs if budget else len(log) - 1,
               unit="replica-runs" if budget else "generation", desc="NSGA-II")
    for g in range(len(log), config["generations"] + 1):
        if (budget is not None and cache.replica_runs >= budget) or out_of_time():
            break
        start, spent = time.perf_counter(), cache.replica_runs
        keys = keys_of(g)
        offspring = np.asarray(ask(keys, state, params))
        f = cache.objectives(offspring.reshape(-1, length), r0)
        select = lambda state, f: tell(keys, offspring, f.reshape(runs, mu, n_obj), state, params)
        front = np.asarray(_ranks(state.objectives)) == 0
        state, f = _guarded(state, front, offspring, f, cache, select, r_max)
        log.append(_log(folder, cache, g, np.asarray(state.population), np.asarray(state.objectives),
                        float(log[-1]["wall_seconds"]) + time.perf_counter() - start))
        best = np.max(log[-1]["objectives"], axis=(0, 1))
        bar.update(cache.replica_runs - spent if budget else 1)
        bar.set_postfix(**{f"best {n}": f"{b:.3g}" for n, b in zip(goal.names(sim), best)},
                        HV=f"{np.mean([hypervolume(o, REFERENCE) for o in log[-1]['objectives']]):.3g}",
                        generation=g, replica_runs=cache.replica_runs,
                        invalid=int((~np.isfinite(f).all(-1)).sum()))
    bar.close()
    return _finish(folder, config, log, cache)


def _log(folder, cache, g, population, objectives, wall) -> dict:
    """Write generation `g`'s entry (its population, objectives, counters and the replicas simulated for
    it) to the folder's log; returns it."""
    entry = dict(population=population, objectives=objectives, replica_runs=cache.replica_runs,
                 simulated=len(cache.values), wall_seconds=wall, **cache.take_new())
    folder.append(g, **entry)
    return entry


def _finite(value) -> float | None:
    """`value` as a JSON number, None (null) where it is not finite: a material invalid in the search."""
    return float(value) if np.isfinite(value) else None


def _finish(folder, config, log, cache) -> dict:
    from jaxgran import plot

    out, sim, goal = folder.out, scene(config), objective(config)
    names, labels = goal.names(sim), goal.labels(sim)
    genomes = np.stack([e["population"] for e in log])
    objectives = np.stack([e["objectives"] for e in log])
    valid = np.isfinite(objectives).all(-1)  # invalid individuals carry -inf objectives
    hv = np.array([[hypervolume(o, REFERENCE) for o in gen] for gen in objectives])
    replicas = np.array([[cache.count(g) for g in run] for run in genomes[-1]])  # [runs, mu]
    folder.write("history.npz", lambda file: np.savez(
        file, genomes=genomes, objectives=objectives, valid=valid, hypervolume=hv,
        simulated=np.array([e["simulated"] for e in log]), replica_runs=np.array([e["replica_runs"] for e in log]),
        final_replicas=replicas))

    front, bits = [], []
    for r in range(config["runs"]):
        f = objectives[-1, r]
        kept = {genomes[-1, r, i].tobytes(): i for i in reversed(nsga2.first_front(f))}  # first copy of each
        for i in sorted(kept.values()):
            key = genomes[-1, r, i].tobytes()
            mean, sem = (a[0] for a in goal.score(cache.values[key][None], np.array([cache.sound[key]])))
            point = {"run": r, "genome": "".join(map(str, genomes[-1, r, i])),
                     **{n: _finite(v) for n, v in zip(names, mean)},
                     **{f"{n}_sem": float(e) if np.isfinite(e) else None for n, e in zip(names, sem)},
                     "replicas": int(replicas[r, i])}
            if config["objective"] == "lcb":
                point["lcb"] = {n: _finite(v) for n, v in zip(names, f[i])}
            front.append(point)
            bits.append(genomes[-1, r, i])
    start = time.perf_counter()
    bits = np.array(bits, np.int8).reshape(-1, sim.n_disks)
    records = confirm.confirm(bits, sim, goal, config["confirm"], config["confirm_seed"], config["confirm_adaptive"])
    for p, record in zip(front, records):
        p["confirmed"] = record
    confirm_wall = time.perf_counter() - start
    distinct = len({b.tobytes() for b in bits})
    run_folder.write_json(out / "front.json", front)

    confirmed = confirm.hypervolumes([p["confirmed"] for p in front], [p["run"] for p in front], config["runs"], names,
                                     REFERENCE)
    best, points = {}, [p["confirmed"] for p in front if p["confirmed"]["valid"]]
    for n in names:
        top = max(points, key=lambda c: c[n], default=None)
        best[f"best_{n}"] = None if top is None else top[n]
        best[f"best_{n}_sem"] = None if top is None else top[f"{n}_sem"]
    summary = {
        "hypervolume_reference_point": {n: REFERENCE for n in names},
        "search_hypervolume": {**confirm.summary(hv[-1]), "of": "lcb" if config["objective"] == "lcb" else "means"},
        "confirmed_hypervolume": confirm.summary(confirmed),
        **best,
        "confirmation": {"replicas": config["confirm"], "seed": config["confirm_seed"],
                         "materials": distinct,
                         "replica_runs": sum({p["genome"]: p["confirmed"]["replicas"] for p in front}.values()),
                         "wall_seconds": confirm_wall},
        "generations": len(log) - 1,
        "replica_runs": int(log[-1]["replica_runs"]),
        "distinct_materials_simulated": int(log[-1]["simulated"]),
        "distinct_final_materials_per_run": [len({g.tobytes() for g in genomes[-1, r]}) for r in range(config["runs"])],
        "wall_seconds": float(log[-1]["wall_seconds"]),
        "devices": [str(d) for d in jax.devices()],
    }
    plot.progress(objectives, labels, out / "progress.png")
    if len(names) >= 2:
        plot.fronts(objectives[:, 0], labels, out / "fronts.png")
        plot.confirmed_front(front, names, labels, out / "confirmed_front.png")
    plot.pareto_configs(front, names, sim, out / "pareto_configs.png")
    run_folder.write_json(out / "summary.json", summary)  # last: a folder with its summary is finished
    return summary
