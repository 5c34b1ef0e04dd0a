"""Random search: uniform random materials, scored in chunks so memory stays bounded."""

from __future__ import annotations

import numpy as np
from tqdm import tqdm

from jaxgran import measurement
from jaxgran.evaluation import evaluate


def sample(samples: int, seed: int, scene, chunk: int = 250, replicas: int | None = None) -> dict:
    """Score `samples` uniform random genomes from replica means: AND-ness at `frequencies[0]`, XOR-ness
    at `frequencies[-1]`, and the authors' variant, XOR-ness at `frequencies[0]`.

    Returns numpy arrays: `genomes [S, N]`; `andness`, `xorness`, `xorness_w1`, `andness_sem`,
    `xorness_sem`, `valid` `[S]`; `chaotic [S, F, 3]` (per case `measurement.DRIVEN`; all False for one
    replica, which cannot tell).
    """
    genomes = np.random.default_rng(seed).integers(0, 2, (samples, scene.n_disks)).astype(np.int8)
    parts = []
    for start in tqdm(range(0, samples, chunk), desc="random materials", unit="chunk"):
        out = evaluate(genomes[start:start + chunk], scene, replicas=replicas)
        chaotic = np.zeros(out.gains.shape, bool) if out.chaotic is None else out.chaotic
        parts.append((out.andness, out.xorness, np.asarray(measurement.xorness(out.gains[:, 0])), out.andness_sem,
                      out.xorness_sem, out.valid, chaotic))
    names = ("andness", "xorness", "xorness_w1", "andness_sem", "xorness_sem", "valid", "chaotic")
    return dict(genomes=genomes, **{n: np.concatenate(p) for n, p in zip(names, zip(*parts))})


def chaotic_share(result: dict, scene) -> dict:
    """The share of valid materials whose replicas flag each case chaotic, `{"w": {case: share}}`."""
    chaotic = result["chaotic"][result["valid"]]
    return {f"{w:g}": {c: float(chaotic[:, f, i].mean()) for i, c in enumerate(measurement.DRIVEN)}
            for f, w in enumerate(scene.frequencies)}


def statistics(values: np.ndarray, valid: np.ndarray) -> dict:
    v = values[valid]
    return {"min": float(v.min()), "max": float(v.max()), "mean": float(v.mean()), "median": float(np.median(v)),
            "argmin": int(np.flatnonzero(valid)[np.argmin(v)]), "argmax": int(np.flatnonzero(valid)[np.argmax(v)])}
