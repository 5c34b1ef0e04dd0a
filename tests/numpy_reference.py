"""An independent plain NumPy transcription of the driven run (docs/protocol.md section 4), all pairs.

Used by the tests as a reference and by `benchmarks/bench_evaluate.py` as the baseline. It shares no
code with `jaxgran.physics`: forces are written out from the contact law `U = 0.5*k*(1 - r/D)^2`
(walls: a disk against its mirror image), and the gecco2022 Verlet list from its description in
docs/protocol.md ("The two contact models").
"""

import numpy as np


def _separations(x, scene):
    """`(dx, dy, r)` `[N, N]` from disk j to disk i, minimum image in x (`r` is 1 on the diagonal)."""
    n, lx = len(x), scene.box[0]
    dx = x[:, None, 0] - x[None, :, 0]
    dx -= np.round(dx / lx) * lx
    dy = x[:, None, 1] - x[None, :, 1]
    return dx, dy, np.hypot(dx, dy) + np.eye(n)


def numpy_forces(x, genome, scene, listed=None):
    """Forces `[N, 2]` on disks at `x [N, 2]` of a binary `genome`, from every overlapping pair (or the
    pairs where `listed [N, N]`) and the walls: `-grad U`, `U = 0.5*k*(1 - r/D)^2` per contact."""
    n, ly, d = scene.n_disks, scene.box[1], scene.diameter
    genome = np.asarray(genome)
    ks = np.where(genome == 1, scene.k_stiff, scene.k_soft)
    kij = np.where(genome[:, None] == genome[None, :], ks[:, None], scene.k_mix)
    listed = ~np.eye(n, dtype=bool) if listed is None else listed
    dx, dy, r = _separations(x, scene)
    f = np.where((r < d) & listed, kij * (1 - r / d) / d / r, 0.0)
    out = np.stack([(f * dx).sum(1), (f * dy).sum(1)], 1)
    y = x[:, 1]
    out[:, 1] += np.where(y < d / 2, ks * (1 - y / (d / 2)) / (d / 2), 0.0)
    out[:, 1] -= np.where(ly - y < d / 2, ks * (1 - (ly - y) / (d / 2)) / (d / 2), 0.0)
    return out


def numpy_residual(positions, genomes, scene):
    """FIRE's convergence measure computed independently: the L1 norm of all force components over all
    pairs, per material, `[G]` from `positions [G, N, 2]` and binary `genomes [G, N]` (NaN if not finite)."""
    return np.array([np.abs(numpy_forces(np.asarray(r, np.float64), g, scene)).sum()
                     for r, g in zip(positions, genomes)])


def numpy_driven_run(r0, genome, scene, w, amplitudes, steps, verlet_list=False, mass=None):
    """The output disk's x at every step of one driven run from `r0 [N, 2]`, `amplitudes [2]` at `w`,
    of a stiffness `genome`, disks of `mass [N]` (default `scene.mass`), each tethered to `r0` as the
    EvoApplications 2022 mass model's `Force_FixedPos_YFixed_calc` does: `-tether*u/R^2`, `R = D/2`.

    `verlet_list=False`: every overlapping pair feels its force (the physical model). `True`: the
    authors' list (gecco2022): only pairs closer than `verlet_cutoff*D` at the last build feel forces;
    the list is built at `r0` and rebuilt at a step where some disk has moved at least
    `verlet_skin*D` since the last build (checked after the inputs are placed, before the forces).
    Returns the record `[steps]`, and with `verlet_list` also the number of rebuilds.
    """
    d, dt = scene.diameter, scene.time_step
    off_diagonal = ~np.eye(scene.n_disks, dtype=bool)
    force = lambda x, listed: numpy_forces(x, genome, scene, listed)
    build = lambda x: (_separations(x, scene)[2] < scene.verlet_cutoff * d) & off_diagonal

    x, v, a_old = r0.copy(), np.zeros_like(r0), np.zeros_like(r0)
    listed, reference, rebuilds = (build(r0) if verlet_list else off_diagonal), r0.copy(), 0
    inputs = list(scene.input_disks)
    record = []
    for step in range(steps):
        x = x + v * dt + a_old * dt**2 / 2
        x[inputs, 0] = r0[inputs, 0] + amplitudes * np.sin(w * step * dt)
        x[inputs, 1] = r0[inputs, 1]
        if verlet_list and np.hypot(*(x - reference).T).max() >= scene.verlet_skin * d:
            listed, reference, rebuilds = build(x), x.copy(), rebuilds + 1
        tether = scene.tether * (x - r0) / (d / 2) ** 2
        a = (force(x, listed) - tether - scene.drag * v) / (scene.mass if mass is None else np.asarray(mass)[:, None])
        v = v + (a_old + a) * dt / 2
        a_old = a
        record.append(x[scene.output_disk, 0])
    return (np.array(record), rebuilds) if verlet_list else np.array(record)
