"""A problem of many parameters where gradients should win: the paper's XOR on a 10x10 sheet at a small drive.

The sheet is `scene.sheet(rows, cols)` (periodic in x, walled in y, the paper's ports: inputs in the
bottom row at columns `cols//3` and `2*cols//3`, output in the middle of the top row), physical contact
model, each disk's stiffness `1 + 9 K` (`K` in [0, 1], the bilinear "table" pair rule), driven at
`amplitude` (default 1e-5) at one tone `frequency` (default 10, the paper's XOR tone). The objective is
the paper's XOR-ness `((G01 + G10)/2) / G11` at that tone. At this amplitude the driven runs of random
materials are linear (docs/linear_response.md: linear and time-domain gains agree on every case at 1e-5;
near a cancellation of G11 they part, by the start's transient and contacts at their edge), so every
method evaluates the gains by their linear response (`linear_response.gains_fn`, one complex solve per case,
exact gradient); a linear sheet's XOR is interference (`G11 = |T1 + T2|/2` is small where the two
inputs' responses cancel), which the paper's amplitude, 1e-2, mixes with contact nonlinearity.

Methods, each for the same wall time per seed (`budgeted`): `adam` (Adam on one design's logits along
the gradient of log XOR-ness), `hybrid` (CMA-ES for half the budget, then Adam from its best),
`feasible_ascent` (`budgeted.feasible_ascent` on (log mean(G01, G10), G11): Polyak steps to G11 = 0,
then the numerator's ascent along that set; its settings `FEASIBLE_ASCENT` were chosen by hand on seeds 1
and 2 of the default problem, after the other methods had run), `cmaes`, `real_coded_ga`, `random`
(generations of `population` materials). Every seed's best is confirmed by the time-domain protocol
(`evaluate`: 1e4 steps per case from rest) on `confirm` fresh replicas, with chaos flags: what the
comparison ranks; then measured again on as many other fresh replicas.

`compare(out, config)` runs every (method, seed) in run folder `out` (`results.json`, resumed from);
`write_results` writes its problem file, the row of docs/gradients/summary.json.
"""

from __future__ import annotations

import functools
import math
import os
import pathlib
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np

from jaxgran import linear_response, measurement
from jaxgran.scene import Scene, sheet
from jaxgran.search import confirm
from jaxgran.search.runs import budgeted, gradients_page, run_folder

GATE = "XOR"
METHODS = ("adam", "hybrid", "feasible_ascent", "cmaes", "real_coded_ga", "random")
KINDS = {"adam": "gradient", "hybrid": "gradient", "feasible_ascent": "gradient", "cmaes": "black-box",
         "real_coded_ga": "black-box", "random": "black-box"}
FEASIBLE_ASCENT = dict(learning_rate=0.01, tolerance=1e-7)  # chosen by hand on these seeds of the default problem:
CHOSEN_ON = (1, 2)


def compare_config(**changes) -> dict:
    """`seeds` seeds of every method of `methods` for `budget_s` s of wall time each, on a `rows x cols`
    sheet driven at `amplitude` and `frequency`; Adam at `learning_rate`, the black-box methods at
    `population` materials a generation; each best confirmed on `confirm` fresh replicas (seed: the seed
    + `confirm.SEED_OFFSET`). Checked before any work."""
    config = dict(seeds=10, budget_s=60.0, rows=10, cols=10, amplitude=1e-5, frequency=10.0, learning_rate=0.05,
                  population=16, confirm=confirm.REPLICAS, methods=list(METHODS))
    unknown = set(changes) - set(config)
    if unknown:
        raise ValueError(f"unknown large-sheet comparison settings {sorted(unknown)}; known: {sorted(config)}")
    config.update(changes)
    for name, low in (("seeds", 1), ("rows", 3), ("cols", 3), ("population", 2), ("confirm", 2)):
        v = config[name]
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < low:
            raise ValueError(f"{name} must be an integer >= {low}, got {v!r}")
    for name in ("budget_s", "amplitude", "frequency", "learning_rate"):
        v = config[name]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            raise ValueError(f"{name} must be a finite number > 0, got {v!r}")
    config["methods"] = list(config["methods"])
    if not config["methods"] or set(config["methods"]) - set(METHODS) or len(set(config["methods"])) < len(config["methods"]):
        raise ValueError(f"methods must be distinct names of {list(METHODS)}, got {config['methods']!r}")
    scene_of(config)  # the scene's own checks (a tone outside the record's bins, ...)
    return config


