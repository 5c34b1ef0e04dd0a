"""An independent numba implementation of jaxgran's physical preset: the baseline that
`benchmarks/bench_evaluate.py` times jaxgran against, and the cross-check of `tests/test_numba_reference.py`.

Written the way a careful research code would be: float64 throughout, plain loops over structure-of-arrays
positions (`x[N]`, `y[N]`), no allocation inside a time step, every trigonometric value tabulated once per
scene, one square root and one division per touching pair, `prange` over materials (`parallel=True`,
`fastmath=False`; `error_model="numpy"`, so that a division is a division and not a zero test and a
branch). It reads the constants of a `jaxgran.Scene` but uses none of jaxgran's code. Per material (a genome
of N bits, 1 = stiff):

1. Stiffness. A pair's stiffness is looked up from the 2x2 table (soft-soft `k_soft`, stiff-stiff `k_stiff`,
   mixed `k_mix`); each wall acts on a disk with the disk's own stiffness.
2. FIRE from the ideal lattice with the authors' parameters: velocity-Verlet half steps, the mixing
   `v <- (1-alpha) v + alpha |v| F/|F|`, and on `P = v.F <= 0` after `n_delay` steps the restart that
   shrinks `dt` (not below `dt_min`), resets `alpha` and backs the positions up by `v dt/2`; converged when
   the L1 norm of the forces is below `Scene.fire_tol`. Forces over the candidate pairs only (the lattice
   bonds); at the end each disk's largest move from the lattice, `m_i`, proves that no other pair came
   into contact: a pair at lattice distance `d_ij` stayed apart if `d_ij - m_i - m_j > D` (triangle
   inequality). A material the proof does not cover is relaxed again over all pairs.
3. The spectrum: the Hessian of the total energy at the relaxed state, written out (a touching pair at
   distance `r` gives the block `U'' rr^T + (U'/r)(1 - rr^T)`; a touching wall adds `k_i/(D/2)^2` to the
   disk's yy term) over the mass; after the `prange`, numpy's batched `eigvalsh` (LAPACK) gives the
   eigenfrequencies `sqrt(|eig|)`, sorted; the band gap is the largest gap between consecutive frequencies
   above `Scene.spectrum_cutoff`.
4. The driven runs: for each drive frequency `w` and case 01, 10, 11 (each input disk driven, or clamped
   at rest), velocity Verlet with lagged linear drag from rest at the relaxed state:
   `x += v dt + a dt^2/2`; inputs set to `x0 + A sin(w n dt)`, `y0`; forces; `a' = (F - B v)/m`;
   `v += (a + a') dt/2`. From step `record_start` on, the output disk's x displacement is accumulated into
   the two DFT bins around `w` (phases `2 pi ((k m) mod W)/W`, tabulated).
   Contacts: forces over the candidate pairs only, guarded. Each disk's largest displacement relative to
   the mean displacement of all disks (no distance depends on the mean) is tracked since the last proof;
   every `guard_interval` steps (and at the last step) `|r_ij(ref)| - m_i - m_j > D (1 + 1e-9)` proves that
   no pair outside the table touched in that segment. When a proof fails, the run resumes over all pairs
   from the state saved at the last proven step. That is the all-pairs run bit for bit: up to that step no
   other pair touched, so all-pairs forces would only have skipped more pairs, and the pairs are visited
   in the same order in both lists.
5. Gains: `|DFT|/W` at the two bins, linearly interpolated at `w`, over the same interpolated spectrum of
   the prescribed input signal `A sin(w n dt)` times the number of driven inputs; AND-ness
   `G11 / ((G10 + G01)/2)` at the first frequency, XOR-ness `((G10 + G01)/2) / G11` at the last.

Only the physical contact model (no contact ever missed) in float64 is implemented.

    import numba_reference                      # with benchmarks/ on sys.path
    out = numba_reference.evaluate(genomes, jaxgran.physical(), threads=2)
"""

from __future__ import annotations

import math
from collections import namedtuple
from typing import NamedTuple

