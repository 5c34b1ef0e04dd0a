"""Binary materials by gradients (issue 36, item 5): the gradient paper's straight-through estimator
against today's annealed penalty and NSGA-II on the paper's problem, at equal wall time.

    python experiments/studies/straight_through.py [--budget-s 400] [--seeds 5] [--first-seed 0] [--designs 8]
                                           [--confirm 16] [--pilot] [--out runs/straight-through]
                                           [--json docs/gradients/straight_through.json]

The problem (`paper_binary`): 30 binary disks, AND-ness at w1 and XOR-ness at w2, the physical model
in float64 (the one gradients are defined for, `gradient_run.scene`), every material measured on one
trajectory in the searches (the paper's protocol). Methods, each seed its own run folder
`--out/<method>/seed<k>`:

- `straight_through`: `gradient_run` with `binarize="straight_through"` (Adam on `s`, objectives and
  gradient at the binary `s >= 0.5`, the identity backward, `s` clipped to [0, 1]), learning rate
  0.025: a quarter of the penalty's 0.1 on logits, so that both move `s` at the same rate at the start
  (the sigmoid's slope at 0.5 is 1/4);
- `penalty`: `gradient_run` with today's annealed penalty (`binarize="penalty"`, its defaults);
- `nsga2`: the paper's NSGA-II (`experiment`, population 50, one run).

Both gradient methods sweep `--designs` weights and spend one polish pass of single-trajectory bit
flips (`polish=1, polish_replicas=1`). Equal wall time: before any method runs, the cost of one gradient
step of `--designs` designs and of one material measured once (in a batch of 50) is measured in this
process (`calibrate`, kept in `calibration.json`), and the gradient methods are sized to `--budget-s`
from it (`plan`): steps = (budget - the polish pass) / step (the penalty's ramp needs its step count in
advance). NSGA-II, whose generations cost less as its population converges (it simulates only genomes
it has not seen: 50 new ones at first, 15 to 20 after 150 generations), runs by the clock instead: for
the mean wall time its seed's two gradient methods took (`experiment`'s `wall_budget`; at most `CAP`
times the planned generations). Every method runs warm (JAX's persistent compilation cache in
`--out/xla_cache`, filled by the calibration), and its measured wall time per seed is reported
(`wall_s`: gradient_run's steps and polish; NSGA-II's generations; neither counts the confirmation).

The scalar compared is each seed's confirmed hypervolume: its final binary designs (the gradient
methods' polished sweep, NSGA-II's final front) re-measured on `--confirm` fresh replicas
(`jaxgran.search.confirm`), the hypervolume of the valid ones against the reference point (0, 0), as
`run_nsga2.py` and `run_relax.py` report it; higher is better. Mann-Whitney p (two-sided, scipy) for
each pair of methods.

`--json` is the problem file of `jaxgran.search.runs.gradients_page` (`{"name", "parameters",
"budget_s", "better", "methods": {NAME: {"kind", "confirmed", "wall_s"}}, "provenance", "note"}`, with
`"pilot": true` under `--pilot`), rewritten after every method's seed. The folder `--out` is held as every
search's (`run_folder.hold`): locked while it runs, refused with other settings but `--seeds`, which
may grow; a rerun resumes, finished seeds read back. `--first-seed K` runs seeds K.. only, so that
another core can run them in a folder of its own with the same `calibration.json` (the same plan): the
seed folders moved into one `--out`, a run of all seeds reads them back and writes the problem file.
"""

import argparse
import os
import pathlib
import sys
import time

import numpy as np

import jaxgran

jaxgran.configure()  # float64, JAXGRAN_CPU_DEVICES or one CPU device per core: before JAX starts
import jax  # noqa: E402

from jaxgran.search.runs import experiment, gradient_run, run_folder  # noqa: E402

METHODS = {"straight_through": "gradient", "penalty": "gradient", "nsga2": "black-box"}
LEARNING_RATE = {"straight_through": 0.025, "penalty": 0.1}
POPULATION = 50
CALIBRATION = "calibration.json"


WARM, TIMED = 2, 3  # calibration calls before the clock (compiles), and timed calls (their median counts)
CAP = 20  # NSGA-II's generations at most, in planned generations: its wall budget stops it


