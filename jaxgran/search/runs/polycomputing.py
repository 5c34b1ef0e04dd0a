"""Polycomputing (the GECCO 2023 authors' exp3): one material that is a NAND gate at two frequencies,
found by AFPO over continuous stiffnesses and evolved input ports, checkpointed and confirmed.

The genome (`Genome`) is the authors': every disk's stiffness in tenths (`[1, 10]` at 0.1, held as
integers 10..100, so that it is exact) and the two input disks (any but the output and the sources).
Their operators (`problem`): a random genome rounds a uniform stiffness to 0.1 and draws distinct
ports; a mutation (probability 0.75) moves one disk's stiffness by a normal step of std 0.1, rounded
and clipped, drawn again until it changes, or else moves one port (a or b, evenly) to a free disk; two
genomes are close when no stiffness differs by more than 2 (compared as the authors' float64
stiffnesses, so 3.1 and 1.1, 2.0000000000000004 apart, are not). The objectives (maximised) are minus the
worst gate error at each frequency (`measurement.gate_errors`); invalid materials get `-inf`.
AFPO's close-pair rule compares the authors' `nandness`, which their parallel evaluation never sets
(it stays 0 in every genome they saved), so it always keeps the first genome of the pair; `run` does
the same (`tiebreak` zeros).
"""

from __future__ import annotations

import json
import pathlib
import time
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from tqdm import tqdm

from jaxgran import measurement, plot
from jaxgran.materials import Materials, validate
from jaxgran.scene import Scene, preset
from jaxgran.search import confirm
from jaxgran.search.algorithms import afpo, nsga2
from jaxgran.search.objectives import Objective
from jaxgran.search.runs import run_folder

TENTHS = 10  # stiffness resolution: 0.1


class Genome(NamedTuple):
    """One material: `tenths [N]` (int32, stiffness times 10) and `inputs [n]` (int32 disk indices: two
    where the ports evolve, the scene's own otherwise)."""

    tenths: jax.Array
    inputs: jax.Array


def check_stiffness_range(scene: Scene) -> None:
    """Refuse a stiffness range that is not an interval of the 0.1 grid with two points at least: off
    the grid a genome cannot hold it, and at `k_soft == k_stiff` no mutation could move a stiffness."""
    for name in ("k_soft", "k_stiff"):
        value = getattr(scene, name)
        if abs(value * TENTHS - round(value * TENTHS)) > 1e-9:
            raise ValueError(f"scene.{name} must lie on the genome's 0.1 grid, got {value!r}")
    if round(scene.k_stiff * TENTHS) <= round(scene.k_soft * TENTHS):
        raise ValueError(f"scene.k_stiff must exceed scene.k_soft for a stiffness genome, got "
                         f"k_soft={scene.k_soft!r} and k_stiff={scene.k_stiff!r}")


def problem(scene: Scene, move_ports: bool = True) -> afpo.Problem:
    """The authors' genome operators on `scene`'s sheet (stiffness range `[k_soft, k_stiff]`);
    `move_ports=False` keeps every genome at the scene's `input_disks`, however many (every mutation moves
    a stiffness); their port moves draw two ports, so `move_ports=True` needs a scene of two inputs."""
    check_stiffness_range(scene)
    if move_ports and len(scene.input_disks) != 2:
        raise ValueError(f"the authors' genome evolves two input ports: the scene needs two input_disks, got "
                         f"{scene.input_disks} (or keep the ports fixed, move_ports=False)")
    n = scene.n_disks
    low, high = round(scene.k_soft * TENTHS), round(scene.k_stiff * TENTHS)
    reserved = np.zeros(n, bool)
    reserved[list(scene.source_disks) + [scene.output_disk]] = True
    disks = jnp.arange(n)

    def free_disk(key, taken):
        return jax.random.categorical(key, jnp.where(reserved | taken, -jnp.inf, 0.0)).astype(jnp.int32)

    def random(key):
        k_k, k_a, k_b = jax.random.split(key, 3)
        tenths = jnp.round(jax.random.uniform(k_k, (n,), minval=scene.k_soft, maxval=scene.k_stiff) * TENTHS)
        a = free_disk(k_a, jnp.zeros(n, bool))
        b = free_disk(k_b, disks == a)
        ports = jnp.stack([a, b]) if move_ports else jnp.asarray(scene.input_disks, jnp.int32)
        return Genome(tenths.astype(jnp.int32), ports)

    def mutate(key, g: Genome):
        k_kind, k_port, k_which, k_step = jax.random.split(key, 4)

        def step(carry):
            _, k = carry
            k, k_disk, k_normal = jax.random.split(k, 3)
            disk = jax.random.randint(k_disk, (), 0, n)
            value = jnp.clip(jnp.round(g.tenths[disk] + TENTHS * 0.1 * jax.random.normal(k_normal)), low, high)
            return g.tenths.at[disk].set(value.astype(jnp.int32)), k

        changed = lambda carry: jnp.any(carry[0] != g.tenths)
        tenths, _ = jax.lax.while_loop(lambda c: ~changed(c), step, step((g.tenths, k_step)))
        port = free_disk(k_port, (disks == g.inputs[0]) | (disks == g.inputs[1]))
        inputs = g.inputs.at[jax.random.bernoulli(k_which).astype(jnp.int32)].set(port)
        stiffness_move = (jax.random.uniform(k_kind) < 0.75) | (not move_ports)
        return Genome(jnp.where(stiffness_move, tenths, g.tenths), jnp.where(stiffness_move, g.inputs, inputs))

    # the authors' float64 stiffness of each number of tenths, divided by numpy (XLA would multiply by a
    # rounded 0.1 and miss the nearest double): close pairs compare these, as theirs do (3.1 - 1.1 > 2)
    stiffness = jnp.asarray(np.arange(high + 1) / TENTHS, jnp.float64)

    def close(a: Genome, b: Genome):
        return jnp.all(jnp.abs(stiffness[a.tenths] - stiffness[b.tenths]) <= 2.0)

    return afpo.Problem(random, mutate, close)


