"""The tangent chaos flag (`jaxgran.tangent`) against 16 replicas: the measurements behind docs/tangent.md.

    python experiments/studies/tangent_vs_replicas.py [--materials 300] [--replicas 16] [--chunk 25]
        [--out runs/tangent_vs_replicas] [--results docs/tangent/tangent_vs_replicas.json]

On `--materials` uniform random genomes of the paper's sheet, in both contact models (physical and
gecco2022), each driven case is flagged twice: by `--replicas` replicas (`evaluate`, the reference,
seed 0) and by one tangent run (`tangent.flags`, seed 1: a direction no replica took). A case's
replica flag is *sure* where its relative spread `std/|mean|` is more than 10x, or less than 0.1x, the
threshold `CHAOS_FACTOR * chaos_floor`; the agreement on the sure cases is the measure, the rest are
reported apart. Two tangent rules are compared: the sensitivity's (`tangent.flags`' `chaotic`) and
the finite-time Lyapunov exponent's (`lyapunov > 0`, growth of the tangent over the run). Cost: the
seconds of each call per material (FIRE included in both, compiled before timing), and the driven runs
alone, tangent against one plain forward run of the same plan, side by side.

The folder is a run folder (`run_folder.hold`): chunks of `--chunk` genomes are checkpointed
(`<model>_<start>.npz`), a killed run resumes; the results JSON (strict) holds the date, commit,
machine and command of every session that worked on the folder (`run_folder.provenance`: a resumed run's
chunks come from the earlier sessions, its costs of the driven runs from the last).
"""

from __future__ import annotations

import argparse
import os
import pathlib
import time

import jaxgran

jaxgran.configure()

import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

from jaxgran import evaluation, materials, measurement, tangent  # noqa: E402
from jaxgran.search.runs import run_folder  # noqa: E402

MODELS = ("physical", "gecco2022")
SURE = 10.0  # a replica flag is sure where its spread is SURE times above, or 1/SURE below, the threshold


def timed(fn, *args, **kwargs):
    start = time.perf_counter()
    out = fn(*args, **kwargs)
    return out, time.perf_counter() - start


