"""The hypervolume indicator of a set of maximised objectives, the score every search is compared by."""

from __future__ import annotations

import numpy as np


def hypervolume(f: np.ndarray, reference=0.0) -> float:
    """Exact hypervolume (maximised) of the points `f [n, M]` above `reference` (scalar or `[M]`).

    Points with a non-finite objective (invalid individuals carry `-inf`) or not above the reference in
    every objective count for nothing. Slices along the last objective (HSO): the volume between
    consecutive values of that objective is the `(M-1)`-dimensional hypervolume of the points at or
    above it. Exact for any `M`; the cost grows as `n^(M-1)`, fine for populations of a few hundred
    and `M <= 4`.
    """
    f = np.asarray(f, float)
    ref = np.broadcast_to(np.asarray(reference, float), f.shape[-1:])
    f = f[np.all(np.isfinite(f), axis=1) & np.all(f > ref, axis=1)]
    if len(f) == 0:
        return 0.0
    if f.shape[1] == 1:
        return float(f.max() - ref[0])
    f = f[np.argsort(-f[:, -1], kind="stable")]  # by last objective, descending
    levels = np.append(f[1:, -1], ref[-1])
    return float(sum(hypervolume(f[: i + 1, :-1], ref[:-1]) * (f[i, -1] - levels[i])
                     for i in range(len(f)) if f[i, -1] > levels[i]))
