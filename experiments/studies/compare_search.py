"""Which search should a user pick? NSGA-II, gradient relaxation, CMA-ES (evosax) and random search on
the paper's problem (AND-ness at w1, XOR-ness at w2, physical model, float64), at an equal budget.

    python experiments/studies/compare_search.py [--budget 1000] [--seeds 5] [--designs 8] [--confirm 16]
                                         [--out runs/compare]

The budget counts replica-runs per seed: one binary material measured once (one trajectory per
driven case), or one relaxed forward evaluation (FIRE + 6 driven runs), is 1; one gradient costs the
measured ratio of its wall time to a forward evaluation (`--gradient-cost`, from
`benchmarks/gradient_check.py`). Every method searches on single trajectories, the paper's protocol:
NSGA-II runs the paper's variation with population 50 and counts what it simulated (duplicates re-use
cached results); random search measures `budget` materials once; the relaxed methods sweep `--designs`
weights and spend one polish pass of single-trajectory bit flips (`designs x 31` replica-runs). Every
method's final front of binary materials is then confirmed with `--confirm` fresh replicas
(`jaxgran.search.confirm`, not counted in the budget), and methods are compared by the confirmed
hypervolume (reference point (0, 0), as in `run_nsga2.py`; mean and std with ddof=1 over seeds). Wall
time is measured per method and seed on the same machine, one after the other. Writes `results.json`,
`table.md` and `fronts.png` in `--out`, a run folder (`run_folder.hold`: locked while it runs; a rerun
resumes the methods and seeds it has, may ask for more seeds, and is refused other settings).
"""

import argparse
import json
import pathlib
import tempfile
import time

import numpy as np

import jaxgran

jaxgran.configure()  # float64, JAXGRAN_CPU_DEVICES or one CPU device per core: before JAX starts
import jax  # noqa: E402
from jaxgran.search import confirm  # noqa: E402
from jaxgran.search.algorithms import cmaes, gradient, nsga2  # noqa: E402
from jaxgran.search.runs import experiment, gradient_run, run_folder  # noqa: E402
from jaxgran.search.algorithms.hypervolume import hypervolume  # noqa: E402
from jaxgran.search.objectives import Objective  # noqa: E402