def chunk(genomes: np.ndarray, scene, replicas: int) -> dict:
    """Both flags of one chunk of genomes, and the seconds each took."""
    e, t_replicas = timed(evaluation.evaluate, genomes, scene, replicas=replicas, seed=0)
    t, t_tangent = timed(tangent.flags, genomes, scene, seed=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        spread = e.gains_std / np.abs(e.gains)
    return dict(spread=spread, replica_chaotic=e.chaotic, sensitivity=t.sensitivity, growth=t.growth,
                lyapunov=t.lyapunov, tangent_chaotic=t.chaotic, retried=t.retried,
                sound=e.sound & t.sound, seconds=np.array([t_replicas, t_tangent]))


def drive_cost(genomes: np.ndarray, scene, repeats: int = 2) -> dict:
    """The driven runs alone: `tangent.runs` against `evaluation.drive` (one plain forward run of the
    same plan), both compiled first, the best of `repeats` calls each, alternated in one process."""
    m = materials.validate(genomes, scene)
    relaxed, _ = evaluation.relax(m, scene)
    plan = measurement.drive_plan(scene)
    direction = measurement.jitter(m, scene, 1, 1.0, 1, first=1)[:, 0]
    calls = {"forward": lambda: evaluation.drive(m, relaxed.position, plan, scene),
             "tangent": lambda: tangent.runs(m, relaxed.position, plan, scene, direction)}
    best = {name: np.inf for name in calls}
    for name, call in calls.items():
        call()  # compile
    for _ in range(repeats):
        for name, call in calls.items():
            best[name] = min(best[name], timed(call)[1])
    runs = len(genomes) * len(plan.w)
    return {"runs": runs, "forward_s": best["forward"], "tangent_s": best["tangent"],
            "ratio": best["tangent"] / best["forward"]}


def share(flag: np.ndarray, reference: np.ndarray) -> float | None:
    """The share of cases where two flags agree (None for no case)."""
    return float((flag == reference).mean()) if flag.size else None


def number(x) -> float | None:
    """A float for JSON, None for inf or NaN (a tangent that overflowed)."""
    return float(x) if np.isfinite(x) else None


def summarise(data: dict, scene) -> dict:
    """Agreement of the two tangent rules with the replicas, on the sure cases and on the rest."""
    threshold = measurement.CHAOS_FACTOR * measurement.chaos_floor(scene)
    sound = data["sound"]
    ratio = data["spread"][sound] / threshold  # [S, F, C]
    predicted = data["sensitivity"][sound] * measurement.JITTER[scene.dtype] / threshold
    lyapunov, reference = data["lyapunov"][sound], data["replica_chaotic"][sound]
    rules = {"sensitivity": data["tangent_chaotic"][sound], "lyapunov": ~(lyapunov <= 0)}
    sure = (ratio > SURE) | (ratio < 1 / SURE)
    names, materials_of = measurement.measured_cases(scene), np.nonzero(sound)[0]
    out = {"threshold": threshold, "materials": int(len(sound)), "sound": int(sound.sum()),
           "cases": int(reference.size), "sure_cases": int(sure.sum()),
           "sure_chaotic": int((sure & reference).sum()), "sure_regular": int((sure & ~reference).sum()),
           "unsure_cases": int((~sure).sum()), "tangent_retried_runs": int(data["retried"].sum())}
    for rule, flag in rules.items():
        wrong = sure & (flag != reference)
        listed = [{"material": int(materials_of[g]), "case": f"{names[c]}@{scene.frequencies[f]:g}",
                   "replica_spread_over_threshold": float(ratio[g, f, c]),
                   "predicted_spread_over_threshold": number(predicted[g, f, c]),
                   "lyapunov": number(lyapunov[g, f, c])} for g, f, c in zip(*np.nonzero(wrong))]
        out[rule] = {"agreement_sure": share(flag[sure], reference[sure]),
                     "missed_chaotic_sure": int((wrong & reference).sum()),
                     "false_chaotic_sure": int((wrong & ~reference).sum()),
                     "agreement_unsure": share(flag[~sure], reference[~sure]),
                     "flagged_chaotic_unsure": int(flag[~sure].sum()), "disagreements_sure": listed[:20]}
    edges = np.arange(-8, 9)  # log10 of (predicted or measured spread) / threshold; overflows in the last bin
    histogram = lambda a: np.histogram(np.log10(np.clip(np.nan_to_num(a, nan=1e8, posinf=1e8), 1e-8, 1e8)),
                                       bins=edges)[0].tolist()
    out["log10_over_threshold_histogram"] = {
        "edges": edges.tolist(), "replicas_regular_sure": histogram(ratio[sure & ~reference]),
        "replicas_chaotic_sure": histogram(ratio[sure & reference]),
        "tangent_on_regular_sure": histogram(predicted[sure & ~reference]),
        "tangent_on_chaotic_sure": histogram(predicted[sure & reference])}
    seconds = data["seconds"].sum(0)
    out["seconds_per_material"] = {"replicas": float(seconds[0] / len(sound)),
                                   "tangent": float(seconds[1] / len(sound)), "ratio": float(seconds[1] / seconds[0])}
    return out


def run(out: pathlib.Path, config: dict) -> dict:
    genomes = np.random.default_rng(2027).integers(0, 2, (config["materials"], 30))
    with run_folder.hold(out, config) as folder:
        sessions = run_folder.read_json(folder.out / run_folder.CONFIG)[run_folder.PROVENANCE]
        results = {"provenance": sessions, "nproc": os.cpu_count(), "settings": config, "models": {}}
        for name in MODELS:
            scene = jaxgran.preset(name)
            evaluation.evaluate(genomes[:1], scene, replicas=config["replicas"])  # compile both before timing
            tangent.flags(genomes[:1], scene)
            parts = []
            for start in tqdm(range(0, len(genomes), config["chunk"]), desc=name, unit="chunk"):
                path = folder.out / f"{name}_{start:05d}.npz"
                if not path.exists():
                    part = chunk(genomes[start:start + config["chunk"]], scene, config["replicas"])
                    folder.write(path.name, lambda file: np.savez(file, **part))
                with np.load(path) as saved:
                    parts.append(dict(saved))
            data = {k: np.concatenate([p[k] for p in parts]) if k != "seconds" else np.stack([p[k] for p in parts])
                    for k in parts[0]}
            results["models"][name] = summarise(data, scene)
            results["models"][name]["drive_cost"] = drive_cost(genomes[:config["chunk"]], scene)
        run_folder.write_json(folder.out / "results.json", results)
    return results


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--materials", type=int, default=300, help="random genomes per contact model (>= 1)")
    parser.add_argument("--replicas", type=int, default=16, help="replicas of the reference flag (>= 2)")
    parser.add_argument("--chunk", type=int, default=25, help="genomes per checkpointed chunk (>= 1)")
    parser.add_argument("--out", type=pathlib.Path, default=None, help="run folder")
    parser.add_argument("--results", type=pathlib.Path, default=None,
                        help="also write the results JSON here (e.g. docs/tangent/tangent_vs_replicas.json)")
    args = parser.parse_args(argv)

    def configure() -> dict:
        for flag, low in (("materials", 1), ("replicas", 2), ("chunk", 1)):
            if getattr(args, flag) < low:
                raise ValueError(f"--{flag} must be an integer >= {low}, got {getattr(args, flag)}")
        return {"materials": args.materials, "replicas": args.replicas, "chunk": args.chunk}

    def go(out: pathlib.Path, config: dict) -> dict:
        results = run(out, config)
        if args.results is not None:
            args.results.parent.mkdir(parents=True, exist_ok=True)
            run_folder.write_json(args.results, results)
        return {name: {k: r[k] for k in ("sure_cases", "unsure_cases", "seconds_per_material", "drive_cost")}
                | {rule: r[rule]["agreement_sure"] for rule in ("sensitivity", "lyapunov")}
                for name, r in results["models"].items()}

    return run_folder.command(go, configure, args.out, "tangent_vs_replicas")


if __name__ == "__main__":
    raise SystemExit(main())
