"""The linear response (`jaxgran.linear_response`) against the driven runs as the drive amplitude falls:
the measurements behind docs/linear_response.md.

    python experiments/studies/linear_response.py [--materials 20] [--replicas 4]
        [--amplitudes 1e-2,3e-3,1e-3,3e-4,1e-4,1e-5] [--out runs/linear_response]
        [--results docs/linear_response/linear_response.json] [--figure docs/linear_response/linear_response.png]

On `--materials` uniform random binary genomes of the physical preset (seed 2027), `evaluate` (seed 0,
`--replicas` replicas) at each amplitude against the amplitude-free linear gains, both readings
(`measured=True`: the velocity-Verlet steady state read through the record's window; False: the
continuous amplitude ratio). A case agrees where `|G_linear - G_runs| <= max(2 std, floor G_max)`, `std`
the replicas' sample std, `floor = 5 x` the start's transient share of the record (`transient`, the
tolerance of tests/test_linear_response.py: 1.05e-3 for the paper's protocol) and `G_max` the material's
largest gain (the transient is a share of its response to the drive's start, at its own modes); the amplitude bound is
the largest amplitude at or below which every sound case agrees, for all materials and for each (beside
its `contact_margin`, the smallest distance of its relaxed state from a contact's edge). The AND-ness <= 1 bound of a linear
sheet is checked on the linear gains and set beside the driven runs' AND-ness. Cost: seconds per material
of the jitted linear gains against `evaluate`'s path at `--replicas` (FIRE and the driven runs), both
compiled first, the best of 2 calls each, alternated in one process.

The folder is a run folder (`run_folder.hold`): each amplitude's evaluation is checkpointed
(`runs_<amplitude>.npz`), a killed run resumes; the results JSON (strict) holds the date, commit, machine
and command of every session that worked on the folder.
"""

from __future__ import annotations

import argparse
import math
import os
import pathlib
import time

import jaxgran

jaxgran.configure()

import jax  # noqa: E402
import numpy as np  # noqa: E402

from jaxgran import evaluation, linear_response, materials, measurement  # noqa: E402
from jaxgran.search.runs import run_folder  # noqa: E402


def transient(scene) -> float:
    """The start's transient share of the record: `exp(-drag t0/(2m)) * 2m/(drag T)` (record from `t0`,
    window `T`; every free mode decays at least at `drag/(2m)`, the DFT averages the envelope)."""
    rate = scene.drag / (2 * scene.mass)
    return math.exp(-rate * scene.record_start * scene.time_step) / (rate * scene.window * scene.time_step)


def timed(fn, *args, **kwargs):
    start = time.perf_counter()
    out = fn(*args, **kwargs)
    return out, time.perf_counter() - start


def linear_gains(s: np.ndarray, scene) -> tuple[dict, dict]:
    """Both readings of the linear gains `[G, F, C]` and their `ok [G]`, and the jitted functions."""
    out, fns = {}, {}
    for name, measured in (("measured", True), ("continuous", False)):
        fns[name] = jax.jit(linear_response.gains_fn(scene, measured=measured))
        g = fns[name](s)
        out[name], out[f"{name}_ok"] = np.asarray(g.gains), np.asarray(g.ok)
    return out, fns


def cost(m, scene, linear_fn, replicas: int, repeats: int = 2) -> dict:
    """Seconds per material, side by side in this process, both compiled before (by the study itself):
    the jitted linear gains (FIRE, Hessian, one solve per tone) against `evaluate`'s path (`evaluation.relax`
    and `evaluate_at`: FIRE and `replicas` x 6 driven runs of 1e4 steps), the best of `repeats` each,
    alternated."""
    s = materials.fractions(m, scene)

    def runs():
        relaxed, spectrum = evaluation.relax(m, scene)
        return evaluate_at(m, relaxed, spectrum, scene, scene.amplitude, replicas)

    calls = {"linear": lambda: jax.block_until_ready(linear_fn(s)), "evaluate": runs}
    best = {name: np.inf for name in calls}
    for _ in range(repeats):
        for name, call in calls.items():
            best[name] = min(best[name], timed(call)[1])
    g = len(s)
    return {"materials": g, "replicas": replicas, "linear_s_per_material": best["linear"] / g,
            "evaluate_s_per_material": best["evaluate"] / g, "ratio": best["evaluate"] / best["linear"],
            "load_average": list(os.getloadavg()), "cores": os.cpu_count()}


def number(x) -> float | None:
    return float(x) if np.isfinite(x) else None


def contact_margin(positions: np.ndarray, scene) -> np.ndarray:
    """Each relaxed material's `[G]` smallest distance from a contact's edge (length units): `|r - D|` of
    every pair of disks, `|y - D/2|` and `|Ly - y - D/2|` of every disk at the walls (positions
    `[G, N, 2]`). A drive that moves two disks by more than it, relative to each other, opens or closes
    a contact."""
    lx, ly = scene.box
    d = positions[:, :, None] - positions[:, None, :]
    dx = d[..., 0] - np.round(d[..., 0] / lx) * lx
    r = np.hypot(dx, d[..., 1])
    i, j = np.triu_indices(scene.n_disks, 1)
    y = positions[..., 1]
    walls = np.concatenate([np.abs(y - scene.diameter / 2), np.abs(ly - y - scene.diameter / 2)], axis=1)
    return np.minimum(np.abs(r[:, i, j] - scene.diameter).min(1), walls.min(1))