def materials(genomes: Genome) -> Materials:
    """`Materials` of genomes `[..., N]` (any leading axes, flattened)."""
    tenths, inputs = np.asarray(genomes.tenths), np.asarray(genomes.inputs)
    return Materials(tenths.reshape(-1, tenths.shape[-1]) / TENTHS,
                     inputs.reshape(-1, inputs.shape[-1]).astype(np.int64))


def objective(scene: Scene, gate: str = "NAND") -> Objective:
    """What the search maximises: minus the worst `gate` error at each frequency (`Objective`, measure
    "error"); `-inf` where a material is not valid (`measurement.valid` of its errors). AND-ness and
    XOR-ness play no part (`Evaluation.valid` would ask them to be positive), as in the authors' code,
    which scores every material it could simulate."""
    return Objective(functions=(gate,) * len(scene.frequencies), measure="error")


def authors_bests(path: pathlib.Path) -> tuple[Materials, np.ndarray, dict]:
    """The authors' final bests (`jaxgran/data/gecco2023_bests.json`): their `Materials`, their
    recorded objectives `[5, 2]` and the file's provenance."""
    data = json.loads(pathlib.Path(path).read_text())
    bests = [data["seeds"][s] for s in sorted(data["seeds"], key=int)]
    m = Materials(np.array([b["stiffness"] for b in bests]), np.array([b["inputs"] for b in bests]))
    return m, np.array([b["fitnesses"] for b in bests]), data["provenance"]


AUTHORS_BESTS = pathlib.Path(__file__).resolve().parents[2] / "data" / "gecco2023_bests.json"  # package data
AUTHORS_FREQUENCIES = ("10", "20")  # the frequencies of their recorded fitnesses (the file's conventions), NAND


def default_config(**changes) -> dict:
    """The authors' exp3 settings: 5 AFPO runs of 100 genomes for 500 generations (the first population
    included), one NAND per frequency of the gecco2023 preset, each new material measured once (their
    protocol); the final populations confirmed with `confirm` fresh replicas (seed `confirm_seed`,
    default seed + `confirm.SEED_OFFSET`, never the search's own). `scene`: Scene field changes to the
    preset. Every setting is checked here, before a run folder is made: the scene, the gate (of its two
    inputs), and that the authors' bests can be measured on the scene (`materials.validate`)."""
    config = dict(runs=5, population=100, generations=500, seed=0, gate="NAND", preset="gecco2023", dtype=None,
                  replicas=1, confirm=8, confirm_seed=None, scene={})
    unknown = set(changes) - set(config)
    if unknown:
        raise ValueError(f"unknown setting(s) {sorted(unknown)}; known: {sorted(config)}")
    config.update({k: v for k, v in changes.items() if v is not None or k in ("dtype", "confirm_seed")})
    for name in ("runs", "population", "generations", "replicas"):
        if not isinstance(config[name], int) or config[name] < 1:
            raise ValueError(f"{name} must be an integer >= 1, got {config[name]!r}")
    if config["population"] < 2:
        raise ValueError(f"population must be at least 2, got {config['population']}")
    confirm.settle(config)
    scene = scene_of(config)
    objective(scene, config["gate"]).check(scene)  # a gate of the scene's two inputs
    try:  # confirmed beside ours at the end: measurable on this scene
        validate(authors_bests(AUTHORS_BESTS)[0], scene)
    except ValueError as error:
        raise ValueError(f"the authors' bests ({AUTHORS_BESTS.name}), confirmed beside the run's at the end, "
                         f"cannot be measured on this scene: {error}") from None
    return config


