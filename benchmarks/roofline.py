"""A roofline for the driven step and the FIRE step of the paper's sheet: the work per step, counted, against
this machine's limit for that work, measured, side by side in one process (issue 35, item 1).

    python benchmarks/roofline.py [--genomes 64] [--repeats 3] [--steps 10000] [--fire-steps 500]

The step is the one `evaluate` runs: the physical preset (5x6 = 30 disks), float64, the guarded
lattice-bond pair list (`contacts.candidate_pairs`, 78 pairs; `close_segment` over the 132 unlisted
near pairs every `guard_interval` steps), velocity Verlet with drag, the DFT of the output disk at two
bins. Everything is per core: jaxgran on one JAX device, numba on one thread.

1. Work per run-step, by part: pair forces (and walls), the integrator (and the contact record), the DFT
   accumulation (and the drive signal), the guard segment's close (its proof, checkpoint, phases and the
   DFT's rotation, per step). Counted by hand from `physics.force_fn`, `drive` and `drive_loop`
   (`drive_counts`: every elementwise operation one flop, as XLA counts them, square roots apart;
   divisions among the flops and also counted apart), beside XLA's `cost_analysis()` of the compiled
   step (`xla_drive_costs`: the forces, `drive`'s `step_fn`, and `drive_loop`'s one-step segment with
   and without the DFT; a loop body is counted once, so each is compiled as one step). Bytes: XLA's
   bytes accessed (every fusion's operands and results, that is the passes over memory) against the
   compulsory bytes (the state read and written once per step).
2. Time per run-step and per material-step (6 runs): jaxgran's lattice-bond pass exactly as `evaluate`
   calls it (`evaluation._drive_batch` on one device, the blocks of `RUN_CHUNK` runs that `evaluation.drive`
   builds for `--genomes` random genomes), against two numba kernels of the same arithmetic on the same
   runs: the numba port's per-run `numba_reference._drive` (scalar loops, one run at a time; its
   proven runs only, as its unproven ones go on over all pairs), and `batched_drive`, the same step as
   jaxgran's written as one pass per step over the batch with the materials innermost, so that LLVM
   vectorises every loop over them (AVX2: 4 doubles); and the arithmetic limit at XLA's own elementwise
   rates (`phases.micro`: a multiply-add, a square root, a division per element of `[78, 2, 64]`).
   `batched_drive` is a prototype of item 2's "batch layout with materials innermost" and "fewer
   passes per step": it runs no all-pairs fallback (its unproven runs are flagged, as jaxgran's first
   pass flags them), and `tests/test_roofline.py` checks it against `physics.drive_fn`.
3. FIRE, the same way: one FIRE step (`physics.fire_fn`'s `step_fn`, `RELAX_CHUNK` materials per device as
   `evaluate` relaxes them, stepped `--fire-steps` times in a `fori_loop` from the lattice) against the
   numba port's per-material `numba_reference._fire` (time over its steps), the work counted by hand and
   by XLA.

Timings are CPU seconds of this process (`time.process_time`), best of `--repeats`, the kernels timed in
turn in each round. Needs numba (`pip install -e ".[bench]"`).
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

import jaxgran

jaxgran.configure()
import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402

try:
    from numba import njit  # noqa: E402

    import numba_reference  # noqa: E402  (this folder)
except ImportError as error:
    raise SystemExit(f"roofline.py needs numba ({error}): pip install -e '.[bench]'") from None
from phases import micro  # noqa: E402  (this folder)

from jaxgran import contacts, materials, measurement, physics  # noqa: E402
from jaxgran import evaluation as ev  # noqa: E402

PARTS = ("pair forces", "integrator", "DFT", "segment")


# ---- work per step, by hand ----------------------------------------------------------------------
def drive_counts(scene) -> dict:
    """`{part: (flops, divisions, square roots)}` of `evaluate`'s driven step (float64, plain path, `ports`
    and `mass` per run), per run-step but for "segment", per guard segment. Counted from the code: every
    elementwise operation (arithmetic, compare, select, max, round) one flop, divisions among them; sines
    and cosines with the square roots (XLA's transcendentals).

    - pair forces, per pair (`force_fn`): separation 2, minimum image 4 (`dx/lx`, round, `*lx`, `-`),
      `dx^2 + dy^2` 3, overlap `1 - dist/D` 2, `> 0` 1, `k*overlap/(D*dist)` and its select 4, the two
      components 2: 18 flops, 3 divisions, 1 square root; per disk the incidence sum over `M` slots
      (`2M` sign multiplies, `2(M - 1)` adds) and the walls (14 flops, 3 divisions).
    - integrator, per coordinate (`drive`'s `step_fn`): `u + v dt + a dt^2/2` 4, the ports' select 2,
      `base + u` 1, `(f - drag v)/m` 3 (1 division), `v + (a_old + a) dt/2` 3; per disk the record's
      largest move (`track`) 6.
    - DFT, per tone (`drive_loop`'s step): the signal `sin a cos b + cos a sin b` 3, `x_out * [cos, sin]`
      at 2 bins and the adds 8.
    - segment (`close_segment`, `_checkpoint`, `segment_phases`, the DFT's rotation): per unlisted pair
      `Q` 14 (1 division); per disk `sqrt(max_move2)` and the far bound's norm (2 square roots) and 15
      flops, the checkpoint's selects 6; per tone the anchor's phases 10 flops and 6 sines and cosines, the
      rotation and adds 18.
    """
    table = contacts.candidate_pairs(scene)
    others = contacts.unlisted_pairs(scene, table)
    p, (n, m), q, f = len(table.i), table.incidence.shape, len(others.i), 1
    forces = (18 * p + n * (4 * m - 2) + 14 * n, 3 * p + 3 * n, p)
    integrator = (13 * 2 * n + 6 * n, 2 * n, 0)
    dft = (11 * f, 0, 0)
    segment = (14 * q + 21 * n + 28 * f, q + 2, 2 * n + 6 * f)
    return dict(zip(PARTS, (forces, integrator, dft, segment)))


def per_step(parts: dict, seg: int) -> tuple:
    """The total of `drive_counts`-shaped `parts` per run-step, the segment's share `1/seg`."""
    return tuple(sum(v[i] / (seg if name == "segment" else 1) for name, v in parts.items()) for i in range(3))


def compulsory_bytes(scene) -> float:
    """Bytes per run-step that any step must move once: displacement, velocity, acceleration and the
    record's largest moves read and written; rest positions, ports' pattern, masses, the record's
    reference and each pair's and wall's stiffness read; the DFT's row of phases read, its sums read and
    written (float64)."""
    table = contacts.candidate_pairs(scene)
    n, p = scene.n_disks, len(table.i)
    return 8 * (2 * (3 * 2 * n + n) + 2 * n + 2 * n + n + 2 * n + p + n + 6 + 2 * 4)


def fire_counts(scene) -> dict:
    """`{part: (flops, divisions, square roots)}` per material of one FIRE step (`fire_fn`'s `step_fn`):
    the forces as in `drive_counts`; per coordinate the power `v.F` 2, the restart's back-up and zeroing 5,
    the half kicks 3 + 4 (the second behind its select), the two norms 4, the mixing 3, the move 2, the L1
    residual 2, the largest move 2, the running materials' selects of position, velocity and force 3 (30);
    per disk 3; per material about 30 scalar operations (2 square roots, 1 division)."""
    table = contacts.candidate_pairs(scene)
    p, (n, m) = len(table.i), table.incidence.shape
    forces = (18 * p + n * (4 * m - 2) + 14 * n, 3 * p + 3 * n, p)
    return {"pair forces": forces, "FIRE update": (30 * 2 * n + 3 * n + 30, 1, 2)}


# ---- work per step, by XLA -----------------------------------------------------------------------
def _cost(fn, *args) -> tuple[float, float, float]:
    """`(flops, transcendentals, bytes accessed)` of `fn(*args)` compiled, by XLA's cost analysis."""
    c = jax.jit(fn).lower(*args).compile().cost_analysis()
    c = c[0] if isinstance(c, list) else c
    return c.get("flops", 0.0), c.get("transcendentals", 0.0), c.get("bytes accessed", 0.0)


def xla_drive_costs(scene, block) -> dict:
    """`{part: (flops, transcendentals, bytes)}` by XLA, per run as `drive_counts` (the segment per segment),
    from one `evaluation._drive_batch` block `(s, mass, ports, r, w, amplitudes, bin0)` (batch-first): the
    forces (`force_fn`, `once=True` as `drive` builds it), the integrator (`drive`'s `step_fn` less the
    forces), and `drive_loop`'s one-step segment, recording, less `step_fn`, which is the DFT's step and
    the segment: "DFT" holds both, "segment" zeros (XLA compiles a loop's body once, so a longer segment
    is no separate count)."""
    s, mass, ports, r, w, amplitudes, bin0 = physics.batch_last(tuple(jnp.asarray(a) for a in block[:7]))
    k = physics.stiffness(s, scene)
    table = contacts.candidate_pairs(scene)
    b = r.shape[-1]
    forces = _cost(physics.force_fn(scene, table, once=True), r, physics.pair_stiffness(k, table), k.wall)
    init_state, step_fn, _ = physics.drive(scene, r, k, amplitudes, None, ports, mass)
    step = _cost(step_fn, init_state(), jnp.zeros(b))
    init_fn, segment_fn = physics.drive_loop(scene, r, k, w, amplitudes, bin0, ports, mass)
    segment = _cost(lambda loop, n0: segment_fn(loop, n0, 1, True)[0], init_fn(), jnp.asarray(scene.record_start))
    parts = (forces, tuple(a - c for a, c in zip(step, forces)), tuple(a - c for a, c in zip(segment, step)),
             (0.0, 0.0, 0.0))
    return {name: tuple(v / b for v in part) for name, part in zip(PARTS, parts)}


def xla_fire_costs(scene, k) -> dict:
    """`{part: (flops, transcendentals, bytes)}` per material of one FIRE step by XLA: the forces as
    `fire_fn` builds them (`force_fn`, `once=False`) and the step less the forces."""
    table = contacts.candidate_pairs(scene)
    init_fn, step_fn = physics.fire_fn(scene)
    state = init_fn(k)
    b = k.wall.shape[-1]
    forces = _cost(physics.force_fn(scene, table), state.position, state.k_pairs, state.k_wall)
    step = _cost(step_fn, state)
    parts = (forces, tuple(a - c for a, c in zip(step, forces)))
    return {name: tuple(v / b for v in part) for name, part in zip(("pair forces", "FIRE update"), parts)}


# ---- the batched numba kernel (a prototype: materials innermost, one pass per step) ----------------
@njit(cache=True, error_model="numpy")
def _batched_forces(x, y, pi, pj, kp, kw, c, fx, fy):
    """Forces `fx, fy [N, B]` at positions `x, y [N, B]` from the pairs `(pi, pj)` of stiffness `kp [P, B]`
    and from the walls (`kw [N, B]`), as `physics.force_fn` computes them; the inner loops over the
    batch `B` vectorise."""
    n, nb = x.shape
    d = c.diameter
    fx[:, :] = 0.0
    fy[:, :] = 0.0
    for p in range(pi.shape[0]):
        i, j = pi[p], pj[p]
        for b in range(nb):
            dx = x[i, b] - x[j, b]
            dx = dx - np.rint(dx / c.lx) * c.lx
            dy = y[i, b] - y[j, b]
            dist = math.sqrt(dx * dx + dy * dy)
            overlap = 1 - dist / d
            mag = kp[p, b] * overlap / (d * dist) if overlap > 0 else 0.0
            fx[i, b] += mag * dx
            fy[i, b] += mag * dy
            fx[j, b] -= mag * dx
            fy[j, b] -= mag * dy
    for i in range(n):
        for b in range(nb):
            bottom, top = 1 - 2 * y[i, b] / d, 1 - 2 * (c.ly - y[i, b]) / d
            fy[i, b] += 2 * kw[i, b] / d * (max(bottom, 0.0) - max(top, 0.0))


@njit(cache=True, error_model="numpy")
def _apart(refx, refy, move2, oi, oj, sites, reach, c, unproven):
    """`close_segment`'s proof for every run of the batch: `unproven [B]` set where a pair of `(oi, oj)`
    may have touched since the reference `refx, refy [N, B]`, each disk within `sqrt(move2) [N, B]` of it;
    the farther pairs (all at least `reach` apart on the lattice `sites [N, 2]`) by the two largest
    distances from the sites less the mean, plus moves."""
    n, nb = refx.shape
    contact = c.diameter * (1 + 1e-9)
    move = np.sqrt(move2)
    for q in range(oi.shape[0]):
        i, j = oi[q], oj[q]
        for b in range(nb):
            dx = refx[i, b] - refx[j, b]
            dx = dx - np.rint(dx / c.lx) * c.lx
            dy = refy[i, b] - refy[j, b]
            gap = contact + move[i, b] + move[j, b]
            if not dx * dx + dy * dy > gap * gap:
                unproven[b] = True
    if math.isinf(reach):
        return
    for b in range(nb):
        mx, my = 0.0, 0.0
        for i in range(n):
            mx += refx[i, b] - sites[i, 0]
            my += refy[i, b] - sites[i, 1]
        mx, my = mx / n, my / n
        first, second = -np.inf, -np.inf
        for i in range(n):
            wx, wy = refx[i, b] - sites[i, 0] - mx, refy[i, b] - sites[i, 1] - my
            bound = math.sqrt(wx * wx + wy * wy) + move[i, b]
            if bound >= first:
                first, second = bound, first
            elif bound > second:
                second = bound
        if not reach - first - second > contact:
            unproven[b] = True


@njit(cache=True, error_model="numpy")
def batched_drive(r0x, r0y, pi, pj, kp, kw, mass, ports, amps, tone, drive, cos, nsin, oi, oj, sites, reach, c,
                  steps):
    """`steps` driven steps of a batch of runs, materials innermost (`[N, B]` arrays), as `physics.drive_fn`
    steps them: `u += v dt + a dt^2/2`, the ports `ports [K, B]` to `amps [K, B] * drive[tone[b], n]`
    along x and 0 along y, forces at `r0 + u`, `a = (F - drag v)/m`, `v += (a_old + a) dt/2`; each disk's
    largest squared move since the segment's start; from `record_start` the output disk's x displacement
    into the two DFT bins (`cos`, `nsin [F, 2, W]`); every `guard_interval` steps the proof (`_apart`) and
    the checkpoint of the runs it still covers. Returns `(ux, uy, vx, vy, bins [B, 4], unproven [B])`."""
    n, nb = r0x.shape
    dt, half_dt2, half_dt = c.dt, c.dt * c.dt / 2, c.dt / 2
    ux, uy, vx, vy = np.zeros((n, nb)), np.zeros((n, nb)), np.zeros((n, nb)), np.zeros((n, nb))
    ax, ay, fx, fy = np.zeros((n, nb)), np.zeros((n, nb)), np.zeros((n, nb)), np.zeros((n, nb))
    x, y = r0x.copy(), r0y.copy()
    refx, refy, move2 = r0x.copy(), r0y.copy(), np.zeros((n, nb))
    saved = np.zeros((6, n, nb))
    acc, saved_acc = np.zeros((nb, 4)), np.zeros((nb, 4))
    unproven = np.zeros(nb, np.bool_)
    out, start = c.output, c.record_start
    for step in range(steps):
        for i in range(n):
            for b in range(nb):
                ux[i, b] = ux[i, b] + vx[i, b] * dt + ax[i, b] * half_dt2
                uy[i, b] = uy[i, b] + vy[i, b] * dt + ay[i, b] * half_dt2
        for k in range(ports.shape[0]):
            for b in range(nb):
                ux[ports[k, b], b] = amps[k, b] * drive[tone[b], step]
                uy[ports[k, b], b] = 0.0
        for i in range(n):
            for b in range(nb):
                x[i, b], y[i, b] = r0x[i, b] + ux[i, b], r0y[i, b] + uy[i, b]
                mx, my = x[i, b] - refx[i, b], y[i, b] - refy[i, b]
                move2[i, b] = max(move2[i, b], mx * mx + my * my)
        _batched_forces(x, y, pi, pj, kp, kw, c, fx, fy)
        for i in range(n):
            for b in range(nb):
                anx = (fx[i, b] - c.drag * vx[i, b]) / mass[i, b]
                any_ = (fy[i, b] - c.drag * vy[i, b]) / mass[i, b]
                vx[i, b] = vx[i, b] + (ax[i, b] + anx) * half_dt
                vy[i, b] = vy[i, b] + (ay[i, b] + any_) * half_dt
                ax[i, b], ay[i, b] = anx, any_
        if step >= start:
            m = step - start
            for b in range(nb):
                f = tone[b]
                acc[b, 0] += ux[out, b] * cos[f, 0, m]
                acc[b, 1] += ux[out, b] * nsin[f, 0, m]
                acc[b, 2] += ux[out, b] * cos[f, 1, m]
                acc[b, 3] += ux[out, b] * nsin[f, 1, m]
        if (step + 1) % c.guard_interval == 0 or step + 1 == steps:
            _apart(refx, refy, move2, oi, oj, sites, reach, c, unproven)
            refx[:, :], refy[:, :] = x, y
            move2[:, :] = 0.0
            for b in range(nb):
                if not unproven[b]:
                    for i in range(n):
                        saved[0, i, b], saved[1, i, b], saved[2, i, b] = ux[i, b], uy[i, b], vx[i, b]
                        saved[3, i, b], saved[4, i, b], saved[5, i, b] = vy[i, b], ax[i, b], ay[i, b]
                    saved_acc[b] = acc[b]
    return ux, uy, vx, vy, acc, unproven


class KernelRuns:
    """The arguments of `batched_drive` and `numba_reference._drive` for the runs of `evaluation._drive_batch`
    blocks `(s, mass, ports, r, w, amplitudes, bin0)` (batch-first) of `scene`."""

    def __init__(self, scene, block):
        s, mass, ports, r, w, amplitudes, bin0 = (np.asarray(a) for a in block[:7])
        self.c = numba_reference.constants(scene)
        table, others = contacts.candidate_pairs(scene), contacts.unlisted_pairs(scene, contacts.candidate_pairs(scene))
        self.pi, self.pj = table.i.astype(np.int64), table.j.astype(np.int64)
        self.oi, self.oj = others.i.astype(np.int64), others.j.astype(np.int64)
        self.sites, self.reach = np.asarray(others.lattice, float), float(others.reach)
        k = physics.stiffness(physics.batch_last(s), scene)
        self.kp = np.ascontiguousarray(np.asarray(physics.pair_stiffness(k, table)))
        self.kw, self.mass = np.ascontiguousarray(np.asarray(k.wall)), np.ascontiguousarray(mass.T)
        self.r0x, self.r0y = np.ascontiguousarray(r[:, :, 0].T), np.ascontiguousarray(r[:, :, 1].T)
        self.ports, self.amps = np.ascontiguousarray(ports.T.astype(np.int64)), np.ascontiguousarray(amplitudes.T)
        self.drive, bins0, _, self.cos, self.nsin, _ = numba_reference.tables(scene)
        self.tone = np.array([list(scene.frequencies).index(v) for v in w[:, 0]], np.int64)
        if w.shape[1] != 1 or not np.array_equal(bins0[self.tone], bin0[:, 0]):
            raise ValueError("roofline: one tone per run, at the numba port's DFT bins")
        _, port_others, everyone = numba_reference.pair_lists(scene)  # the port's own guard: every other pair
        self.port_others, self.everyone = np.ascontiguousarray(port_others.T), np.ascontiguousarray(everyone.T)
        self.kp_all = np.ascontiguousarray(np.asarray(physics.pair_stiffness(k, contacts.all_pairs(scene.n_disks))))

    def batched(self, steps):
        return batched_drive(self.r0x, self.r0y, self.pi, self.pj, self.kp, self.kw, self.mass, self.ports,
                             self.amps, self.tone, self.drive, self.cos, self.nsin, self.oi, self.oj, self.sites,
                             self.reach, self.c, steps)

    def port(self, b):
        """The numba port's run `b` (its two inputs as ports): `(resumed over all pairs, finite)`."""
        ports = list(self.ports[:, b])
        amp = dict(zip(ports, self.amps[:, b]))
        c = self.c
        bins = np.empty((2, 2))
        return numba_reference._drive(self.r0x[:, b].copy(), self.r0y[:, b].copy(), self.pi, self.pj,
                                      self.kp[:, b].copy(), *self.port_others, self.everyone[0], self.everyone[1],
                                      self.kp_all[:, b].copy(), self.kw[:, b].copy(), amp.get(c.input0, 0.0),
                                      amp.get(c.input1, 0.0), self.drive[self.tone[b]], self.cos[self.tone[b]],
                                      self.nsin[self.tone[b]], c, bins)


# ---- inputs and timings --------------------------------------------------------------------------
def drive_blocks(scene, genomes) -> list:
    """The `evaluation._drive_batch` blocks (`(s, mass, ports, r, w, amplitudes, bin0)`, batch-first, one
    device) of the lattice-bond pass that `evaluation.drive` makes for `genomes` relaxed by `evaluation.relax`."""
    relaxed, _ = ev.relax(genomes, scene, n_devices=1)
    blocks, original = [], ev._drive_batch

    def capture(*args):
        if args[8] == scene:
            blocks.append(args[:7])
        return original(*args)

    ev._drive_batch = capture
    try:
        ev.drive(materials.validate(genomes, scene), relaxed.position, measurement.drive_plan(scene), scene, 1)
    finally:
        ev._drive_batch = original
    return blocks


def cpu_seconds(fn) -> float:
    start = time.process_time()
    fn()
    return time.process_time() - start


def rounds(timers: dict, repeats: int) -> dict:
    """`{name: best CPU seconds}` of each timer, after one warm-up call each, timed in turn."""
    for fn in timers.values():
        fn()
    best = {name: math.inf for name in timers}
    for _ in range(repeats):
        for name, fn in timers.items():
            best[name] = min(best[name], cpu_seconds(fn))
    return best


def fire_timers(scene, genomes, fire_steps):
    """`(timers, materials)`: jaxgran's FIRE steps (`RELAX_CHUNK` materials of `genomes`) and the numba port's."""
    chunk = ev.per_device(ev.RELAX_CHUNK, scene)
    g = genomes[:chunk]
    k = physics.stiffness(jnp.asarray(g.T, scene.dtype), scene)
    init_fn, step_fn = physics.fire_fn(scene)
    run = jax.jit(lambda k: jax.lax.fori_loop(0, fire_steps, lambda _, s: step_fn(s), init_fn(k)).position)
    c = numba_reference.constants(scene)
    table, others, _ = numba_reference.pair_lists(scene)
    pi, pj = np.ascontiguousarray(table[:, 0]), np.ascontiguousarray(table[:, 1])
    r0 = numba_reference.lattice(scene)
    steps = []

    def numba_fire():
        steps.clear()
        for bits in g.astype(np.int8):
            kp = numba_reference._stiffness(bits, np.ascontiguousarray(table.T), c)
            kw = np.where(bits > 0, c.k_stiff, c.k_soft)
            x, y = np.empty(scene.n_disks), np.empty(scene.n_disks)
            steps.append(numba_reference._fire(x, y, r0[:, 0].copy(), r0[:, 1].copy(), pi, pj, kp, kw, c)[1])

    return {"jaxgran": lambda: jax.block_until_ready(run(k)), "numba port": numba_fire}, len(g), steps, k


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--genomes", type=int, default=64, help="random genomes whose runs are timed")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--steps", type=int, default=10000, help="steps per run (record from the middle)")
    parser.add_argument("--fire-steps", type=int, default=500, help="FIRE steps timed")
    args = parser.parse_args()
    if args.genomes < 1 or args.repeats < 1 or args.fire_steps < 1 or args.steps < 20:
        raise ValueError("--genomes, --repeats and --fire-steps must be >= 1 and --steps >= 20")
    scene = jaxgran.physical(steps=args.steps, record_start=args.steps // 2)
    genomes = np.random.default_rng(1).integers(0, 2, (args.genomes, scene.n_disks))
    blocks = drive_blocks(scene, genomes)
    runs = sum(len(b[0]) for b in blocks)
    print(f"jax {jax.__version__}, one {jax.devices()[0].device_kind} device, one numba thread; physical preset, "
          f"float64, {args.genomes} genomes: {runs} runs in {len(blocks)} blocks of {len(blocks[0][0])}, "
          f"{scene.steps} steps each\n")

    # 1. work per run-step
    hand, xla = drive_counts(scene), xla_drive_costs(scene, blocks[0])
    seg = scene.guard_interval
    rows = {"pair forces": ("pair forces",), "integrator (and contact record)": ("integrator",),
            "DFT step and one segment's close": ("DFT", "segment")}
    print("Work per run (per material: x6)\n\n| part | flops by hand (div, sqrt) | XLA flops (transcendentals) | "
          "hand / XLA | XLA bytes accessed |\n|---|---|---|---|---|")
    for row, parts in rows.items():
        f, d, s = (sum(hand[p][i] for p in parts) for i in range(3))
        xf, xt, xb = (sum(xla[p][i] for p in parts) for i in range(3))
        print(f"| {row} | {f:.0f} ({d:.0f}, {s:.0f}) | {xf:.0f} ({xt:.0f}) | {f / xf:.2f} | {xb:.0f} |")
    tf, td, ts = per_step(hand, seg)
    xf, xt, xb = (xla["pair forces"][i] + xla["integrator"][i] + xla["DFT"][i] / seg for i in range(3))
    need = compulsory_bytes(scene)
    print(f"| **run-step** (the segment's share 1/{seg}) | {tf:.0f} ({td:.0f}, {ts:.0f}) | {xf:.0f} ({xt:.0f}) | "
          f"{tf / xf:.2f} | {xb:.0f} |\n\nCompulsory bytes per run-step (the state once): {need:.0f}; XLA's "
          f"fusions move {xb / need:.1f}x that. (XLA's run-step counts the DFT's step with the segment, 1/{seg}.)\n")

    # 2. time per run-step
    kernels = [KernelRuns(scene, b) for b in blocks]
    drive = lambda block: ev._drive_batch(*block, None, scene, 1)  # evaluate's call, on one device
    proven = []

    def port():
        proven.clear()
        for kr in kernels:
            for b in range(kr.r0x.shape[1]):
                start = time.process_time()
                resumed, _ = kr.port(b)
                proven.append(None if resumed else time.process_time() - start)

    timers = {"jaxgran": lambda: [jax.block_until_ready(drive(b)) for b in blocks],
              "batched numba (prototype)": lambda: [kr.batched(scene.steps) for kr in kernels],
              "numba port": port}
    best = rounds(timers, args.repeats)
    ok = [t for t in proven if t is not None]
    ns = {"jaxgran": 1e9 * best["jaxgran"] / (runs * scene.steps),
          "batched numba (prototype)": 1e9 * best["batched numba (prototype)"] / (runs * scene.steps),
          "numba port": 1e9 * sum(ok) / (len(ok) * scene.steps)}
    rate = micro(args.repeats)
    fma, sq, dv = rate["multiply-add (x8 chain)"] / 2, rate["square root"], rate["division"]
    ns["arithmetic at XLA's rates"] = ts * sq + td * dv + (tf - td) * fma
    print(f"XLA elementwise rates, one device: {fma:.3f} ns per flop (a multiply-add is 2), {sq:.2f} ns per "
          f"square root, {dv:.2f} ns per division\n")
    print(f"Time per run-step, CPU ns (numba port: its {len(ok)} of {runs} runs proven over the lattice bonds)\n\n"
          "| kernel | ns / run-step | us / material-step | jaxgran / this |\n|---|---|---|---|")
    for name, v in ns.items():
        print(f"| {name} | {v:.0f} | {6 * v / 1e3:.2f} | {ns['jaxgran'] / v:.2f} |")
    mine, theirs = kernels[0].batched(scene.steps)[4], np.asarray(drive(blocks[0])[0])[:, 0]
    theirs = np.stack([theirs[:, 0].real, theirs[:, 0].imag, theirs[:, 1].real, theirs[:, 1].imag], axis=1)
    same = np.isclose(mine, theirs, rtol=1e-6, atol=0).all(axis=1)
    print(f"\nbatched numba against jaxgran, first block: DFT bins within 1e-6 in {same.sum()} of {len(same)} runs "
          f"(the others chaotic)\n")

    # 3. FIRE
    timers, g, steps, k = fire_timers(scene, genomes, args.fire_steps)
    best = rounds(timers, args.repeats)
    fh, fx = fire_counts(scene), xla_fire_costs(scene, k)
    print(f"FIRE step, per material ({g} materials per call; numba port: {sum(steps)} steps)\n\n"
          "| part | flops by hand (div, sqrt) | XLA flops (transcendentals) | hand / XLA | XLA bytes |\n"
          "|---|---|---|---|---|")
    for part in fh:
        (f, d, s), (xf, xt, xb) = fh[part], fx[part]
        print(f"| {part} | {f:.0f} ({d:.0f}, {s:.0f}) | {xf:.0f} ({xt:.0f}) | {f / xf:.2f} | {xb:.0f} |")
    ff, fd, fs = (sum(v[i] for v in fh.values()) for i in range(3))
    fire_ns = {"jaxgran": 1e9 * best["jaxgran"] / (g * args.fire_steps),
               "numba port": 1e9 * best["numba port"] / sum(steps),
               "arithmetic at XLA's rates": fs * sq + fd * dv + (ff - fd) * fma}
    print("\n| kernel | ns / material-step | jaxgran / this |\n|---|---|---|")
    for name, v in fire_ns.items():
        print(f"| {name} | {v:.0f} | {fire_ns['jaxgran'] / v:.2f} |")


if __name__ == "__main__":
    main()
