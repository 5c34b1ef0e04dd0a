"""Gradients where they should win: continuous stiffness, one NAND per frequency, at an equal budget.

    python experiments/studies/compare_continuous.py [--budget 1000] [--seeds 5] [--confirm 4] [--inputs 11,26]
                                             [--out runs/compare-continuous]

The problem: the gecco2023 scene with the smooth pair rule (`pair_rule="harmonic"`: the authors' rule
jumps by 2x between equal and unequal disks, so it has no useful gradient), the input ports fixed
(--inputs, default those of the authors' seed-1 best), each disk's stiffness in [1, 10]. Minimise
`J`, the mean over the two frequencies of the mean absolute NAND error of the four cases, unrounded
(`measurement.gate_errors(decimals=None)`); the multi-objective methods minimise the two per-frequency
errors and report their member of least `J`.

- gradient: optax Adam (clip 1, learning rate 0.1) on logits `theta`, `k = 1 + 9 sigmoid(theta)`, from
  `theta = 0` with a small random start; one gradient costs the ratio of its measured wall time (one
  design) to a forward evaluation's (per material, in a batch of 16), measured here on this machine
  (`gradient_cost`; printed and kept in `results.json`).
- CMA-ES (evosax) on the same logits, population 12, std 1.
- AFPO (`jaxgran.search.algorithms.afpo`), the authors' genome (stiffness at 0.1) without port moves, population 20.
- NSGA-II real-coded (`jaxgran.search.algorithms.real_coded`: pymoo's SBX and polynomial mutation), population 20.

The budget counts forward evaluations per seed (FIRE + 8 driven runs, one trajectory each). Each
method's best is then measured on `--confirm` fresh replicas (not counted). The run folder (`--out`)
is held as every search's is: locked, refused if it holds another budget, confirmation or ports
(`config.json`, with provenance); results per (method, seed) are written as they finish
(`results.json`, resumed from); `table.md` has the summary (mean and std, ddof=1, over the seeds
with a valid confirmed design).
"""

import argparse
import json
import pathlib
import time

import numpy as np

import jaxgran

jaxgran.configure()  # float64, JAXGRAN_CPU_DEVICES or one CPU device per core: before JAX starts
import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import optax  # noqa: E402
from evosax.algorithms import CMA_ES  # noqa: E402

from jaxgran import measurement  # noqa: E402
from jaxgran.materials import Materials  # noqa: E402
from jaxgran.search import confirm  # noqa: E402
from jaxgran.search.algorithms import afpo, gradient, nsga2, real_coded  # noqa: E402
from jaxgran.search.runs import polycomputing, run_folder  # noqa: E402

GATES = ("NAND", "NAND")


def errors(k: np.ndarray, scene) -> np.ndarray:
    """Mean NAND error per frequency `[B, 2]` of stiffnesses `k [B, N]` at the scene's ports, one
    trajectory (unrounded; `inf` where invalid: `measurement.valid` of the errors, so a sound simulation
    counts whatever its AND-ness and XOR-ness, as in the polycomputing search)."""
    e = jaxgran.evaluate(Materials(k, np.tile(scene.input_disks, (len(k), 1))), scene, replicas=1)
    err = np.asarray(measurement.gate_errors(e.replica_gains[:, 0], "NAND", None).mean)
    return np.where(measurement.valid(e.sound, err, ratio=False)[:, None], err, np.inf)


def run_gradient(seed, budget, scene, cost):
    grad_fn = gradient.scalarised_grad_fn(scene, GATES, measure="error")
    theta = 0.1 * jax.random.normal(jax.random.PRNGKey(seed), (1, scene.n_disks), jnp.float64)
    opt = optax.chain(optax.clip(1.0), optax.adam(0.1))
    state, best, best_j = opt.init(theta), None, np.inf
    for _ in range(int(budget / cost)):
        s = jax.nn.sigmoid(theta)
        out, g = grad_fn(s, jnp.full((1, 2), 0.5))
        j = -float(np.mean(out.value))
        if bool(out.ok[0]) and j < best_j:
            best, best_j = 1 + 9 * np.asarray(s[0]), j
        update, state = opt.update(-g * s * (1 - s), state, theta)  # ascend the objective
        theta = optax.apply_updates(theta, update)
    return best, best_j