def scale(gains: np.ndarray) -> np.ndarray:
    """The largest gain of each material, over its tones and cases, `[..., F, C] -> [..., 1, 1]`."""
    return np.abs(gains).max((-2, -1), keepdims=True)


def summarise(runs: dict, linear: dict, amplitudes, scene, margin: np.ndarray) -> dict:
    """Per amplitude and reading: the share of sound cases that agree, the relative differences, chaos."""
    floor = 5 * transient(scene)
    out = {"floor": floor, "transient": transient(scene), "amplitudes": []}
    for a in amplitudes:
        r = runs[a]
        row = {"amplitude": a, "sound": int(r["sound"].sum()),
               "chaotic_cases": int(r["chaotic"][r["sound"]].sum()), "readings": {}}
        for reading in ("measured", "continuous"):
            ok = r["sound"] & linear[f"{reading}_ok"]
            diff = np.abs(linear[reading] - r["gains"])[ok]
            rel = diff / np.abs(r["gains"][ok])
            agree = diff <= np.maximum(2 * r["gains_std"][ok], floor * scale(r["gains"][ok]))
            row["readings"][reading] = {
                "materials": int(ok.sum()), "cases": int(agree.size), "agree": float(agree.mean()),
                "median_relative_difference": float(np.median(rel)), "max_relative_difference": float(rel.max()),
                "materials_all_agree": int(agree.reshape(len(agree), -1).all(-1).sum())}
        andness = measurement.andness(r["gains"][:, 0])
        row["runs_andness_above_1"] = int((andness[r["sound"]] > 1).sum())
        row["runs_andness_max"] = number(np.nanmax(np.where(r["sound"], andness, np.nan)))
        row["seconds"] = float(r["seconds"])
        out["amplitudes"].append(row)
    for reading in ("measured", "continuous"):
        agreeing = [row["amplitude"] for row in out["amplitudes"] if row["readings"][reading]["agree"] == 1.0]
        below = [a for a in sorted(amplitudes) if all(b in agreeing for b in sorted(amplitudes) if b <= a)]
        out[f"{reading}_bound"] = max(below) if below else None  # every case agrees at and below it
    ok = linear["measured_ok"]
    per_material = []
    for g in range(len(margin)):
        agreeing = [a for a in amplitudes if ok[g] and runs[a]["sound"][g] and (np.abs(linear["measured"][g] - runs[a]["gains"][g])
                    <= np.maximum(2 * runs[a]["gains_std"][g], floor * scale(runs[a]["gains"][g]))).all()]
        below = [a for a in sorted(amplitudes) if all(b in agreeing for b in sorted(amplitudes) if b <= a)]
        per_material.append({"material": g, "contact_margin": float(margin[g]), "bound": max(below) if below else None})
    out["materials"] = per_material  # the measured reading's bound per material, beside its contact margin
    lin_and = measurement.gateness(linear["measured"][ok], "AND")  # [G, F]
    lin_xor = measurement.gateness(linear["measured"][ok], "XOR")
    out["linear_gates"] = {"materials": int(ok.sum()), "andness_max": float(lin_and.max()),
                           "andness_at_most_1": bool((lin_and <= 1 + 1e-12).all()),
                           "xorness_max": float(lin_xor.max()), "xorness_above_1": int((lin_xor > 1).sum()),
                           "tones_x_materials": int(lin_xor.size)}
    return out


