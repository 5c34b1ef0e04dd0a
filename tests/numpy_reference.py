"""An independent plain NumPy transcription of the driven run (SPEC.md section 4), all pairs.

Used by the tests as a reference and by `benchmarks/bench_evaluate.py` as the baseline.
"""

import numpy as np


def numpy_driven_run(r0, genome, scene, w, amplitudes, steps):
    """An independent all-pairs NumPy transcription of SPEC.md section 4 (the output's x per step)."""
    n, lx, ly, d, dt = 30, scene.box[0], scene.box[1], scene.diameter, scene.time_step
    ks = np.where(genome == 1, scene.k_stiff, scene.k_soft)
    kij = np.where(genome[:, None] == genome[None, :], ks[:, None], 10 / 11)

    def force(x):
        dx = x[:, None, 0] - x[None, :, 0]
        dx -= np.round(dx / lx) * lx
        dy = x[:, None, 1] - x[None, :, 1]
        r = np.hypot(dx, dy) + np.eye(n)
        f = np.where((r < d) & ~np.eye(n, dtype=bool), kij * (1 - r / d) / d / r, 0.0)
        out = np.stack([(f * dx).sum(1), (f * dy).sum(1)], 1)
        y = x[:, 1]
        out[:, 1] += np.where(y < d / 2, ks * (1 - y / (d / 2)) / (d / 2), 0.0)
        out[:, 1] -= np.where(ly - y < d / 2, ks * (1 - (ly - y) / (d / 2)) / (d / 2), 0.0)
        return out

    x, v, a_old = r0.copy(), np.zeros_like(r0), np.zeros_like(r0)
    inputs = list(scene.input_disks)
    record = []
    for step in range(steps):
        x = x + v * dt + a_old * dt**2 / 2
        x[inputs, 0] = r0[inputs, 0] + amplitudes * np.sin(w * step * dt)
        x[inputs, 1] = r0[inputs, 1]
        a = (force(x) - scene.drag * v) / scene.mass
        v = v + (a_old + a) * dt / 2
        a_old = a
        record.append(x[scene.output_disk, 0])
    return np.array(record)