def scene_of(config: dict) -> Scene:
    """The run's scene, refused where the authors' genome cannot live on it: no source disks, other than
    two inputs, or a stiffness range off the 0.1 grid (`problem`)."""
    scene = preset(config["preset"], dtype=config["dtype"], **config["scene"])
    if not scene.source_disks:
        raise ValueError(f"polycomputing measures all four cases: the scene needs source disks, preset "
                         f"{config['preset']!r} has none")
    problem(scene)  # two inputs, a stiffness range on the 0.1 grid
    return scene


def _flat(state: afpo.State) -> dict:
    return {"/".join(str(getattr(k, "name", getattr(k, "idx", k))) for k in path): np.asarray(leaf)
            for path, leaf in jax.tree_util.tree_flatten_with_path(state)[0]}


def _restore(template: afpo.State, saved: dict) -> afpo.State:
    paths = list(_flat(template))
    return jax.tree.unflatten(jax.tree.structure(template), [jnp.asarray(saved[p]) for p in paths])


class Confirmed(NamedTuple):
    """Materials re-measured on fresh replicas (`confirmed`): the gate errors' replica statistics
    (`GateErrorStats`, `[G, F]`), valid `[G]`, chaotic `[G, F, 4]`, the replica-mean gains and their
    standard errors `[G, F, 4]`."""

    errors: measurement.GateErrorStats
    valid: np.ndarray
    chaotic: np.ndarray
    gains: np.ndarray
    gains_sem: np.ndarray


def confirmed(m: Materials, scene: Scene, config: dict) -> Confirmed:
    """`m` on `confirm` fresh replicas (replica 0, the search's own run, excluded), sampled and scored
    by the search's `objective`."""
    goal = objective(scene, config["gate"])
    values, sound = goal.sample(m, scene, config["confirm"], first_replica=1, seed=config["confirm_seed"])
    valid = np.isfinite(goal.score(values, sound)[0]).all(-1)
    chaotic = measurement.replica_summary(values, 1, measurement.chaos_floor(scene)).chaotic
    sem = values.std(1, ddof=1) / np.sqrt(values.shape[1])
    return Confirmed(measurement.gate_error_stats(values, config["gate"]), valid, chaotic, values.mean(1), sem)


def run(out: pathlib.Path, config: dict) -> dict:
    """AFPO runs of `config` (`default_config`) in run folder `out`, resumable after every generation;
    returns the summary (also `summary.json`; `front.json` the confirmed final fronts; figures)."""
    config = default_config(**config)  # validated, the scene included
    scene, runs, size = scene_of(config), config["runs"], config["population"]
    goal = objective(scene, config["gate"])
    with run_folder.hold(out, config, may_change=("generations",)) as folder:
        prob = problem(scene)
        f = len(scene.frequencies)
        keys = jax.random.split(jax.random.PRNGKey(config["seed"]), runs)
        states = jax.vmap(lambda k: afpo.init(k, size, prob, f))(keys)
        ask = jax.jit(jax.vmap(lambda k, s: afpo.ask(k, s, prob)))
        tell = jax.jit(jax.vmap(lambda k, o, x, s: afpo.tell(k, o, x, s, prob, jnp.zeros_like(x))))
        saved = folder.load()
        if saved is not None:
            states = _restore(states, saved)
        start = int(np.asarray(states.generation)[0])
        with tqdm(total=config["generations"], initial=start, desc="AFPO generations") as bar:
            for g in range(start, config["generations"]):
                began = time.time()
                k_ask, k_tell = jnp.moveaxis(jax.vmap(lambda k: jax.random.split(jax.random.fold_in(k, g)))(keys), 1, 0)
                offspring = ask(k_ask, states)
                fitness = goal(materials(offspring.genomes), scene, config["replicas"], config["seed"])
                fitness = fitness.reshape(runs, size, f)
                states = tell(k_tell, offspring, jnp.asarray(fitness), states)
                folder.append(g, fitness=np.asarray(states.fitness), age=np.asarray(states.age),
                              offspring_fitness=fitness, seconds=np.float64(time.time() - began))
                folder.save(**_flat(states))
                bar.update()
        return _finish(folder, states, scene, config)