import numba
import numpy as np
from numba import njit, prange

CASES = ("01", "10", "11")  # input bits (a, b): a drives Scene.input_disks[0], b the other

# Scalar constants of one scene, passed to the compiled kernels as one (heterogeneous) named tuple.
Constants = namedtuple("Constants", [
    "lx", "inv_lx", "ly", "diameter", "dt", "drag", "mass", "steps", "record_start", "guard_interval",
    "input0", "input1", "output", "k_soft", "k_stiff", "k_mix",
    "fire_dt0", "fire_dt_max", "fire_dt_min", "fire_n_delay", "fire_f_inc", "fire_f_dec",
    "fire_alpha_start", "fire_f_alpha", "fire_tol", "fire_max_uphill", "fire_max_steps", "spectrum_cutoff",
])


class NumbaEvaluation(NamedTuple):
    """Results for `G` genomes and `F` frequencies (numpy arrays).

    gains `[G, F, 3]` (cases `CASES`: 01, 10, 11); andness, xorness `[G]`; positions `[G, N, 2]` (FIRE state);
    converged, fire_steps, fire_unproven (FIRE re-run over all pairs) `[G]`; fallback `[G, F, 3]` (a run
    that resumed with all pairs); finite `[G]`; eigenfrequencies `[G, 2N]`; band gap start, end, width `[G]`.
    """

    gains: np.ndarray
    andness: np.ndarray
    xorness: np.ndarray
    positions: np.ndarray
    converged: np.ndarray
    fire_steps: np.ndarray
    fire_unproven: np.ndarray
    fallback: np.ndarray
    finite: np.ndarray
    eigenfrequencies: np.ndarray
    band_gap_start: np.ndarray
    band_gap_end: np.ndarray
    band_gap_width: np.ndarray


# ---- geometry (plain numpy, once per scene) ---------------------------------------------------------
def lattice(scene) -> np.ndarray:
    """Ideal hexagonal lattice `[N, 2]`: disk `row*cols + col`, odd rows shifted by `d0/2`."""
    rows, cols = np.divmod(np.arange(scene.rows * scene.cols), scene.cols)
    x = cols * scene.d0 + (rows % 2) * (scene.d0 / 2)
    y = rows * (math.sqrt(3) / 2 * scene.d0) + scene.d0 / 2
    return np.stack([x, y], axis=1)


