"""Random search (docs/protocol.md, section 8): uniform random materials, scored in chunks so memory stays
bounded, in a run folder like every search's (`run_folder`), each chunk logged as it ends
(`generations/`), so that a killed run resumes after its last chunk.

Folder: `config.json` (settings and provenance), `generations/` (each chunk's scores and the wall time
of the chunks done so far, over every session), `samples.npz` (genomes, objectives and their standard
errors, chaos flags), `front.json` (the samples' non-dominated materials in AND-ness and XOR-ness, and the
best and worst of each histogram, each with its `confirmed` record: fresh replicas, `confirm`, or with
`confirm_adaptive` only for the materials that need them, `confirm.FEW` for the others, the authors'
XOR-ness at w1 measured on the same replicas as the rest of the record),
`histograms.png` (Fig. 3c; empty panels saying so without a valid sample) and last `summary.json`
(statistics beside the paper's, each null where no sample is valid; the chaotic share of each case,
null for one replica, which cannot tell, or without a valid sample; the front's hypervolume as sampled
and as confirmed; `objectives`, the front's objective names; `wall_seconds`, every session's chunks and
the last one's confirmation; `confirmation`, with the replica-runs of both confirmations, the scene's and
the authors' at w1), whose presence marks the run finished.
A scene must drive two frequencies (AND-ness at the first, XOR-ness at the second); one that does not,
as the evoapps2022 presets, is refused by `default_config`.
"""

from __future__ import annotations

import pathlib
import time

import numpy as np
from tqdm import tqdm

import jaxgran
from jaxgran import measurement
from jaxgran.evaluation import replica_settings
from jaxgran.search import confirm
from jaxgran.search.algorithms import nsga2
from jaxgran.search.objectives import Objective
from jaxgran.search.runs import run_folder
from jaxgran.search.algorithms.hypervolume import hypervolume

KEYS = ("andness", "xorness", "xorness_w1")  # the histograms: AND-ness at w1, XOR-ness at w2, XOR-ness at w1
PAPER = {"andness": {"min": 0.026, "max": 7.88, "mean": 0.760},  # the paper's text, its Fig. 3c
         "xorness_w1": {"min": 0.21, "max": 60.24, "mean": 1.622}}  # the authors drove XOR-ness at w = 7


def default_config(**changes) -> dict:
    """`samples` uniform random materials (seed `seed`) of `preset`, each measured with `replicas`
    (default: the preset's, `evaluation.replica_settings`), the marked ones confirmed with `confirm` fresh
    replicas (seed `seed + confirm.SEED_OFFSET`), every one of them (`confirm_adaptive` None) or only
    those that need them (`"spread"`, `"tangent"`: `confirm.confirm`)."""
    config = dict(samples=5000, seed=0, preset="physical", dtype=None, chunk=250, replicas=None,
                  confirm=confirm.REPLICAS, confirm_adaptive=None)
    unknown = set(changes) - set(config)
    if unknown:
        raise ValueError(f"unknown random-search settings {sorted(unknown)}")
    config.update(changes)
    scene = jaxgran.preset(config["preset"], dtype=config["dtype"])
    if len(scene.frequencies) != 2:
        raise ValueError(f"preset {config['preset']!r} drives {len(scene.frequencies)} frequency "
                         f"{scene.frequencies}; the random search needs two drive frequencies (AND-ness at the "
                         "first, XOR-ness at the second): use physical, gecco2022, fast or gecco2023")
    Objective.paper(scene).check(scene)
    config["dtype"] = scene.dtype
    config["replicas"] = replica_settings(scene, config["replicas"])[0]
    for name in ("samples", "chunk"):
        if not isinstance(config[name], int) or config[name] < 1:
            raise ValueError(f"{name} must be an integer >= 1, got {config[name]!r}")
    if not isinstance(config["confirm"], int) or config["confirm"] < 2:
        raise ValueError(f"confirm must be an integer >= 2 (replicas, for a standard error), got {config['confirm']!r}")
    confirm.check_adaptive(config["confirm_adaptive"])
    return config


def sample(samples: int, seed: int, scene, chunk: int = 250, replicas: int | None = None,
           folder: run_folder.RunFolder | None = None) -> dict:
    """Score `samples` uniform random genomes from replica means: AND-ness at `frequencies[0]`, XOR-ness
    at `frequencies[-1]`, and the authors' variant, XOR-ness at `frequencies[0]`. With a `folder`, each
    chunk is logged as it ends (`RunFolder.append`, with `wall_seconds`: the time of the chunks done so
    far, in every session) and a rerun resumes after the last logged chunk.

    Sampled and scored by the paper's objective of the scene's inputs (`Objective.paper`: AND-ness
    and XOR-ness `-inf` where a material is not valid, `measurement.valid`). Returns numpy arrays:
    `genomes [S, N]`; `andness`, `xorness`, `xorness_w1`, `andness_sem`, `xorness_sem`, `valid` `[S]`;
    `chaotic [S, F, K]` (per measured case, `measurement.case_names(K)`; all False for one replica, which
    cannot tell).
    """
    genomes = np.random.default_rng(seed).integers(0, 2, (samples, scene.n_disks)).astype(np.int8)
    names = ("andness", "xorness", "xorness_w1", "andness_sem", "xorness_sem", "valid", "chaotic")
    log = [] if folder is None else folder.log()
    parts = [tuple(entry[n] for n in names) for entry in log]
    wall = float(log[-1]["wall_seconds"]) if log else 0.0
    starts = range(0, samples, chunk)
    goal = Objective.paper(scene)
    for i in tqdm(range(len(parts), len(starts)), desc="random materials", unit="chunk", initial=len(parts),
                  total=len(starts)):
        start = time.perf_counter()
        values, sound = goal.sample(genomes[starts[i]:starts[i] + chunk], scene, replicas)
        f, sem = goal.score(values, sound)
        summary = measurement.replica_summary(values, 1, measurement.chaos_floor(scene))
        chaotic = np.zeros(summary.mean.shape, bool) if summary.chaotic is None else summary.chaotic
        xor_w1 = measurement.xorness(measurement.driven(summary.mean[:, 0]))
        parts.append((f[:, 0], f[:, 1], np.asarray(xor_w1), sem[:, 0], sem[:, 1],
                      np.isfinite(f).all(-1), chaotic))
        wall += time.perf_counter() - start
        if folder is not None:
            folder.append(i, wall_seconds=wall, **dict(zip(names, parts[-1])))
    return dict(genomes=genomes, **{n: np.concatenate(p) for n, p in zip(names, zip(*parts))})