def _finish(folder, states: afpo.State, scene: Scene, config: dict) -> dict:
    """Confirm each run's final front on fitness (age aside), pick each run's best (the smallest
    confirmed worst error over the frequencies; None for a run with no valid material), set them beside
    the authors' five bests (confirmed alike), and write `front.json`, `summary.json` and the figures.
    Counts are those of the state (a resume may ask for fewer generations than were run)."""
    runs, ws = config["runs"], [format(w, "g") for w in scene.frequencies]
    generations = int(np.asarray(states.generation)[0])
    fitness = np.asarray(states.fitness)
    fronts = [nsga2.first_front(fitness[r]) for r in range(runs)]
    genomes = jax.tree.map(np.asarray, states.genomes)
    picked = Genome(np.concatenate([genomes.tenths[r, i] for r, i in enumerate(fronts)]),
                    np.concatenate([genomes.inputs[r, i] for r, i in enumerate(fronts)]))
    theirs, recorded, provenance = authors_bests(AUTHORS_BESTS)
    ours = materials(picked)
    both = Materials(np.concatenate([ours.stiffness, theirs.stiffness]), np.concatenate([ours.inputs, theirs.inputs]))
    c = confirmed(both, scene, config)
    stats, ok = c.errors, c.valid
    per_w = lambda values, i, at=ws: {w: float(v) if np.isfinite(v) else None for w, v in zip(at, values[i])}
    material = lambda i: {"stiffness": both.stiffness[i].tolist(), "inputs": both.inputs[i].tolist()}

    def record(i):  # the `confirmed` object (`confirm.record`): the errors per frequency, their sems, valid, chaotic
        return confirm.record({"worst_error": per_w(stats.worst, i), "mean_error": per_w(stats.mean, i)},
                              {"worst_error": per_w(stats.worst_sem, i), "mean_error": per_w(stats.mean_sem, i)},
                              ok[i], c.chaotic[i], config["confirm"], config["confirm_seed"])

    minimax = lambda m: max(m["confirmed"]["worst_error"].values()) if m["confirmed"]["valid"] else np.inf
    front, best, start = [], [], 0
    for r, idx in enumerate(fronts):
        members = [{"run": r, **material(start + j), "worst_error": per_w(-fitness[r], i),
                    "confirmed": record(start + j)} for j, i in enumerate(idx)]
        start += len(idx)
        front += members
        best.append(min(members, key=minimax) if members else None)
    authors = [{"seed": s + 1, **material(len(ours.stiffness) + s),
                "worst_error": per_w(-recorded, s, AUTHORS_FREQUENCIES), "confirmed": record(len(ours.stiffness) + s)}
               for s in range(len(recorded))]
    found = [m for m in best if m is not None]
    our_best, their_best = min(found, key=minimax) if found else None, min(authors, key=minimax)
    summary = {
        "runs": runs, "population": config["population"], "generations": generations,
        "gate": config["gate"], "frequencies": ws, "confirm_replicas": config["confirm"],
        "best_per_run": best, "authors": authors, "authors_provenance": provenance,
        "our_best": our_best, "their_best": their_best,
        "at_least_as_small_on_every_frequency": our_best is not None and (not their_best["confirmed"]["valid"] or all(
            our_best["confirmed"]["worst_error"][w] <= their_best["confirmed"]["worst_error"][w] for w in ws)),
        "replica_runs": runs * config["population"] * generations * config["replicas"],
        "search_seconds": float(sum(entry["seconds"] for entry in folder.log())),
    }
    run_folder.write_json(folder.out / "front.json", front)
    run_folder.write_json(folder.out / "summary.json", summary)
    for name, m in (("best", our_best), ("authors_best", their_best)):
        if m is None or not m["confirmed"]["valid"]:  # nothing confirmed to draw
            continue
        i = next(j for j in range(len(both.stiffness)) if both.stiffness[j].tolist() == m["stiffness"]
                 and both.inputs[j].tolist() == m["inputs"])
        folder.write(f"{name}.png", lambda file, i=i, m=m: plot.polycomputer(
            both.stiffness[i], both.inputs[i], c.gains[i], c.gains_sem[i], scene, config["gate"], file,
            f"{name}: worst {config['gate']} error "
            + ", ".join(f"{m['confirmed']['worst_error'][w]:.2f} at w={w}" for w in ws)))
    return summary