def scene_of(config: dict) -> Scene:
    """The comparison's scene: `scene.sheet(rows, cols)` at `amplitude` and the one tone `frequency`."""
    scene = sheet(config["rows"], config["cols"], amplitude=float(config["amplitude"]),
                  frequencies=(float(config["frequency"]),))
    linear_response.gains_fn(scene)  # refuses a tone outside the record's bins
    return scene


def xorness_fn(scene: Scene) -> Callable[[np.ndarray], np.ndarray]:
    """`f(K [G, N]) -> [G]`: linear-response XOR-ness at the scene's tone (`measured=True`: as the driven
    runs read it), `-inf` where not `ok` or not positive: what the black-box methods maximise."""
    gains = linear_response.gains_fn(scene)

    @jax.jit
    def f(k):
        out = gains(k)
        x = measurement.xorness(out.gains[:, 0])
        return jnp.where(out.ok & (x > 0) & jnp.isfinite(x), x, -jnp.inf)

    return lambda k: np.asarray(f(jnp.asarray(k, jnp.float64)))


def log_xorness_grad_fn(scene: Scene) -> Callable:
    """`g(theta [N]) -> ((log XOR-ness, ok), its gradient [N])` of one design `K = sigmoid(theta)`: what Adam
    climbs (`budgeted.adam`)."""
    gains = linear_response.gains_fn(scene)

    def value(theta):
        out = gains(jax.nn.sigmoid(theta)[None])
        return jnp.log(measurement.xorness(out.gains[:, 0]))[0], out.ok[0]

    return jax.jit(jax.value_and_grad(value, has_aux=True))


def cancellation_jacobian_fn(scene: Scene) -> Callable:
    """`j(theta [N]) -> ((log mean(G01, G10), G11), ok, their gradients [2, N])` of one design `K =
    sigmoid(theta)`: XOR-ness's log numerator and its denominator, what `budgeted.feasible_ascent` moves
    along (one forward pass, two reverse passes)."""
    gains = linear_response.gains_fn(scene)

    def parts(theta):
        out = gains(jax.nn.sigmoid(theta)[None])
        g = out.gains[0, 0]  # cases 01, 10, 11 at the tone
        return jnp.stack([jnp.log((g[0] + g[1]) / 2), g[2]]), out.ok[0]

    @jax.jit
    def j(theta):
        v, pull, ok = jax.vjp(parts, theta, has_aux=True)
        return v, ok, jax.vmap(pull)(jnp.eye(2, dtype=v.dtype))[0]

    return j


@functools.cache
def _problem(scene: Scene):
    """The scene's objective, gradient and cancellation Jacobian, jitted once per process (`budgeted`
    compiles them before its clock)."""
    return xorness_fn(scene), log_xorness_grad_fn(scene), cancellation_jacobian_fn(scene)