def pair_lists(scene) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`(table, others, everyone)`, each int `[P, 2]` with `i < j`, in lexicographic order: the candidate
    pairs whose forces are computed (lattice sites at most `candidate_shells` neighbour shells apart,
    minimum image in x; every pair if `candidate_shells` is None), the pairs the table leaves out, and
    all pairs."""
    n = scene.rows * scene.cols
    i, j = np.triu_indices(n, 1)
    everyone = np.stack([i, j], axis=1)
    if scene.candidate_shells is None:
        return everyone, everyone[:0], everyone
    r = lattice(scene)
    lx = scene.cols * scene.d0
    dx = r[i, 0] - r[j, 0]
    dx -= np.round(dx / lx) * lx
    dist = np.round(np.hypot(dx, r[i, 1] - r[j, 1]) / scene.d0, 6)
    shells = np.unique(dist)
    near = dist <= shells[min(scene.candidate_shells, len(shells)) - 1]
    return everyone[near], everyone[~near], everyone


def constants(scene) -> Constants:
    """The scalars the kernels read, from a physical float64 `Scene` (derived ones included)."""
    if scene.contact_model != "physical" or scene.dtype != "float64":
        raise ValueError("numba_reference implements the physical contact model in float64 only, got "
                         f"{scene.contact_model!r}, {scene.dtype!r}")
    dt0 = scene.fire_dt_initial
    return Constants(
        float(scene.box[0]), 1.0 / float(scene.box[0]), float(scene.box[1]), float(scene.diameter),
        float(scene.time_step), float(scene.drag), float(scene.mass), int(scene.steps), int(scene.record_start),
        int(scene.guard_interval),
        int(scene.input_disks[0]), int(scene.input_disks[1]), int(scene.output_disk),
        float(scene.k_soft), float(scene.k_stiff), float(scene.k_mix),
        float(dt0), float(dt0 * scene.fire_dt_max_ratio), float(dt0 * scene.fire_dt_min_ratio),
        int(scene.fire_n_delay), float(scene.fire_f_inc), float(scene.fire_f_dec), float(scene.fire_alpha_start),
        float(scene.fire_f_alpha), float(scene.fire_tol), int(scene.fire_max_uphill), int(scene.fire_max_steps),
        float(scene.spectrum_cutoff))


def tables(scene):
    """Per frequency: the drive `sin(w n dt)` for every step `[F, steps]`; the DFT bins `bin0 [F]`
    (`w` lies `fraction [F]` of the way from `bin0` to `bin0 + 1`); `cos` and `-sin` of the bins'
    phases `2 pi ((k m) mod W)/W` over the window `[F, 2, W]`; and the interpolated magnitude of the
    input signal `A sin(w n dt)` `[F]`."""
    w = np.asarray(scene.frequencies, float)
    window, dt = scene.steps - scene.record_start, scene.time_step
    n = np.arange(scene.steps)
    drive = np.sin(w[:, None] * n[None, :].astype(float) * dt)
    f = w * window * dt / (2 * math.pi)
    bin0 = np.floor(f).astype(np.int64)
    fraction = f - bin0
    m = np.arange(window)
    k = np.stack([bin0, bin0 + 1], axis=1)  # [F, 2]
    phase = (2 * math.pi / window) * ((k[:, :, None] * m) % window).astype(float)
    cos, nsin = np.cos(phase), -np.sin(phase)
    signal = scene.amplitude * drive[:, scene.record_start:]  # [F, W]
    magnitude = np.hypot(np.einsum("fkm,fm->fk", cos, signal), np.einsum("fkm,fm->fk", nsin, signal)) / window
    in_mag = magnitude[:, 0] + (magnitude[:, 1] - magnitude[:, 0]) * fraction
    return drive, bin0, fraction, cos, nsin, in_mag


# ---- compiled kernels ------------------------------------------------------------------------------
@njit(cache=True, error_model="numpy")
def _forces(x, y, pi, pj, kp, kw, c, fx, fy):
    """Forces `(fx, fy)` on every disk from the pairs `(pi, pj)` of stiffness `kp` and from the walls.

    A pair at distance `r < D` pushes with `k (1 - r/D)/D = k (1/(D r) - 1/D^2)` along its separation:
    one square root and one division per touching pair.
    """
    n = x.shape[0]
    inv_d = 1.0 / c.diameter
    inv_d2 = inv_d * inv_d
    d2_max = c.diameter * c.diameter
    for d in range(n):
        fx[d] = 0.0
        fy[d] = 0.0
    for p in range(pi.shape[0]):
        i, j = pi[p], pj[p]
        dx = x[i] - x[j]
        dx -= np.rint(dx * c.inv_lx) * c.lx
        dy = y[i] - y[j]
        r2 = dx * dx + dy * dy
        if r2 < d2_max:
            m = kp[p] * (inv_d / math.sqrt(r2) - inv_d2)
            fx[i] += m * dx
            fy[i] += m * dy
            fx[j] -= m * dx
            fy[j] -= m * dy
    for d in range(n):
        bottom = 1.0 - 2.0 * y[d] * inv_d
        top = 1.0 - 2.0 * (c.ly - y[d]) * inv_d
        fy[d] += 2.0 * kw[d] * inv_d * (max(bottom, 0.0) - max(top, 0.0))


@njit(cache=True, error_model="numpy")
def _apart(rx, ry, move2, oi, oj, c):
    """True if no pair `(oi, oj)` can have touched: reference positions `(rx, ry)`, each disk's largest
    squared move since then `move2`; `|r_ij| > D (1 + 1e-9) + m_i + m_j` (compared squared)."""
    n = rx.shape[0]
    move = np.empty(n)
    for d in range(n):
        move[d] = math.sqrt(move2[d])
    contact = c.diameter * (1.0 + 1e-9)
    for q in range(oi.shape[0]):
        i, j = oi[q], oj[q]
        dx = rx[i] - rx[j]
        dx -= np.rint(dx * c.inv_lx) * c.lx
        dy = ry[i] - ry[j]
        reach = contact + move[i] + move[j]
        if dx * dx + dy * dy <= reach * reach:
            return False
    return True


@njit(cache=True, error_model="numpy")
def _stiffness(bits, pairs, c):
    """Per-pair stiffness `[P]` of a genome from the 2x2 table; `pairs [2, P]`."""
    kp = np.empty(pairs.shape[1])
    for p in range(pairs.shape[1]):
        a, b = bits[pairs[0, p]], bits[pairs[1, p]]
        kp[p] = c.k_stiff if a and b else (c.k_soft if not a and not b else c.k_mix)
    return kp


@njit(cache=True, error_model="numpy")
def _fire(x, y, r0x, r0y, pi, pj, kp, kw, c):
    """FIRE from `(r0x, r0y)`, in place on `(x, y)`. Returns (converged, steps, residual, each disk's
    largest squared move from the start)."""
    n = x.shape[0]
    vx, vy, fx, fy, move2 = np.zeros(n), np.zeros(n), np.empty(n), np.empty(n), np.zeros(n)
    x[:] = r0x
    y[:] = r0y
    _forces(x, y, pi, pj, kp, kw, c, fx, fy)
    residual = 0.0
    for d in range(n):
        residual += abs(fx[d]) + abs(fy[d])
    dt, alpha = c.fire_dt0, c.fire_alpha_start
    positive_run, uphill_run, step = 0, 0, 0
    while residual >= c.fire_tol and uphill_run < c.fire_max_uphill and step < c.fire_max_steps:
        power = 0.0
        for d in range(n):
            power += vx[d] * fx[d] + vy[d] * fy[d]
        downhill = power > 0.0
        if downhill:
            positive_run += 1
            uphill_run = 0
        else:
            positive_run = 0
            uphill_run += 1
        if downhill and positive_run > c.fire_n_delay:
            dt = min(dt * c.fire_f_inc, c.fire_dt_max)
            alpha *= c.fire_f_alpha
        elif not downhill and step >= c.fire_n_delay:
            if dt * c.fire_f_dec >= c.fire_dt_min:
                dt *= c.fire_f_dec
            alpha = c.fire_alpha_start
            for d in range(n):
                x[d] -= vx[d] * dt / 2
                y[d] -= vy[d] * dt / 2
                vx[d] = 0.0
                vy[d] = 0.0
        v2, f2 = 0.0, 0.0
        for d in range(n):
            vx[d] += fx[d] * dt / 2
            vy[d] += fy[d] * dt / 2
            v2 += vx[d] * vx[d] + vy[d] * vy[d]
            f2 += fx[d] * fx[d] + fy[d] * fy[d]
        mix = alpha * (math.sqrt(v2) / math.sqrt(f2)) if f2 > 0.0 else 0.0
        for d in range(n):
            vx[d] = (1 - alpha) * vx[d] + mix * fx[d]
            vy[d] = (1 - alpha) * vy[d] + mix * fy[d]
            x[d] += vx[d] * dt
            y[d] += vy[d] * dt
        _forces(x, y, pi, pj, kp, kw, c, fx, fy)
        residual = 0.0
        for d in range(n):
            residual += abs(fx[d]) + abs(fy[d])
        if residual >= c.fire_tol:
            for d in range(n):
                vx[d] += fx[d] * dt / 2
                vy[d] += fy[d] * dt / 2
        for d in range(n):
            ux, uy = x[d] - r0x[d], y[d] - r0y[d]
            move2[d] = max(move2[d], ux * ux + uy * uy)
        step += 1
    return residual < c.fire_tol, step, residual, move2


@njit(cache=True, error_model="numpy")
def _hessian(x, y, everyone, kp_all, kw, c, h):
    """The Hessian of the total energy over the mass at `(x, y)` into `h [2N, 2N]` (coordinate `2d + axis`);
    every pair `everyone [2, P]`, of stiffness `kp_all`."""
    n = x.shape[0]
    h[:] = 0.0
    dd = c.diameter
    for p in range(everyone.shape[1]):
        i, j = everyone[0, p], everyone[1, p]
        dx = x[i] - x[j]
        dx -= np.rint(dx * c.inv_lx) * c.lx
        dy = y[i] - y[j]
        r = math.sqrt(dx * dx + dy * dy)
        if r < dd:
            stiff = kp_all[p] / (dd * dd)  # U''
            tension = -kp_all[p] * (1.0 - r / dd) / (dd * r)  # U'/r
            ex, ey = dx / r, dy / r
            bxx = stiff * ex * ex + tension * (1.0 - ex * ex)
            byy = stiff * ey * ey + tension * (1.0 - ey * ey)
            bxy = (stiff - tension) * ex * ey
            for a, b, s in ((i, i, 1.0), (j, j, 1.0), (i, j, -1.0), (j, i, -1.0)):
                h[2 * a, 2 * b] += s * bxx
                h[2 * a + 1, 2 * b + 1] += s * byy
                h[2 * a, 2 * b + 1] += s * bxy
                h[2 * a + 1, 2 * b] += s * bxy
    half = dd / 2
    for d in range(n):
        if y[d] < half:
            h[2 * d + 1, 2 * d + 1] += kw[d] / (half * half)
        if c.ly - y[d] < half:
            h[2 * d + 1, 2 * d + 1] += kw[d] / (half * half)
    h /= c.mass


@njit(cache=True, error_model="numpy")
def _drive(r0x, r0y, pi, pj, kp, oi, oj, ai, aj, kp_all, kw, amp0, amp1, drive, cos, nsin, c, bins):
    """One driven run from rest at `(r0x, r0y)`; the two DFT bins of the output's x go to
    `bins [2, 2]` (re, im). Forces over the table `(pi, pj)`, guarded against the pairs `(oi, oj)`;
    on a failed proof the run resumes from the last proven state over all pairs `(ai, aj)`.
    Returns (resumed over all pairs, finite)."""
    n = r0x.shape[0]
    dt, half_dt2, half_dt = c.dt, c.dt * c.dt / 2, c.dt / 2
    i0, i1, out, start = c.input0, c.input1, c.output, c.record_start
    x, y = r0x.copy(), r0y.copy()
    vx, vy, ax, ay = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
    fx, fy = np.empty(n), np.empty(n)
    refx, refy, move2 = r0x.copy(), r0y.copy(), np.zeros(n)
    # state at the end of the last proven segment, and the step that follows it
    sx, sy, svx, svy, sax, say = x.copy(), y.copy(), vx.copy(), vy.copy(), ax.copy(), ay.copy()
    saved_step, saved_acc = 0, np.zeros(4)
    acc = np.zeros(4)  # re0, im0, re1, im1
    guarded = oi.shape[0] > 0
    resumed = False
    x_out0 = r0x[out]
    step = 0
    while step < c.steps:
        for d in range(n):
            x[d] += vx[d] * dt + ax[d] * half_dt2
            y[d] += vy[d] * dt + ay[d] * half_dt2
        s = drive[step]
        x[i0], y[i0] = r0x[i0] + amp0 * s, r0y[i0]
        x[i1], y[i1] = r0x[i1] + amp1 * s, r0y[i1]
        if guarded and not resumed:
            mx, my = 0.0, 0.0
            for d in range(n):
                mx += x[d] - refx[d]
                my += y[d] - refy[d]
            mx /= n
            my /= n
            for d in range(n):
                ux, uy = x[d] - refx[d] - mx, y[d] - refy[d] - my
                move2[d] = max(move2[d], ux * ux + uy * uy)
            if (step + 1) % c.guard_interval == 0 or step + 1 == c.steps:
                if not _apart(refx, refy, move2, oi, oj, c):
                    resumed = True
                    x[:], y[:], vx[:], vy[:], ax[:], ay[:] = sx, sy, svx, svy, sax, say
                    acc[:] = saved_acc
                    step = saved_step
                    continue
                refx[:], refy[:] = x, y
                move2[:] = 0.0
        if resumed:
            _forces(x, y, ai, aj, kp_all, kw, c, fx, fy)
        else:
            _forces(x, y, pi, pj, kp, kw, c, fx, fy)
        for d in range(n):
            anx = (fx[d] - c.drag * vx[d]) / c.mass
            ayn = (fy[d] - c.drag * vy[d]) / c.mass
            vx[d] += (ax[d] + anx) * half_dt
            vy[d] += (ay[d] + ayn) * half_dt
            ax[d], ay[d] = anx, ayn
        if step >= start:
            m = step - start
            u = x[out] - x_out0
            acc[0] += u * cos[0, m]
            acc[1] += u * nsin[0, m]
            acc[2] += u * cos[1, m]
            acc[3] += u * nsin[1, m]
        step += 1
        if guarded and not resumed and step % c.guard_interval == 0:
            sx[:], sy[:], svx[:], svy[:], sax[:], say[:] = x, y, vx, vy, ax, ay
            saved_acc[:] = acc
            saved_step = step
    bins[0, 0], bins[0, 1], bins[1, 0], bins[1, 1] = acc[0], acc[1], acc[2], acc[3]
    finite = np.isfinite(acc).all()
    for d in range(n):
        finite = finite and np.isfinite(x[d]) and np.isfinite(y[d]) and np.isfinite(vx[d]) and np.isfinite(vy[d])
    return resumed, finite


@njit(cache=True, error_model="numpy")
def _material(b, r0x, r0y, table, others, everyone, c, amplitudes, drive, cos, nsin, spectrum,
              position, fire_out, bins, flags, hessian):
    """One material of bits `b [N]` (pair lists `[2, P]`): FIRE (over all pairs if the lattice-bond run
    is not proven), the Hessian, and the driven runs of every frequency and case; writes one row of each
    output of `_population`."""
    n = b.shape[0]
    (pi, pj), (oi, oj), (ai, aj) = table, others, everyone
    kw = np.empty(n)
    for d in range(n):
        kw[d] = c.k_stiff if b[d] else c.k_soft
    kp, kp_all = _stiffness(b, table, c), _stiffness(b, everyone, c)
    x, y = np.empty(n), np.empty(n)
    converged, steps, residual, move2 = _fire(x, y, r0x, r0y, pi, pj, kp, kw, c)
    unproven = oi.shape[0] > 0 and not _apart(r0x, r0y, move2, oi, oj, c)
    if unproven:
        converged, steps, residual, move2 = _fire(x, y, r0x, r0y, ai, aj, kp_all, kw, c)
    fire_out[0], fire_out[1], fire_out[2], fire_out[3] = converged, steps, residual, unproven
    position[:, 0], position[:, 1] = x, y
    if spectrum:
        _hessian(x, y, everyone, kp_all, kw, c, hessian)
    for f in range(drive.shape[0]):
        for case in range(amplitudes.shape[0]):
            resumed, finite = _drive(x, y, pi, pj, kp, oi, oj, ai, aj, kp_all, kw, amplitudes[case, 0],
                                     amplitudes[case, 1], drive[f], cos[f], nsin[f], c, bins[f, case])
            flags[f, case, 0], flags[f, case, 1] = resumed, finite


@njit(parallel=True, fastmath=False, cache=True, error_model="numpy")
def _population(bits, r0, table, others, everyone, c, amplitudes, drive, cos, nsin, spectrum,
                positions, fire_out, bins, flags, hessians):
    """Every material of `bits [G, N]`, `prange` over materials. Writes FIRE positions `[G, N, 2]`,
    `fire_out [G, 4]` (converged, steps, residual, unproven), `bins [G, F, 3, 2, 2]`,
    `flags [G, F, 3, 2]` (resumed over all pairs, finite) and, if `spectrum`, Hessians `[G, 2N, 2N]`."""
    r0x, r0y = r0[:, 0].copy(), r0[:, 1].copy()
    for g in prange(bits.shape[0]):
        _material(bits[g], r0x, r0y, table, others, everyone, c, amplitudes, drive, cos, nsin, spectrum,
                  positions[g], fire_out[g], bins[g], flags[g], hessians[g])


# ---- driver ----------------------------------------------------------------------------------------
def band_gap(freqs: np.ndarray, cutoff: float):
    """Largest gap between consecutive sorted frequencies `[G, M]` above `cutoff`: (start, end, width)."""
    valid = freqs > cutoff
    gaps = np.where(valid[:, :-1] & valid[:, 1:], np.diff(freqs, axis=1), -np.inf)
    k = np.argmax(gaps, axis=1)
    rows = np.arange(len(freqs))
    return freqs[rows, k], freqs[rows, k + 1], gaps[rows, k]


def evaluate(genomes, scene, threads: int | None = None, spectrum: bool = True) -> NumbaEvaluation:
    """Relax, drive and measure genomes `[G, N]` (bits, 1 = stiff) in `scene` (a physical float64
    `jaxgran.Scene`); `threads`: numba threads (default numba's); `spectrum=False` skips the Hessian."""
    bits = np.atleast_2d(np.asarray(genomes)).astype(np.int8)
    c = constants(scene)
    n, n_freq = bits.shape[1], len(scene.frequencies)
    if n != scene.rows * scene.cols:
        raise ValueError(f"genomes must have {scene.rows * scene.cols} bits, got {n}")
    table, others, everyone = (np.ascontiguousarray(p.T) for p in pair_lists(scene))  # [2, P] each
    drive, _, fraction, cos, nsin, in_mag = tables(scene)
    amplitudes = np.array([[scene.amplitude * int(bit) for bit in case] for case in CASES])
    g = len(bits)
    positions, fire_out = np.empty((g, n, 2)), np.empty((g, 4))
    bins, flags = np.empty((g, n_freq, len(CASES), 2, 2)), np.empty((g, n_freq, len(CASES), 2), np.bool_)
    hessians = np.zeros((g, 2 * n, 2 * n) if spectrum else (g, 0, 0))
    if threads is not None:
        numba.set_num_threads(threads)
    with numba.parallel_chunksize(1):  # hand out one material at a time: fallbacks make their costs uneven
        _population(bits, lattice(scene), table, others, everyone, c, amplitudes, drive, cos, nsin, spectrum,
                    positions, fire_out, bins, flags, hessians)
    window = scene.steps - scene.record_start
    magnitude = np.hypot(bins[..., 0], bins[..., 1]) / window  # [G, F, 3, 2]
    out_mag = magnitude[..., 0] + (magnitude[..., 1] - magnitude[..., 0]) * fraction[None, :, None]
    driven = (amplitudes != 0).sum(axis=1)
    gains = out_mag / (in_mag[None, :, None] * driven[None, None, :])
    g01, g10, g11 = (CASES.index(case) for case in ("01", "10", "11"))
    andness = gains[:, 0, g11] / ((gains[:, 0, g10] + gains[:, 0, g01]) / 2)
    xorness = ((gains[:, -1, g10] + gains[:, -1, g01]) / 2) / gains[:, -1, g11]
    freqs = np.sort(np.sqrt(np.abs(np.linalg.eigvalsh(hessians))), axis=-1) if spectrum else np.full((g, 2 * n), np.nan)
    start, end, width = band_gap(freqs, scene.spectrum_cutoff) if spectrum else (np.full(g, np.nan),) * 3
    return NumbaEvaluation(gains, andness, xorness, positions, fire_out[:, 0] > 0, fire_out[:, 1].astype(int),
                           fire_out[:, 3] > 0, flags[..., 0], flags[..., 1].all(axis=(1, 2)), freqs, start, end, width)