def chaotic_share(result: dict, scene) -> dict:
    """The share of valid materials whose replicas flag each case chaotic, `{"w": {case: share}}`."""
    chaotic = result["chaotic"][result["valid"]]
    if not len(chaotic):
        return None  # no valid material
    names = measurement.case_names(chaotic.shape[-1])
    return {f"{w:g}": {c: float(chaotic[:, f, i].mean()) for i, c in enumerate(names)}
            for f, w in enumerate(scene.frequencies)}


def statistics(values: np.ndarray, valid: np.ndarray) -> dict:
    """Min, max, mean with its standard error over the materials, median, and where the extremes are;
    all None (null) where no material is valid."""
    v = values[valid]
    if not len(v):
        return dict.fromkeys(("min", "max", "mean", "mean_sem", "median", "argmin", "argmax"))
    return {"min": float(v.min()), "max": float(v.max()), "mean": float(v.mean()),
            "mean_sem": float(v.std(ddof=1) / np.sqrt(len(v))) if len(v) > 1 else None,
            "median": float(np.median(v)),
            "argmin": int(np.flatnonzero(valid)[np.argmin(v)]), "argmax": int(np.flatnonzero(valid)[np.argmax(v)])}


def run(out: pathlib.Path, config: dict) -> dict:
    """Run the random search of `config` (`default_config`) in folder `out`; returns the summary. A
    finished folder of the same settings is read back, not run again."""
    from jaxgran import plot

    with run_folder.hold(out, config) as folder:
        if (out / "summary.json").exists():
            return run_folder.read_json(out / "summary.json")
        scene = jaxgran.preset(config["preset"], dtype=config["dtype"])
        goal = Objective.paper(scene)
        names = goal.names(scene)  # andness, xorness
        result = sample(config["samples"], config["seed"], scene, config["chunk"], config["replicas"], folder)
        start, sampled = time.perf_counter(), float(folder.log()[-1]["wall_seconds"])  # every session's chunks
        folder.write("samples.npz", lambda file: np.savez(file, **result))
        valid = result["valid"]
        summary = {key: statistics(result[key], valid) for key in KEYS}
        f = np.where(valid[:, None], np.stack([result["andness"], result["xorness"]], -1), -np.inf)
        on_front = nsga2.first_front(f)
        marked = {f"{kind}_{key}": summary[key][f"arg{kind}"] for key in KEYS for kind in ("min", "max")
                  if valid.any()}
        chosen = sorted(set(on_front.tolist()) | set(marked.values()))
        seed = config["seed"] + confirm.SEED_OFFSET
        records = dict(zip(chosen, confirm.confirm(result["genomes"][chosen], scene, goal, config["confirm"], seed,
                                                   config["confirm_adaptive"])))
        w1 = scene.replace(frequencies=scene.frequencies[:1] * 2)  # the authors' XOR-ness, at w1
        for r in sorted({c["replicas"] for c in records.values()}):  # on each record's own replicas
            same = [i for i in chosen if records[i]["replicas"] == r]
            for i, c in zip(same, confirm.confirm(result["genomes"][same], w1, goal, r, seed)):
                records[i]["xorness_w1"], records[i]["xorness_w1_sem"] = c[names[1]], c[f"{names[1]}_sem"]
        point = lambda i: {"sample": int(i), "genome": "".join(map(str, result["genomes"][i])),
                           **{k: float(result[k][i]) for k in KEYS}, "confirmed": records[i]}
        front = [point(i) for i in on_front]
        run_folder.write_json(out / "front.json", front)
        confirmed = confirm.hypervolumes([p["confirmed"] for p in front], np.zeros(len(front)), 1, names)[0]
        summary.update(
            samples=config["samples"], invalid=int((~valid).sum()), preset=config["preset"], dtype=scene.dtype,
            seed=config["seed"], replicas=config["replicas"], objectives=names,
            wall_seconds=sampled + time.perf_counter() - start,
            chaotic_share=chaotic_share(result, scene) if config["replicas"] > 1 else None,
            marked={name: point(i) for name, i in marked.items()},
            front_hypervolume=hypervolume(f[on_front]), confirmed_front_hypervolume=confirmed,
            confirmation={"replicas": config["confirm"], "seed": seed, "materials": len(chosen),
                          "replica_runs": 2 * sum(c["replicas"] for c in records.values())},  # both scenes
            paper=PAPER)
        folder.write("histograms.png", lambda file: plot.histograms(result, file))
        run_folder.write_json(out / "summary.json", summary)  # last: a folder with its summary is finished
        return summary