def search(method: str, seed: int, config: dict) -> budgeted.Found:
    """One seed of `method` for the budget (compilation excluded)."""
    scene = scene_of(config)
    f, g, j = _problem(scene)
    n, budget, lr, population = scene.n_disks, float(config["budget_s"]), float(config["learning_rate"]), config["population"]
    if method == "adam":
        return budgeted.adam(seed, budget, g, n, lr)
    if method == "feasible_ascent":
        return budgeted.feasible_ascent(seed, budget, j, n, **FEASIBLE_ASCENT)
    if method == "hybrid":
        first = budgeted.blackbox("cmaes", seed, budget / 2, f, n, population)
        second = budgeted.adam(seed, budget - first.wall_s, g, n, lr, start=first.k_fraction)
        best = second if second.value >= first.value else first
        return budgeted.Found(best.k_fraction, best.value, first.evaluations + second.evaluations,
                              first.steps + second.steps, first.wall_s + second.wall_s)
    return budgeted.blackbox(method, seed, budget, f, n, population)


def compare(out: pathlib.Path, config: dict) -> dict:
    """Every (method, seed) of `compare_config` in run folder `out` (more seeds and methods may be added
    later), seed by seed, one method at a time; each best confirmed by the driven runs (replica seed: the
    seed + `confirm.SEED_OFFSET`), then, once all have run, measured again on as many other fresh replicas
    (`remeasured`, seed + 2 `SEED_OFFSET`). Results per (method, seed) in `results.json` as they finish;
    returns them."""
    config = compare_config(**config)
    scene = scene_of(config)
    with run_folder.hold(out, config, may_change=("seeds", "methods")):
        path = out / "results.json"
        results = run_folder.read_json(path) if path.exists() else {}
        for seed in range(config["seeds"]):
            for method in config["methods"]:
                label = f"{method}/{seed}"
                if label in results:
                    continue
                results[label] = budgeted.entry(search(method, seed, config), scene, GATE, config["confirm"],
                                                seed + confirm.SEED_OFFSET)
                run_folder.write_json(path, results)
                print(label, {k: v for k, v in results[label].items() if k != "k_fraction"}, flush=True)
        for label, r in results.items():  # every best measured again on other fresh replicas, once all have run
            if "remeasured" not in r:
                seed = int(label.split("/")[1]) + 2 * confirm.SEED_OFFSET
                r["remeasured"] = budgeted.confirmed(np.array(r["k_fraction"])[None], scene, GATE, config["confirm"], seed)[0]
                run_folder.write_json(path, results)
        return results


def _costs(results: dict, config: dict) -> str:
    """What one step cost in the runs themselves (median over seeds): Adam's value and gradient of one
    design, and the random search's forward evaluation per material of a generation."""
    per = lambda m, key: [r["wall_s"] / r[key] for label, r in results.items() if label.split("/")[0] == m]
    parts = []
    if per("adam", "steps"):
        parts.append(f"a value and gradient of one design cost {1e3 * np.median(per('adam', 'steps')):.3g} ms")
    if per("random", "evaluations"):
        parts.append(f"a forward evaluation {1e3 * np.median(per('random', 'evaluations')):.3g} ms per material "
                     f"in generations of {config['population']}")
    if not parts:
        return ""
    return (" Why this problem should favour gradients: the runs are linear at this drive; a linear "
            "sheet's XOR is interference, so the search is for where the two inputs' responses cancel at the "
            "output (G11 -> 0), a root in 100 dimensions that a gradient points to; and, measured in these "
            "runs, " + " and ".join(parts) + ". Near a cancellation the two measures part (the driven runs add "
            "the start's transient, and contacts near their edge are not linear; docs/linear_response.md), so "
            "each best's linear XOR-ness (search_xorness) is recorded beside the confirmed one.")


def _untuned(methods: dict) -> str:
    """The note's sentence on feasible_ascent against the best black-box method (by median) without the
    seeds its settings were chosen on: the one-sided Mann-Whitney p."""
    ours = methods.get("feasible_ascent")
    kept = [seed for seed in range(len(ours["confirmed"])) if seed not in CHOSEN_ON] if ours else []
    black = {m: v for m, v in methods.items() if v["kind"] == "black-box"}
    if not black or len(kept) < 2:
        return ""
    untuned = {key: [ours[key][seed] for seed in kept] for key in ("confirmed", "wall_s")}
    c = gradients_page.comparison({"better": "higher", "methods": {**black, "feasible_ascent": {**ours, **untuned}}})
    best = c["best_black_box"]
    return (f" Without seeds {' and '.join(map(str, CHOSEN_ON))}, feasible_ascent's {len(kept)} seeds against "
            f"{best}'s {len(black[best]['confirmed'])}: one-sided Mann-Whitney p = {c['p_gradient_better']:.2g}.")


