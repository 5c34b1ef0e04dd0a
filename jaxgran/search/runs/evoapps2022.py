"""The EvoApplications 2022 experiment ("Evolution of Acoustic Logic Gates in Granular Metamaterials"):
single-objective AFPO on AND-ness or on XOR-ness, in the mass-contrast or the stiffness-contrast model.

Their settings (AtoosaParsa/AcousticLogicGates; docs/search.md, "Beyond the paper"): AFPO by their rules
(`afpo`, `rules="evoapps2022"`), population 50, 200 generations, each bit flipped with probability
0.05, new genomes uniform; both gates at w = 7; each model as their code has it (`scene.evoapps2022_mass`,
`scene.evoapps2022_stiffness`). Each material is measured once (one trajectory, replica 0), as theirs
were; `runs` runs go side by side, every generation's new genomes of all runs in one evaluation (a
genome measured before is not simulated again: the measurement is deterministic). The search may use a
measured shortcut (`search_changes`: for the mass model FIRE instead of the steepest descent, the same
minimum, docs/search.md); the confirmation uses the preset itself.

Folder: `config.json`; `checkpoint.npz` (every run's AFPO state after the last finished generation);
`generations/` (per generation: each run's best and mean fitness of the valid, invalid count and best
genome, and the session's seconds so far); `summary.json` (each run's final best, as searched, null
where a run's whole final population is invalid, and confirmed with `confirm` fresh replicas;
`confirmed_median` null where no best is valid when confirmed); `history.npz` (the curves).
A run resumes and extends from its checkpoint and its log, which holds the curves of every generation
done (docs/evoapps2022's committed arms hold both, so they extend). A folder with the checkpoint but not
the whole log (a partial copy: `history.npz` keeps the curves, not the invalid counts) is read back at
its own `generations` and refused beyond them: run it again from the start in a new folder (an arm
takes 15 to 25 minutes on 2 CPU cores, its `wall_seconds_this_session`).
"""

from __future__ import annotations

import pathlib
import time

import jax
import jax.numpy as jnp
import numpy as np
from tqdm import tqdm

import jaxgran
from jaxgran.search import confirm
from jaxgran.search.algorithms import afpo
from jaxgran.search.objectives import Objective
from jaxgran.search.runs import run_folder

MODELS = ("mass", "stiffness")
GATES = ("AND", "XOR")
SHORTCUTS = {"mass": {"relaxation": "fire"}, "stiffness": {}}  # the search's default `search_changes`


def default_config(**changes) -> dict:
    """`runs` AFPO runs of `gate` in `model` (their settings, module docstring), seeds from `seed`, each
    final best confirmed with `confirm` fresh replicas (seed `confirm_seed`, default `seed +
    confirm.SEED_OFFSET`). `search_changes`: Scene fields the search changes (default `SHORTCUTS`)."""
    config = dict(model="mass", gate="AND", runs=10, population=50, generations=200, bit_flip=0.05, seed=0,
                  confirm=confirm.REPLICAS, confirm_seed=None, confirm_adaptive=None, search_changes=None)
    unknown = set(changes) - set(config)
    if unknown:
        raise ValueError(f"unknown settings {sorted(unknown)}; known: {sorted(config)}")
    config.update(changes)
    if config["model"] not in MODELS:
        raise ValueError(f"model must be one of {MODELS}, got {config['model']!r}")
    if config["gate"] not in GATES:
        raise ValueError(f"gate must be one of {GATES}, got {config['gate']!r}")
    for name, low in (("runs", 1), ("population", 3), ("generations", 1)):
        if isinstance(config[name], bool) or not isinstance(config[name], int) or config[name] < low:
            raise ValueError(f"{name} must be an integer >= {low}, got {config[name]!r}")
    if not isinstance(config["bit_flip"], (int, float)) or not 0 < config["bit_flip"] <= 1:
        raise ValueError(f"bit_flip must be a probability in (0, 1], got {config['bit_flip']!r}")
    if config["search_changes"] is None:
        config["search_changes"] = dict(SHORTCUTS[config["model"]])
    confirm.settle(config)
    search_scene(config)  # every setting checked before any work
    return config


def scene(config: dict) -> jaxgran.Scene:
    """The model's preset: what the confirmation measures."""
    return jaxgran.preset(f"evoapps2022_{config['model']}")


def search_scene(config: dict) -> jaxgran.Scene:
    """The preset with the search's measured shortcut (`search_changes`)."""
    return scene(config).replace(**config["search_changes"])


def problem(n: int, bit_flip: float) -> afpo.Problem:
    """Binary genomes of `n` disks: uniform new ones, each bit flipped with probability `bit_flip`."""
    return afpo.Problem(
        random=lambda k: jax.random.bernoulli(k, 0.5, (n,)).astype(jnp.int8),
        mutate=lambda k, g: jnp.where(jax.random.bernoulli(k, bit_flip, g.shape), 1 - g, g),
        close=lambda a, b: jnp.bool_(False))


def run(out: pathlib.Path, config: dict) -> dict:
    """Run (or resume, or extend: `generations` may grow) the experiment of `config` in folder `out`;
    returns the summary. A folder in use or holding other settings is refused (`run_folder.hold`)."""
    with run_folder.hold(out, config, may_change=("generations",)) as folder:
        return _run(folder)