def front_of(genomes: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The distinct valid non-dominated materials of `genomes [n, N]` (objectives `f [n, 2]`)."""
    keep = nsga2.first_front(f)
    _, first = np.unique(genomes[keep], axis=0, return_index=True)
    keep = keep[np.sort(first)]
    return genomes[keep], f[keep]


def run_nsga2(seed, budget, scene):
    generations = max(1, budget // 50 - 1)
    with tempfile.TemporaryDirectory() as tmp:
        config = experiment.default_config(runs=1, generations=generations, seed=seed, confirm=2)
        summary = experiment.run(pathlib.Path(tmp), config)
        history = np.load(pathlib.Path(tmp) / "history.npz")
        return history["genomes"][-1, 0], history["objectives"][-1, 0], summary["replica_runs"]


def run_random(seed, budget, scene):
    genomes = np.random.default_rng(seed).integers(0, 2, (budget, scene.n_disks)).astype(np.int8)
    return genomes, Objective.paper(scene)(genomes, scene, 1), budget


def run_relaxed(seed, budget, scene, designs, gradient_cost):
    polish = designs * scene.n_disks + designs
    steps = max(2, int((budget - polish) / (designs * gradient_cost)))
    with tempfile.TemporaryDirectory() as tmp:
        config = gradient_run.default_config(designs=designs, steps=steps, seed=seed, polish=1, polish_replicas=1,
                                             confirm=2)
        summary = gradient_run.run(pathlib.Path(tmp), config)
        designs_found = json.loads((pathlib.Path(tmp) / "designs.json").read_text())
    f = np.array([[d["andness"], d["xorness"]] if d["valid"] else [-np.inf, -np.inf] for d in designs_found])
    genomes = np.array([[int(c) for c in d["genome"]] for d in designs_found], np.int8)
    return genomes, f, int(designs * steps * gradient_cost + summary["polish_replica_runs"])


def run_cmaes(seed, budget, scene, designs, population=12):
    polish = designs * scene.n_disks + designs
    generations = max(2, (budget - polish - designs) // (designs * population))
    weights = gradient_run.weights(designs)
    rounded, _, used = cmaes.search(jax.random.PRNGKey(seed), scene, weights, generations, population)
    genomes, f, polish_runs = gradient.polish(rounded, weights, scene, passes=1, replicas=1)
    return genomes, f, used + polish_runs


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--budget", type=int, default=1000)
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--designs", type=int, default=8)
    parser.add_argument("--gradient-cost", type=float, default=12.0)
    parser.add_argument("--confirm", type=int, default=confirm.REPLICAS)
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("runs/compare"))
    args = parser.parse_args()
    scene = jaxgran.physical()
    methods = {
        "NSGA-II": lambda seed: run_nsga2(seed, args.budget, scene),
        "gradient relaxation (Adam)": lambda seed: run_relaxed(seed, args.budget, scene, args.designs,
                                                               args.gradient_cost),
        "CMA-ES (evosax)": lambda seed: run_cmaes(seed, args.budget, scene, args.designs),
        "random search": lambda seed: run_random(seed, args.budget, scene),
    }
    config = {"budget": args.budget, "seeds": args.seeds, "designs": args.designs, "gradient_cost": args.gradient_cost,
              "confirm": args.confirm}
    with run_folder.hold(args.out, config, may_change=("seeds",)):  # locked; other settings refused
        results = {}
        path = args.out / "results.json"
        if path.exists():  # resume: methods and seeds already measured are kept (the folder's settings, checked)
            results = json.loads(path.read_text())
        for name, method in methods.items():
            for seed in range(args.seeds):
                key = f"{name}/{seed}"
                if key in results:
                    continue
                start = time.perf_counter()
                genomes, f, used = method(seed)
                wall = time.perf_counter() - start
                genomes, front = front_of(np.asarray(genomes, np.int8), np.asarray(f, float))
                confirmed = confirm.confirm(genomes, scene, Objective.paper(scene), args.confirm,
                                            seed + confirm.SEED_OFFSET)
                fresh = confirm.values(confirmed, ["andness", "xorness"])
                ok = np.isfinite(fresh).all(-1)
                best = fresh[ok].max(0).tolist() if ok.any() else [None, None]  # None: no valid design
                results[key] = {"method": name, "seed": seed, "search_hypervolume": hypervolume(front),
                                "hypervolume": hypervolume(fresh), "best_andness": best[0], "best_xorness": best[1],
                                "budget_used": int(used), "wall_seconds": wall,
                                "front": [{"genome": "".join(map(str, g)), "search": fi.tolist(), "confirmed": c}
                                          for g, fi, c in zip(genomes, front, confirmed)]}
                run_folder.write_json(path, results)
                print(json.dumps({k: v for k, v in results[key].items() if k != "front"}), flush=True)

        lines = ["| method | confirmed hypervolume (mean ± std) | search's own | best AND-ness | best XOR-ness | "
                 "budget used | wall s / seed | hypervolume per wall minute |", "|---|---|---|---|---|---|---|---|"]
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        from jaxgran import plot

        fig, ax = plt.subplots(figsize=(6, 4.5), constrained_layout=True)
        for i, name in enumerate(methods):
            rows = [r for r in results.values() if r["method"] == name and r["seed"] < args.seeds]
            hv = confirm.summary([r["hypervolume"] for r in rows])
            own = confirm.summary([r["search_hypervolume"] for r in rows])
            wall = np.mean([r["wall_seconds"] for r in rows])
            best = lambda k: max((r[k] for r in rows if r[k] is not None), default=np.nan)
            lines.append(f"| {name} | {hv['mean']:.1f} ± {hv['std']:.1f} | {own['mean']:.1f} ± {own['std']:.1f} | "
                         f"{best('best_andness'):.2f} | {best('best_xorness'):.2f} | "
                         f"{np.mean([r['budget_used'] for r in rows]):.0f} | {wall:.0f} | "
                         f"{hv['mean'] / (wall / 60):.1f} |")
            for j, r in enumerate(rows):
                fresh = confirm.values([p["confirmed"] for p in r["front"]], ["andness", "xorness"])
                ax.scatter(fresh[:, 0], fresh[:, 1], color=f"C{i}", s=14, alpha=0.7, label=name if j == 0 else None)
        plot.log_axes(ax)
        ax.set_xlabel("AND-ness (w=7)")
        ax.set_ylabel("XOR-ness (w=10)")
        ax.set_title(f"confirmed binary fronts, {args.seeds} seeds, budget {args.budget} replica-runs each", fontsize=9)
        ax.legend(fontsize=8)
        run_folder.write_atomic(args.out / "fronts.png", lambda f: fig.savefig(f, dpi=120, format="png"))
        table = "\n".join(lines)
        run_folder.write_atomic(args.out / "table.md", lambda f: f.write((table + "\n").encode()))
        print(table)


if __name__ == "__main__":
    main()