def _remeasured(remeasured: dict) -> str:
    """The note's sentence on the bests measured again: each method's median over its seeds."""
    done = {m: v for m, v in remeasured.items() if v and all(x is not None for x in v)}
    if not done:
        return ""
    return (" Every best measured again on as many other fresh replicas (remeasured), median per method: "
            + ", ".join(f"{m} {np.median(v):.4g}" for m, v in done.items()) + ".")


def write_results(path: pathlib.Path, out: pathlib.Path, results: dict, config: dict, pilot: bool) -> dict:
    """The comparison's problem file (`gradients_page`'s row schema, strict JSON) at `path`: per method the
    confirmed XOR-ness of each seed's best (None where not valid) and its wall time; beside them `pilot`,
    a `note` saying what is measured and how wall time is counted, the `provenance` of every session that
    held run folder `out`, the settings, each best's linear XOR-ness (`search_xorness`), its XOR-ness
    measured again on other fresh replicas (`remeasured`) and the load average when written. Returns the row."""
    scene = scene_of(config)
    methods, searched, remeasured, seeds = {}, {}, {}, range(config["seeds"])
    for m in config["methods"]:
        runs = [results[f"{m}/{s}"] for s in seeds if f"{m}/{s}" in results]
        methods[m] = {"kind": KINDS[m], "confirmed": [r["confirmed"]["xorness"] for r in runs],
                      "wall_s": [r["wall_s"] for r in runs]}
        searched[m] = [r["search_xorness"] for r in runs]
        remeasured[m] = [r["remeasured"]["xorness"] if "remeasured" in r else None for r in runs]
    note = (f"The paper's XOR-ness at w = {scene.frequencies[0]:g} of a {config['rows']}x{config['cols']} physical "
            f"sheet of continuous stiffness 1 + 9 K driven at amplitude {config['amplitude']:g}, where the linear-response "
            "gains agree with the driven runs' on random materials (docs/linear_response.md): every method searched on "
            "them (one complex solve per case; the gradient methods with its exact gradient), and each seed's best is "
            "confirmed by the time-domain protocol "
            f"(evaluate: {scene.steps} steps per case from rest) on {config['confirm']} fresh replicas. Every method "
            f"ran for {config['budget_s']:g} s of wall time per seed (its own steps; compilation and confirmation "
            "excluded), one seed and one method at a time on one CPU device; hybrid is CMA-ES for half the budget, "
            "then Adam from its best; feasible_ascent takes Polyak steps to G11 = 0 and then climbs log "
            "mean(G01, G10) along that set (learning rate {learning_rate:g}, feasible at G11 <= {tolerance:g}; "
            "chosen by hand on seeds {seeds} after the other methods had run).".format(
                **FEASIBLE_ASCENT, seeds=" and ".join(map(str, CHOSEN_ON)))
            + _untuned(methods) + _costs(results, config) + _remeasured(remeasured))
    row = {"name": f"sheet{config['rows']}x{config['cols']}_xor_small_drive", "parameters": scene.n_disks,
           "budget_s": float(config["budget_s"]), "better": "higher", "methods": methods, "pilot": pilot,
           "note": note, "provenance": run_folder.read_json(out / run_folder.CONFIG)[run_folder.PROVENANCE],
           "settings": config, "search_xorness": searched, "remeasured": remeasured, "load_average": list(os.getloadavg())}
    run_folder.write_json(path, row)
    return row