def run_cmaes(seed, budget, scene, population=12):
    strategy = CMA_ES(population_size=population, solution=jnp.zeros(scene.n_disks))
    params = strategy.default_params.replace(std_init=1.0)
    key = jax.random.PRNGKey(seed)
    state = strategy.init(key, jnp.zeros(scene.n_disks), params)
    best, best_j = None, np.inf
    for g in range(budget // population):
        k_g = jax.random.fold_in(key, g)
        theta, state = strategy.ask(k_g, state, params)
        k = 1 + 9 * np.asarray(jax.nn.sigmoid(theta))
        j = errors(k, scene).mean(-1)
        if j.min() < best_j:
            best, best_j = k[np.argmin(j)], float(j.min())
        state, _ = strategy.tell(k_g, theta, jnp.asarray(np.where(np.isfinite(j), j, 1e9)), state, params)
    return best, best_j


def run_afpo(seed, budget, scene, population=20):
    problem = polycomputing.problem(scene, move_ports=False)
    state = afpo.init(jax.random.PRNGKey(seed), population, problem, 2)
    ask, tell = jax.jit(lambda k, s: afpo.ask(k, s, problem)), jax.jit(lambda k, o, f, s: afpo.tell(k, o, f, s, problem))
    best, best_j = None, np.inf
    for g in range(budget // population):
        k_ask, k_tell = jax.random.split(jax.random.fold_in(jax.random.PRNGKey(seed), g))
        offspring = ask(k_ask, state)
        k = np.asarray(offspring.genomes.tenths) / polycomputing.TENTHS
        err = errors(k, scene)
        j = err.mean(-1)
        if j.min() < best_j:
            best, best_j = k[np.argmin(j)], float(j.min())
        state = tell(k_tell, offspring, jnp.asarray(-err), state)
    return best, best_j


def run_nsga2(seed, budget, scene, population=20):
    low, high = jnp.ones(scene.n_disks), jnp.full(scene.n_disks, 10.0)
    key = jax.random.PRNGKey(seed)
    x = jax.random.uniform(key, (population, scene.n_disks), minval=1.0, maxval=10.0)
    err = errors(np.asarray(x), scene)
    state = nsga2.State(x, jnp.asarray(-err), jnp.int32(0))
    j = err.mean(-1)
    best, best_j = np.asarray(x)[np.argmin(j)], float(j.min())
    ask = jax.jit(lambda k, p: real_coded.ask(k, p, low, high))
    for g in range(budget // population - 1):
        k_g = jax.random.fold_in(key, g)
        kids = ask(k_g, state.population)
        err = errors(np.asarray(kids), scene)
        j = err.mean(-1)
        if j.min() < best_j:
            best, best_j = np.asarray(kids)[np.argmin(j)], float(j.min())
        state = nsga2.tell(k_g, kids, jnp.asarray(-err), state, None)
    return best, best_j


def gradient_cost(scene, repeats: int = 2, batch: int = 16) -> float:
    """Wall time of one value-and-gradient of one design over one forward evaluation of one material,
    each at its best: the forward in a batch of `batch` materials (as the population methods call it),
    the gradient of one design (as `run_gradient` calls it); best of `repeats`."""
    s = np.random.default_rng(0).uniform(0.2, 0.8, (batch, scene.n_disks))
    grad_fn = gradient.scalarised_grad_fn(scene, GATES, measure="error")
    weights = jnp.full((1, 2), 0.5)

    def timed(f):
        f()  # compile
        times = []
        for _ in range(repeats):
            start = time.perf_counter()
            f()
            times.append(time.perf_counter() - start)
        return min(times)

    backward = timed(lambda: jax.block_until_ready(grad_fn(s[:1], weights)))
    forward = timed(lambda: errors(1 + 9 * s, scene)) / batch
    return backward / forward


METHODS = {"gradient": run_gradient, "cmaes": run_cmaes, "afpo": run_afpo, "nsga2": run_nsga2}


def run(out: pathlib.Path, config: dict) -> dict:
    """Every (method, seed) of `config` in run folder `out` (`run_folder.hold`: locked, refused if it
    holds another budget, confirmation or ports; more seeds may be added), each written as it finishes;
    returns the results (`results.json`; `table.md` the summary)."""
    scene = jaxgran.gecco2023(pair_rule="harmonic", input_disks=tuple(config["inputs"]))
    with run_folder.hold(out, config, may_change=("seeds",)) as folder:
        path = out / "results.json"
        results = run_folder.read_json(path) if path.exists() else {}
        if "gradient_cost" not in results:
            results["gradient_cost"] = gradient_cost(scene)
        cost = results["gradient_cost"]
        print(f"one gradient costs {cost:.2f} forward evaluations (measured)")
        for name, method in METHODS.items():
            for seed in range(config["seeds"]):
                label = f"{name}/{seed}"
                if label not in results:
                    results[label] = confirmed_run(name, method, seed, config, scene, cost)
                    run_folder.write_json(path, results)
                    print(label, json.dumps({k: v for k, v in results[label].items() if k != "stiffness"}))
        rows = ["| method | confirmed J (mean ± std over seeds) | worst error w=10 | worst error w=20 | wall s per seed "
                "| seeds with no valid design |", "|---|---|---|---|---|---|"]
        for name in METHODS:
            runs = [results[f"{name}/{s}"] for s in range(config["seeds"])]
            found = [r for r in runs if r["valid"]]
            stat = lambda v: (f"{np.mean(v):.4f} ± {np.std(v, ddof=1):.4f}" if len(v) > 1 else
                              f"{v[0]:.4f}" if v else "none")
            rows.append(f"| {name} | {stat([r['J'] for r in found])} | {stat([r['worst_error'][0] for r in found])} | "
                        f"{stat([r['worst_error'][1] for r in found])} | {np.mean([r['wall_s'] for r in runs]):.0f} | "
                        f"{len(runs) - len(found)} |")
        table = "\n".join(rows) + (f"\n\nbudget {config['budget']} forward evaluations per seed; one gradient = "
                                   f"{cost:.2f}\n")
        folder.write("table.md", lambda file: file.write(table.encode()))
        print(table)
        return results


def confirmed_run(name, method, seed, config, scene, cost) -> dict:
    """One method's search of one seed and its best confirmed on fresh replicas (`valid: False`, and no
    numbers, where the search found no valid design)."""
    began = time.time()
    args = (seed, config["budget"], scene) + ((cost,) if name == "gradient" else ())
    best, search_j = method(*args)
    wall = time.time() - began
    if best is None:
        return {"search_J": None, "wall_s": wall, "valid": False}
    e = jaxgran.evaluate(Materials(best[None], np.array([scene.input_disks])), scene, replicas=config["confirm"],
                         seed=confirm.SEED_OFFSET + seed, first_replica=1)
    unrounded = measurement.gate_errors(e.replica_gains[0], "NAND", None).mean.mean(-1)  # [R]
    worst = measurement.gate_error_stats(e.replica_gains, "NAND")
    valid = bool(measurement.valid(e.sound, unrounded[None], ratio=False)[0])
    return {"search_J": search_j, "J": float(unrounded.mean()) if valid else None,
            "J_sem": float(unrounded.std(ddof=1) / np.sqrt(len(unrounded))) if valid else None,
            "worst_error": [float(v) if valid else None for v in worst.worst[0]],
            "worst_error_sem": [float(v) if valid else None for v in worst.worst_sem[0]],
            "stiffness": best.tolist(), "wall_s": wall, "valid": valid}


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--budget", type=int, default=1000)
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--confirm", type=int, default=4)
    parser.add_argument("--inputs", default="11,26")
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("runs/compare-continuous"))
    args = parser.parse_args()
    config = dict(budget=args.budget, seeds=args.seeds, confirm=args.confirm,
                  inputs=[int(i) for i in args.inputs.split(",")])
    for name in ("budget", "seeds"):
        if config[name] < 1:
            parser.error(f"--{name} must be >= 1, got {config[name]}")
    if config["confirm"] < 2:
        parser.error(f"--confirm must be >= 2 (a standard error), got {config['confirm']}")
    try:
        run(args.out, config)
    except ValueError as error:
        parser.exit(2, f"error: {error}\n")


if __name__ == "__main__":
    main()