def _run(folder: run_folder.RunFolder) -> dict:
    config = folder.config
    sim, objective = search_scene(config), Objective(functions=(config["gate"],))
    runs, size, n = config["runs"], config["population"], sim.n_disks
    prob = problem(n, config["bit_flip"])
    base = jax.random.PRNGKey(config["seed"])
    ask = jax.jit(jax.vmap(lambda k, s: afpo.ask(k, s, prob, "evoapps2022")))
    tell = jax.jit(jax.vmap(lambda k, o, f, s: afpo.tell(k, o, f, s, prob, rules="evoapps2022")))
    saved = folder.load()
    done = 0 if saved is None else int(saved["generations_done"])
    summary = folder.out / "summary.json"  # written last: the run is finished
    if done >= config["generations"] and summary.exists() and run_folder.read_json(summary)["generations"] == done:
        return run_folder.read_json(summary)
    if len(folder.log()) < done:  # the curves of the generations done cannot be rebuilt
        raise ValueError(f"{folder.out} holds a checkpoint after generation {done} but no generations log of them "
                         f"({folder.out / run_folder.LOG}): it cannot be resumed or extended; run it from the start "
                         "in a new --out")
    if saved is None:
        states = jax.vmap(lambda k: afpo.init(k, size, prob, 1))(jax.random.split(base, runs))
        first = 0
    else:
        states = afpo.State(*(jnp.asarray(saved[name]) for name in afpo.State._fields))
        first = done
    cache: dict[bytes, float] = {}
    simulated = 0
    start = time.perf_counter()

    def fitness(genomes: np.ndarray) -> np.ndarray:
        """Fitness `[..., 1]` of genomes `[..., N]`: each new genome measured once, `-inf` where invalid."""
        nonlocal simulated
        flat = np.asarray(genomes, np.int8).reshape(-1, n)
        new = np.unique(np.array([g for g in flat if g.tobytes() not in cache]).reshape(-1, n), axis=0)
        if len(new):
            f = objective(new, sim, replicas=1)[:, 0]
            cache.update({g.tobytes(): float(v) for g, v in zip(new, f)})
            simulated += len(new)
        return np.array([cache[g.tobytes()] for g in flat]).reshape(genomes.shape[:-1] + (1,))

    with tqdm(range(first, config["generations"]), desc=f"AFPO {config['model']} {config['gate']}",
              unit="generation", initial=first, total=config["generations"]) as bar:
        for g in bar:
            if g == 0:
                states = jax.vmap(afpo.start)(states, jnp.asarray(fitness(np.asarray(states.genomes))))
            else:
                k_ask, k_tell = jax.random.split(jax.random.fold_in(base, g))
                offspring = ask(jax.random.split(k_ask, runs), states)
                f = jnp.asarray(fitness(np.asarray(offspring.genomes)))
                states = tell(jax.random.split(k_tell, runs), offspring, f, states)
            population = np.asarray(states.fitness[..., 0])
            top = population.argmax(1)  # their best: the fittest, the first of ties (a stable sort)
            finite = np.where(np.isfinite(population), population, np.nan)
            folder.append(g, best=population.max(1), mean=np.nanmean(finite, 1), invalid=(~np.isfinite(population)).sum(1),
                          best_genome=np.asarray(states.genomes)[np.arange(runs), top],
                          seconds=np.float64(time.perf_counter() - start))
            folder.save(**{name: np.asarray(getattr(states, name)) for name in afpo.State._fields},
                        generations_done=np.int64(g + 1))
            bar.set_postfix(best=f"{population.max():.3g}", simulated=simulated)
    return _finish(folder, config, time.perf_counter() - start, simulated)


def _finish(folder: run_folder.RunFolder, config: dict, seconds: float, simulated: int) -> dict:
    log = folder.log()
    best = np.stack([e["best"] for e in log])  # [generations, runs]
    mean = np.stack([e["mean"] for e in log])
    genomes = log[-1]["best_genome"]
    folder.write("history.npz", lambda f: np.savez(f, best=best, mean=mean, best_genome=np.stack([e["best_genome"] for e in log])))
    objective = Objective(functions=(config["gate"],))
    name = objective.names(scene(config))[0]
    records = confirm.confirm(genomes, scene(config), objective, config["confirm"], config["confirm_seed"],
                              config["confirm_adaptive"])
    bests = [{"run": r, "genome": "".join(map(str, genomes[r])),
              name: float(best[-1, r]) if np.isfinite(best[-1, r]) else None, "confirmed": records[r]}
             for r in range(config["runs"])]  # null: the run's whole population invalid in the search
    confirmed = [b["confirmed"][name] for b in bests if b["confirmed"]["valid"]]
    summary = {"model": config["model"], "gate": config["gate"], "objective": name, "bests": bests,
               "confirmed_median": float(np.median(confirmed)) if confirmed else None,
               "confirmed_valid": len(confirmed), "generations": len(log),
               "evaluations": config["runs"] * (config["population"] + (len(log) - 1) * (config["population"] - 1)),
               "simulated_this_session": simulated, "wall_seconds_this_session": seconds}
    run_folder.write_json(folder.out / "summary.json", summary)
    return summary