def calibrate(designs: int) -> dict:
    """Seconds of one material measured once (`Objective.paper`, a batch of `POPULATION`) and of one
    gradient step of `designs` designs (`gradient.scalarised_grad_fn` at random `s`): the median of
    `TIMED` calls after `WARM` that compile, each call on a new random population (a population's
    unproven runs compile the wider tables' re-runs on first use: a 4.6x overestimate of a material's
    cost when the second call was timed, 2026-12-25), with the calls' seconds and the machine's load
    average (1, 5, 15 minutes) at the end."""
    import jax.numpy as jnp

    from jaxgran.search.algorithms import gradient
    from jaxgran.search.objectives import Objective

    sim = gradient_run.scene(gradient_run.default_config())
    goal = Objective.paper(sim)
    rng = np.random.default_rng(0)
    grad_fn = gradient.scalarised_grad_fn(sim, goal.functions)
    w = jnp.asarray(gradient_run.weights(designs))
    random_s = lambda: jnp.asarray(rng.uniform(0, 1, (designs, sim.n_disks)))
    calls = {"evaluate": lambda: goal(rng.integers(0, 2, (POPULATION, sim.n_disks)).astype(np.int8), sim, 1),
             "gradient": lambda: jax.block_until_ready(grad_fn(random_s(), w))}
    seconds = {}
    for name, call in calls.items():
        seconds[name] = []
        for _ in range(WARM + TIMED):
            start = time.perf_counter()
            call()
            seconds[name].append(time.perf_counter() - start)
    evaluate_s, gradient_s = (float(np.median(seconds[name][WARM:])) for name in calls)
    return {"evaluate_calls_s": seconds["evaluate"], "gradient_calls_s": seconds["gradient"],
            "load_average": list(os.getloadavg()), "seconds_per_material": evaluate_s / POPULATION,
            "seconds_per_gradient_step": gradient_s, "designs": designs, "materials": POPULATION,
            "gradient_per_material_in_evaluations": gradient_s / designs / (evaluate_s / POPULATION)}