def figure(runs: dict, linear: dict, amplitudes, scene, path: pathlib.Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for reading, marker, colour in (("measured", "o", "C0"), ("continuous", "s", "C3")):
        med, worst = [], []
        for a in amplitudes:
            r = runs[a]
            ok = r["sound"] & linear[f"{reading}_ok"]
            rel = (np.abs(linear[reading] - r["gains"]) / np.abs(r["gains"]))[ok]
            med.append(np.median(rel))
            worst.append(rel.max())
        ax.loglog(amplitudes, med, marker + "-", color=colour, label=f"{reading}: median")
        ax.loglog(amplitudes, worst, marker + "--", color=colour, label=f"{reading}: worst")
    spread = [np.nanmedian((runs[a]["gains_std"] / np.abs(runs[a]["gains"]))[runs[a]["sound"]]) for a in amplitudes]
    ax.loglog(amplitudes, spread, "k:", label="replica spread (median std/mean)")
    ax.axhline(5 * transient(scene), color="grey", lw=0.8, label="floor: 5 x transient")
    ax.set_xlabel(f"drive amplitude A (disk diameter D = {scene.diameter:.4f})")
    ax.set_ylabel("|G linear - G runs| / G runs")
    ax.set_title(f"linear response against the driven runs, {len(runs[amplitudes[0]]['sound'])} random materials")
    ax.legend(fontsize=7)
    run_folder.save_figure(fig, path, dpi=120, bbox_inches="tight")


def evaluate_at(m, relaxed, spectrum, scene, amplitude: float, replicas: int) -> dict:
    """`evaluate(m, scene.replace(amplitude=amplitude), replicas=replicas)`'s gains, their replica std,
    chaos flags and soundness, from one relaxation and with the driven runs compiled once for every
    amplitude (`Scene.amplitude` enters only the drive plan's amplitudes and the gains' input spectrum;
    a Scene per amplitude would compile `evaluate` again for each)."""
    at = scene.replace(amplitude=amplitude)
    jitter = measurement.JITTER[scene.dtype]
    outputs, runs = evaluation.replica_runs(m, relaxed.position, measurement.drive_plan(at), scene, replicas,
                                            jitter, 0)
    g, f, c = len(m.stiffness), len(scene.frequencies), len(measurement.measured_cases(scene))
    stats = measurement.replica_summary(measurement.gains(outputs.reshape(g, replicas, f, c), at), 1,
                                        measurement.chaos_floor(at, jitter))
    sound = measurement.sound(np.asarray(relaxed.converged), spectrum.minimum,
                              runs.finite.all(-1), runs.resolved.all(-1))
    return dict(gains=stats.mean, gains_std=stats.std, chaotic=stats.chaotic, sound=sound)


def run(out: pathlib.Path, config: dict, figure_path: pathlib.Path | None) -> dict:
    genomes = np.random.default_rng(2027).integers(0, 2, (config["materials"], 30))
    amplitudes = config["amplitudes"]
    base = jaxgran.physical()
    m = materials.validate(genomes, base)
    with run_folder.hold(out, config) as folder:
        sessions = run_folder.read_json(folder.out / run_folder.CONFIG)[run_folder.PROVENANCE]
        relaxed, spectrum = evaluation.relax(m, base)
        runs = {}
        for a in amplitudes:
            path = folder.out / f"runs_{a:.0e}.npz"
            if not path.exists():
                part, seconds = timed(evaluate_at, m, relaxed, spectrum, base, a, config["replicas"])
                folder.write(path.name, lambda file: np.savez(file, seconds=seconds, **part))
                print(f"amplitude {a:g}: {seconds:.1f} s", flush=True)
            with np.load(path) as saved:
                runs[a] = dict(saved)
        linear, fns = linear_gains(materials.fractions(m, base), base)
        results = {"provenance": sessions, "nproc": os.cpu_count(), "settings": config,
                   **summarise(runs, linear, amplitudes, base, contact_margin(np.asarray(relaxed.position), base)),
                   "cost": cost(m, base, fns["measured"], config["replicas"])}
        run_folder.write_json(folder.out / "results.json", results)
        if figure_path is not None:
            figure_path.parent.mkdir(parents=True, exist_ok=True)
            figure(runs, linear, amplitudes, base, figure_path)
    return results


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--materials", type=int, default=20, help="random genomes (>= 1)")
    parser.add_argument("--replicas", type=int, default=4, help="replicas per driven case (>= 2)")
    parser.add_argument("--amplitudes", default="1e-2,3e-3,1e-3,3e-4,1e-4,1e-5",
                        help="drive amplitudes, comma-separated, each > 0")
    parser.add_argument("--out", type=pathlib.Path, default=None, help="run folder")
    parser.add_argument("--results", type=pathlib.Path, default=None,
                        help="also write the results JSON here (e.g. docs/linear_response/linear_response.json)")
    parser.add_argument("--figure", type=pathlib.Path, default=None,
                        help="the figure (e.g. docs/linear_response/linear_response.png)")
    args = parser.parse_args(argv)

    def configure() -> dict:
        for flag, low in (("materials", 1), ("replicas", 2)):
            if getattr(args, flag) < low:
                raise ValueError(f"--{flag} must be an integer >= {low}, got {getattr(args, flag)}")
        try:
            amplitudes = sorted({float(a) for a in args.amplitudes.split(",")}, reverse=True)
        except ValueError:
            raise ValueError(f"--amplitudes must be comma-separated numbers > 0, got {args.amplitudes!r}") from None
        if not all(math.isfinite(a) and a > 0 for a in amplitudes):
            raise ValueError(f"--amplitudes must be comma-separated numbers > 0, got {args.amplitudes!r}")
        return {"materials": args.materials, "replicas": args.replicas, "amplitudes": amplitudes}

    def go(out: pathlib.Path, config: dict) -> dict:
        results = run(out, config, args.figure)
        if args.results is not None:
            args.results.parent.mkdir(parents=True, exist_ok=True)
            run_folder.write_json(args.results, results)
        return {k: results[k] for k in ("measured_bound", "continuous_bound", "linear_gates", "cost")}

    return run_folder.command(go, configure, args.out, "linear_response")


if __name__ == "__main__":
    raise SystemExit(main())
