"""Random search: uniform random materials, scored in chunks so memory stays bounded."""

from __future__ import annotations

import numpy as np
from tqdm import tqdm

from jaxgran import gates
from jaxgran.evaluation import evaluate


def sample(samples: int, seed: int, scene, chunk: int = 250) -> dict:
    """Score `samples` uniform random genomes: AND-ness at `frequencies[0]`, XOR-ness at
    `frequencies[-1]`, and the authors' variant, XOR-ness at `frequencies[0]`.

    Returns numpy arrays: `genomes [S, N]`, `andness`, `xorness`, `xorness_w1`, `valid` `[S]`.
    """
    genomes = np.random.default_rng(seed).integers(0, 2, (samples, scene.n_disks)).astype(np.int8)
    parts = []
    for start in tqdm(range(0, samples, chunk), desc="random materials", unit="chunk"):
        out = evaluate(genomes[start:start + chunk], scene)
        parts.append((out.andness, out.xorness, np.asarray(gates.xorness(out.gains[:, 0])), out.valid))
    andness, xorness, xorness_w1, valid = (np.concatenate(p) for p in zip(*parts))
    return dict(genomes=genomes, andness=andness, xorness=xorness, xorness_w1=xorness_w1, valid=valid)


def statistics(values: np.ndarray, valid: np.ndarray) -> dict:
    v = values[valid]
    return {"min": float(v.min()), "max": float(v.max()), "mean": float(v.mean()), "median": float(np.median(v)),
            "argmin": int(np.flatnonzero(valid)[np.argmin(v)]), "argmax": int(np.flatnonzero(valid)[np.argmax(v)])}