def plan(calibration: dict, budget_s: float, designs: int, n_disks: int = 30) -> dict:
    """Each method's size at `budget_s` seconds from `calibration` (module docstring)."""
    material, step = calibration["seconds_per_material"], calibration["seconds_per_gradient_step"]
    polish_s = designs * (n_disks + 1) * material  # the rounded sweep and its single-bit flips, measured once
    return {"steps": max(1, int((budget_s - polish_s) // step)),
            "generations": max(1, int(budget_s // (POPULATION * material)) - 1), "polish_s": polish_s}


def method_config(method: str, seed: int, sizes: dict, args, wall_budget: float | None = None) -> dict:
    """A method's run settings; NSGA-II's generations are a cap (`CAP` times the plan) where `wall_budget`
    (the seconds its seed's gradient methods took) stops it."""
    if method == "nsga2":
        return experiment.default_config(population=POPULATION, generations=CAP * sizes["generations"], runs=1,
                                         seed=seed, preset="physical", confirm=args.confirm, wall_budget=wall_budget)
    return gradient_run.default_config(designs=args.designs, steps=sizes["steps"], learning_rate=LEARNING_RATE[method],
                                       polish=1, polish_replicas=1, seed=seed, confirm=args.confirm, binarize=method)


def run_seed(folder: pathlib.Path, method: str, config: dict) -> tuple[float, float]:
    """`(confirmed hypervolume, wall seconds)` of one method's seed: its run folder's summary, run (or
    resumed) first where it has none."""
    summary_path = folder / "summary.json"
    if method == "nsga2":  # read back when finished with these settings; extended where its wall budget grew
        summary = experiment.run(folder, config)
    elif summary_path.exists():
        summary = run_folder.read_json(summary_path)
    else:
        summary = gradient_run.run(folder, config)
    hv = summary["confirmed_hypervolume"]
    return float(hv["per_run"][0] if method == "nsga2" else hv), float(summary["wall_seconds"])


def provenance(out: pathlib.Path) -> list:
    """The sessions that held folder `out`, and the first session of each other command found in its seed
    folders (seeds run by another process in a folder of their own, then moved in), by start time."""
    top = run_folder.read_json(out / run_folder.CONFIG)[run_folder.PROVENANCE]
    command = lambda r: " ".join(r["command"])
    own, others = {command(t) for t in top}, {}
    for path in sorted(out.glob(f"*/seed*/{run_folder.CONFIG}")):
        for r in run_folder.read_json(path)[run_folder.PROVENANCE]:
            first = others.get(command(r))
            if command(r) not in own and (first is None or r["started"] < first["started"]):
                others[command(r)] = r
    return sorted(top + list(others.values()), key=lambda r: r["started"])


def problem(results: dict, config: dict, calibration: dict, sizes: dict, provenance: list) -> dict:
    """The problem file (module docstring) of `results` (`{method: [(confirmed, wall_s), ...]}`; a method
    with no seed yet left out)."""
    from scipy import stats

    methods = {m: {"kind": METHODS[m], "confirmed": [r[0] for r in rs], "wall_s": [r[1] for r in rs]}
               for m, rs in results.items() if rs}
    names = list(methods)
    p = lambda a, b: float(stats.mannwhitneyu(methods[a]["confirmed"], methods[b]["confirmed"],
                                              alternative="two-sided").pvalue)
    tests = {f"{a} vs {b}": p(a, b) if np.isfinite(p(a, b)) else None  # null: no test (identical samples)
             for i, a in enumerate(names) for b in names[i + 1:]}
    note = (f"Confirmed hypervolume (reference (0, 0), {config['confirm']} fresh replicas) of each seed's final "
            f"binary designs; straight_through: Adam (lr {LEARNING_RATE['straight_through']}) on s, forward at "
            f"s >= 0.5, identity backward, s clipped to [0, 1]; penalty: today's annealed penalty on logits (lr "
            f"{LEARNING_RATE['penalty']}); both {config['designs']} weights, {sizes['steps']} steps, one "
            f"single-trajectory polish pass, sized to {config['budget_s']:g} s from the measured costs (calibration); "
            f"nsga2: population {POPULATION}, by the clock for the mean wall time of its seed's two gradient methods "
            "(its generations cost less as its population converges); each method's seed ran alone in "
            "its process, one method at a time, and a process may have run only some seeds (--first-seed) on a core "
            "of its own beside another; wall_s is each seed's own. Two-sided Mann-Whitney p per pair under "
            "mann_whitney.")
    out = {"name": "paper_binary", "parameters": 30, "budget_s": config["budget_s"], "better": "higher",
           "methods": methods, "mann_whitney": tests, "calibration": calibration, "plan": sizes,
           "provenance": provenance, "note": note}
    return {**out, "pilot": True} if config["pilot"] else out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--budget-s", type=float, default=400.0, help="wall seconds per method and seed")
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--first-seed", type=int, default=0,
                        help="run seeds from this one (another folder or core may run the others; a run of "
                             "all seeds over the folders merged reads them back)")
    parser.add_argument("--designs", type=int, default=8, help="weights each gradient method sweeps")
    parser.add_argument("--confirm", type=int, default=16, help="fresh replicas that confirm every final design")
    parser.add_argument("--pilot", action="store_true", help="label the results a pilot (a reduced budget)")
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("runs/straight-through"))
    parser.add_argument("--json", type=pathlib.Path, default=pathlib.Path("docs/gradients/straight_through.json"))
    args = parser.parse_args()
    jax.config.update("jax_compilation_cache_dir", str(args.out / "xla_cache"))  # before anything compiles
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
    try:
        if not args.budget_s > 0 or not np.isfinite(args.budget_s):
            raise ValueError(f"--budget-s must be a finite number of seconds > 0, got {args.budget_s}")
        for name in ("seeds", "designs"):
            if getattr(args, name) < 1:
                raise ValueError(f"--{name} must be an integer >= 1, got {getattr(args, name)}")
        if not 0 <= args.first_seed < args.seeds:
            raise ValueError(f"--first-seed must be an integer in [0, {args.seeds - 1}] (below --seeds), got "
                             f"{args.first_seed}")
        if args.confirm < 2:
            raise ValueError(f"--confirm must be an integer >= 2 (a confirmation needs a spread), got {args.confirm}")
        for method in METHODS:  # every setting refused before any work starts
            method_config(method, 0, {"steps": 1, "generations": 1}, args)
        config = {"budget_s": args.budget_s, "seeds": args.seeds, "designs": args.designs, "confirm": args.confirm,
                  "pilot": args.pilot, "learning_rates": LEARNING_RATE, "population": POPULATION}
        with run_folder.hold(args.out, config, may_change=("seeds",)) as folder:
            if (args.out / CALIBRATION).exists():
                calibration = run_folder.read_json(args.out / CALIBRATION)
            else:
                calibration = calibrate(args.designs)
                run_folder.write_json(args.out / CALIBRATION, calibration)
            sizes = plan(calibration, args.budget_s, args.designs)
            print(f"calibration {calibration}\nplan {sizes}", flush=True)
            results = {m: [] for m in METHODS}
            for seed in range(args.first_seed, args.seeds):  # methods interleaved: a partial run holds paired seeds
                for method in METHODS:  # the gradient methods first: their mean wall time is NSGA-II's budget
                    wall = (float(np.mean([results[m][-1][1] for m in METHODS if METHODS[m] == "gradient"]))
                            if METHODS[method] == "black-box" else None)
                    results[method].append(run_seed(folder.out / method / f"seed{seed}", method,
                                                    method_config(method, seed, sizes, args, wall)))
                    print(f"== {method} seed {seed}: confirmed hypervolume {results[method][-1][0]:.4g}, "
                          f"{results[method][-1][1]:.0f} s", flush=True)
                    args.json.parent.mkdir(parents=True, exist_ok=True)
                    run_folder.write_json(args.json, problem(results, config, calibration, sizes,
                                                             provenance(args.out)))
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print(f"results in {args.out} and {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
