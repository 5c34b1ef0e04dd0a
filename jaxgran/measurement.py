"""What is measured on a driven sheet, in one place: input cases, drive plans, gains, gates, replicas.

Input case `"ab"` drives a material's first input disk (`Scene.input_disks[0]` by default) when
`a == 1` and its second when `b == 1` (`amplitude * sin(w t)` along the drive axis); an undriven input
is clamped at rest. `CASES` lists the four cases of two inputs; a scene of `n` inputs has the `2^n`
cases `cases(n)` (`"abc"` for three, in binary order). Without source disks the all-zero case drives
nothing, so the material rests at its relaxed state, its output is 0, and it is never simulated: gains
are measured on the driven cases (`DRIVEN`: 01, 10, 11, in that order, for two inputs). With source
disks (GECCO 2023), which are driven in every case, all cases are measured (`measured_cases`).

An output is the spectrum of the output disk's displacement along the drive axis (`Scene.drive_axis`:
x by default, as in the paper) at a drive frequency `w`: `|DFT|/window` of the recorded window,
linearly interpolated between the two bins around `w` (`frequency_bins`, `interpolate`). A gain is that
output over the same interpolated spectrum of one input's drive signal, times the number of disks
driven in the case (the inputs set to 1, and the sources too with `gain_reference="driven"`): `gains`.
How well a material computes a gate:

- `gateness(gains, gate)`: the mean gain of the driven cases whose output must be 1 over the mean gain
  of those that must be 0 (the paper's AND-ness `G11 / ((G01 + G10)/2)` and XOR-ness, its inverse).
  Tables whose driven cases all read the same bit (OR, NOR) cannot be told apart by gain ratios and are
  refused; NAND reads like XOR and XNOR like AND on the driven cases.
- `contrast(outputs, gate)`: the smallest output of the cases that must read 1 over the largest of those
  that must read 0, over all four cases (> 1: a threshold separates them).

Replicas. Many driven cases are chaotic: one trajectory's gain is one draw from a distribution. Each
driven case can therefore be run `R` times from the relaxed state plus a tiny jitter (`jitter`);
`replica_summary` reduces the replicas to a mean, a sample std, a chaos flag and, for any gate, the
standard error of its gate-ness by the delta method (`gateness_sem`).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxgran import materials
from jaxgran.scene import Scene

Array = jax.Array

def cases(n: int = 2) -> tuple:
    """The `2^n` input cases of `n` inputs, in binary order: `cases(2) == ("00", "01", "10", "11")`."""
    return tuple(format(i, f"0{n}b") for i in range(2 ** n))


CASES = cases(2)
DRIVEN = CASES[1:]
DRIVES = ("superposed", "sequential")

TRUTH_TABLES = {
    "AND": {"00": 0, "01": 0, "10": 0, "11": 1},
    "OR": {"00": 0, "01": 1, "10": 1, "11": 1},
    "XOR": {"00": 0, "01": 1, "10": 1, "11": 0},
    "NAND": {"00": 1, "01": 1, "10": 1, "11": 0},
    "NOR": {"00": 1, "01": 0, "10": 0, "11": 0},
    "XNOR": {"00": 1, "01": 0, "10": 0, "11": 1},
    "A_NOT_B": {"00": 0, "01": 0, "10": 1, "11": 0},  # a AND NOT b (inhibition): only input a driven
    "B_NOT_A": {"00": 0, "01": 1, "10": 0, "11": 0},
}
# gates of n >= 3 inputs, by name and arity ("XOR3": the full adder's sum, "MAJ3": its carry)
NARY = {"AND": lambda bits: int(all(bits)), "OR": lambda bits: int(any(bits)),
        "XOR": lambda bits: sum(bits) % 2, "MAJ": lambda bits: int(2 * sum(bits) > len(bits))}


def case_names(k: int) -> tuple:
    """The input cases of `k` values measured per run set, `[..., K]`, in the order every record holds them:
    all of `cases(n)` when `K = 2^n` (the all-zero case first: a scene with source disks, or the contrast
    measure), the driven ones `cases(n)[1:]` when `K = 2^n - 1` (`DRIVEN` for two inputs)."""
    if k >= 1 and k & (k + 1) == 0:
        return cases(k.bit_length())[1:]
    if k >= 2 and k & (k - 1) == 0:
        return cases(k.bit_length() - 1)
    raise ValueError(f"{k} measured cases are neither every case of n inputs (2^n) nor the driven ones (2^n - 1)")


def driven(values: Array) -> Array:
    """The driven cases `[..., 2^n - 1]` of values `[..., K]` over `case_names(K)`: the all-zero case is
    dropped where it was measured (source disks, contrasts); the one rule for what a gain ratio reads."""
    return values[..., 1:] if "1" not in case_names(values.shape[-1])[0] else values


def paper_gates(n: int) -> tuple[str, str]:
    """The paper's two functions of `n` inputs, what `Evaluation.andness` and `xorness` measure: AND and
    XOR of two inputs, `AND{n}` (all inputs on) and `XOR{n}` (their parity) of `n >= 3`."""
    return ("AND", "XOR") if n == 2 else (f"AND{n}", f"XOR{n}")


def chaotic_cases(flags, frequencies) -> list[str]:
    """`case@w` labels of the chaotic entries of `flags [F][K]` (per drive frequency `frequencies [F]` and
    case `case_names(K)`, a record's `chaotic`): `["01@7", "11@10"]`; `[]` for None (one replica)."""
    if flags is None:
        return []
    flags = np.asarray(flags, bool)
    names = case_names(flags.shape[-1])
    return [f"{c}@{w:g}" for w, row in zip(frequencies, flags) for c, f in zip(names, row) if f]


def array_module(*arrays):
    """`jax.numpy` for JAX arrays (traced ones included: the gradient searches), `numpy` for anything else:
    a host-side measurement of a population runs in numpy, with no compile for each population size."""
    return jnp if any(isinstance(a, jax.Array) for a in arrays) else np


# ---- truth tables --------------------------------------------------------------------------------
def _named(gate: str) -> dict | None:
    """The table of a gate name: two inputs (`TRUTH_TABLES`), or `NARY` with an arity >= 3 (`"XOR3"`)."""
    name = gate.upper()
    if name in TRUTH_TABLES:
        return TRUTH_TABLES[name]
    base, arity = name.rstrip("0123456789"), name[len(name.rstrip("0123456789")):]
    if base in NARY and arity and int(arity) >= 3:
        return {c: NARY[base]([int(b) for b in c]) for c in cases(int(arity))}
    return None


def truth_table(gate) -> dict:
    """A truth table from a gate name (`TRUTH_TABLES`, or an n-input `NARY` name such as `"XOR3"`,
    `"MAJ3"`) or a dict `{"00": 0|1, "01": ..., ...}` over every case of its inputs (`cases(n)`)."""
    table = _named(gate) if isinstance(gate, str) else gate
    if table is None:
        raise ValueError(f"gate must be one of {sorted(TRUTH_TABLES)}, an n-input gate "
                         f"{'/'.join(NARY)} with n >= 3 (e.g. XOR3, MAJ3) or a truth table, got {gate!r}")
    n = len(next(iter(table), ""))
    if not n or set(table) != set(cases(n)) or any(v not in (0, 1) for v in table.values()):
        raise ValueError(f"a truth table maps each case of its n inputs ({CASES} for two) to 0 or 1, got {table!r}")
    return table


def arity(gate) -> int:
    """The number of inputs of a gate (`truth_table`)."""
    return len(next(iter(truth_table(gate))))


def _high(gate, cases) -> np.ndarray:
    """Which of `cases` must read 1; refuses a gate that reads the same bit in all of them, or whose
    inputs are not the cases'."""
    table = truth_table(gate)
    if set(cases) - set(table):
        raise ValueError(f"gate {gate!r} has {arity(gate)} inputs; the cases {cases} are of {len(cases[0])}")
    high = np.array([table[c] == 1 for c in cases])
    if high.all() or not high.any():
        raise ValueError(f"gate {gate!r} reads the same bit in every case of {cases}; a ratio of its "
                         "1-outputs to its 0-outputs needs both (the all-zero case is never driven)")
    return high


def gateness(gains: Array, gate) -> Array:
    """How well gains `[..., 2^n - 1]` (the driven cases of the gate's `n` inputs, `DRIVEN` for two)
    realise `gate`: mean(1-cases) / mean(0-cases)."""
    high = _high(gate, cases(arity(gate))[1:])
    xp = array_module(gains)
    mean = lambda m: xp.sum(xp.where(m, gains, 0.0), axis=-1) / np.sum(m)
    return mean(high) / mean(~high)


def andness(gains: Array) -> Array:
    """`G11 / ((G01 + G10)/2)` from gains `[..., 3]`."""
    return gateness(gains, "AND")


def xorness(gains: Array) -> Array:
    """`((G01 + G10)/2) / G11` from gains `[..., 3]`."""
    return gateness(gains, "XOR")


def contrast(outputs: np.ndarray, gate) -> np.ndarray:
    """min(outputs that must read 1) / max(outputs that must read 0), outputs `[..., 2^n]` (every case
    of the gate's `n` inputs, `cases(n)`; `CASES` for two)."""
    high = _high(gate, cases(arity(gate)))
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.min(outputs[..., high], axis=-1) / np.max(outputs[..., ~high], axis=-1)


def worst_contrast(replica_outputs: np.ndarray, gate) -> np.ndarray:
    """The contrast that separates every replica, `[..., R, 2^n] -> [...]`: the smallest 1-output of any
    replica over the largest 0-output of any replica (never above `contrast` of the replica means)."""
    high = _high(gate, cases(arity(gate)))
    return contrast(np.where(high, replica_outputs.min(-2), replica_outputs.max(-2)), gate)


class GateErrors(NamedTuple):
    """How far gains `[..., 4]` (cases `CASES`) are from a truth table: the mean and the largest
    absolute error over the four cases, `[...]` each."""

    mean: Array
    worst: Array


def gate_errors(gains: Array, gate, decimals: int | None = 2) -> GateErrors:
    """The GECCO 2023 authors' gate errors of gains `[..., 4]` (all four cases, 00 first): each gain
    rounded to `decimals` (as they do, half to even; None keeps them, for gradients), its absolute error to
    the truth table's 0 or 1, then the mean (their "NAND-ness") and the worst over the cases (their
    objective, per frequency)."""
    xp = array_module(gains)
    target = np.array([truth_table(gate)[c] for c in cases(arity(gate))], float)
    error = xp.abs((gains if decimals is None else xp.round(gains, decimals)) - target)
    return GateErrors(error.mean(-1), error.max(-1))


class GateErrorStats(NamedTuple):
    """`gate_errors` of each replica, reduced over the replicas: `mean`, `worst` and their standard errors
    `mean_sem`, `worst_sem` (NaN for one replica), `[G, F]` each."""

    mean: np.ndarray
    mean_sem: np.ndarray
    worst: np.ndarray
    worst_sem: np.ndarray


def sound(converged, stable, finite, resolved, proven=True):
    """bool `[G]`: whether a simulation can be read, whatever is measured from it, the one rule of
    `evaluate`, `multifunction.respond` and the gradient objectives: the relaxation `converged` to a
    `stable` minimum, every driven run `finite` and `resolved` by the float type, and, where a gradient
    needs every contact (the implicit gradient at the minimum, the runs' adjoints), every contact search
    `proven` (a value is re-run over all pairs instead). Numpy or JAX arrays `[G]` (or scalars)."""
    return converged & stable & finite & resolved & proven


def valid(sound: np.ndarray, objectives: np.ndarray, ratio: bool = True) -> np.ndarray:
    """bool `[G]`: the materials whose objectives `[G, M]` count, the one rule of `evaluate` and of every
    search: the simulation is `sound [G]` (FIRE converged to a stable minimum, every run finite and
    resolved) and every objective is finite; a `ratio` (gate-ness, a contrast) must also be positive,
    an error (`gate_errors`) may be 0."""
    objectives = np.asarray(objectives, float)
    ok = np.asarray(sound, bool) & np.isfinite(objectives).all(-1)
    return ok & (objectives > 0).all(-1) if ratio else ok


def gate_error_stats(replica_gains: np.ndarray, gate, decimals: int | None = 2) -> GateErrorStats:
    """Gate errors of replica gains `[G, R, F, 4]`: each replica's (one run's, as the authors measure
    one material), then their replica mean and its standard error."""
    errors = gate_errors(np.asarray(replica_gains), gate, decimals)
    r = replica_gains.shape[1]
    sem = lambda e: e.std(1, ddof=1) / np.sqrt(r) if r > 1 else np.full(e.shape[:1] + e.shape[2:], np.nan)
    return GateErrorStats(errors.mean.mean(1), sem(errors.mean), errors.worst.mean(1), sem(errors.worst))


# ---- drive plan and spectra ----------------------------------------------------------------------
def frequency_bins(scene: Scene, w: float) -> tuple[int, float]:
    """`(bin0, fraction)`: `w` lies between DFT bins `bin0` and `bin0 + 1`, `fraction` of the way."""
    f = scene.frequency_bin(w)
    bin0 = int(math.floor(f))
    return bin0, f - bin0


def interpolate(bins: Array, fraction: Array, window: int) -> Array:
    """Spectrum magnitude at the drive frequency from the two complex bins `[..., 2]`."""
    magnitude = array_module(bins).abs(bins) / window
    return magnitude[..., 0] + (magnitude[..., 1] - magnitude[..., 0]) * fraction


def input_magnitude(scene: Scene, w: float, amplitude: float | None = None) -> float:
    """Interpolated spectrum of a driven input's own signal `amplitude*sin(w*n*dt)` (float64; default
    amplitude `Scene.amplitude`)."""
    amplitude = scene.amplitude if amplitude is None else amplitude
    n = np.arange(scene.record_start, scene.steps)
    spectrum = np.abs(np.fft.rfft(amplitude * np.sin(w * n * scene.time_step))) / scene.window
    bin0, fraction = frequency_bins(scene, w)
    return float(spectrum[bin0] + (spectrum[bin0 + 1] - spectrum[bin0]) * fraction)


class DrivePlan(NamedTuple):
    """One entry per driven run: tones `w [T, F]`, the amplitudes of its driven disks `amplitudes
    [T, n + S]` (the `n` inputs, then the scene's `S` sources), the DFT bin below each tone `bin0 [T, F]`
    and the fraction of the way to the next `fraction [T, F]`."""

    w: np.ndarray
    amplitudes: np.ndarray
    bin0: np.ndarray
    fraction: np.ndarray


def measured_cases(scene: Scene) -> tuple:
    """The input cases a scene's gains are measured on: the driven ones (`DRIVEN` for two inputs), or
    all of `cases(n)` with source disks."""
    every = cases(len(scene.input_disks))
    return every if scene.source_disks else every[1:]


def drive_plan(scene: Scene, drive: str = "sequential", cases=None) -> DrivePlan:
    """The runs that measure `cases` (default `measured_cases`) at every tone of `Scene.frequencies`.

    `"sequential"` (the paper's protocol, what `evaluate` runs): one run per (frequency, case), in that
    order, `F = 1` tone each, at the tone's amplitude (`Scene.tone_amplitude`). `"superposed"`: one run
    per case with all `F` frequencies at once (one amplitude for all).
    """
    if drive not in DRIVES:
        raise ValueError(f"drive must be one of {DRIVES}, got {drive!r}")
    cases = measured_cases(scene) if cases is None else cases
    tone_amps = [scene.tone_amplitude(i) for i in range(len(scene.frequencies))]
    amps = lambda a: np.array([[a * int(bit) for bit in case] + [a] * len(scene.source_disks) for case in cases])
    w = np.array(scene.frequencies)
    bins = [frequency_bins(scene, f) for f in w]
    b, f = np.array([b for b, _ in bins], np.int32), np.array([f for _, f in bins])
    if drive == "superposed":
        if len(set(tone_amps)) > 1:
            raise ValueError(f"the superposed drive has one amplitude for all tones; Scene.tone_amplitudes "
                             f"differ: {scene.tone_amplitudes}")
        c = len(cases)
        return DrivePlan(np.tile(w, (c, 1)), amps(tone_amps[0]), np.tile(b, (c, 1)), np.tile(f, (c, 1)))
    rep = lambda a: np.repeat(a, len(cases))[:, None]
    return DrivePlan(rep(w), np.concatenate([amps(a) for a in tone_amps]), rep(b), rep(f))


def gains(outputs: Array, scene: Scene) -> Array:
    """Gains `[..., F, C]` from the outputs of the sequential plan's runs `[..., F, C]` (frequency, case
    `measured_cases`): each output over the input spectrum at its frequency (`input_magnitude`, at the
    tone's amplitude) times the number of driven inputs of its case, sources included with
    `Scene.gain_reference="driven"`."""
    inputs = np.array([input_magnitude(scene, w, scene.tone_amplitude(i)) for i, w in enumerate(scene.frequencies)])
    sources = len(scene.source_disks) if scene.gain_reference == "driven" else 0
    driven = np.array([sum(int(bit) for bit in case) + sources for case in measured_cases(scene)])
    return outputs / (inputs[:, None] * driven)


# ---- replicas ------------------------------------------------------------------------------------
JITTER = {"float64": 1e-10, "float32": 1e-6}  # default replica jitter in disk diameters, per dtype:
# well above the rounding of a position (float64: ~5e-16 D; float32, offsets: ~1e-7 D), and at most 1e-4
# of the drive amplitude (docs/chaos.md)
CHAOS_FACTOR = 1e3  # a case is chaotic when its replicas spread by more than this times `chaos_floor`


def jitter(m, scene: Scene, replicas: int, size: float, seed: int, first=0) -> np.ndarray:
    """Initial displacements `[G, R, N, 2]` (float64) of replicas `first, ..., first + R - 1` of each
    material (`Materials` validated for `scene`; `first`: an int, or one per material `[G]`), from the
    relaxed state.

    Every disk but the driven ones (inputs and sources) is displaced by normal noise of std
    `size * D` per component; replica 0 is never displaced. The noise of replica `r` of a material is
    drawn from `SeedSequence([seed, r, N, *key])` with the material's own key (`Materials.keys`: a
    binary genome's packed bits):
    the same material gets the same replicas wherever, and in whatever batch, it is evaluated, and a
    search can add replicas to a material later.
    """
    g, n = materials.require(m, scene).stiffness.shape
    first = np.broadcast_to(np.asarray(first, int), (g,))
    out = np.zeros((g, replicas, n, 2))
    driven = materials.ports(m, scene)
    for i, words in enumerate(m.keys):
        free = np.ones(n, bool)
        free[driven[i]] = False
        for j, r in enumerate(range(first[i], first[i] + replicas)):
            if r > 0:
                rng = np.random.default_rng(np.random.SeedSequence([seed, r, n, *words]))
                out[i, j, free] = rng.normal(0.0, size * scene.diameter, (int(free.sum()), 2))
    return out


def chaos_floor(scene: Scene, size: float | None = None) -> float:
    """The relative spread a regular case can show: the perturbation that replicas differ by, relative,
    `max(jitter, machine epsilon of the dtype)`, which a regular case answers linearly (`size`: the
    jitter, by default the dtype's `JITTER`)."""
    return max(JITTER[scene.dtype] if size is None else size, float(np.finfo(scene.dtype).eps))


class ReplicaSummary(NamedTuple):
    """Replica statistics of values `[..., R, *S]` (over the replica axis): `mean`, `std` (sample std,
    NaN for one replica) and `chaotic` (bool, or None for one replica) `[..., *S]`."""

    mean: np.ndarray
    std: np.ndarray
    chaotic: np.ndarray | None


def replica_summary(values: np.ndarray, axis: int, floor: float) -> ReplicaSummary:
    """Reduce replicas along `axis`. A value is chaotic when its replicas spread, relative to their mean,
    by more than `CHAOS_FACTOR * floor` (`chaos_floor`): beyond what the perturbation between replicas
    explains for a case that answers it linearly (docs/chaos.md measures the gap between the two)."""
    r = values.shape[axis]
    mean = values.mean(axis)
    if r == 1:
        return ReplicaSummary(mean, np.full(mean.shape, np.nan), None)
    std = values.std(axis, ddof=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        chaotic = ~(std <= CHAOS_FACTOR * floor * np.abs(mean))  # NaN (a blow-up) counts as chaotic
    return ReplicaSummary(mean, std, chaotic)


def gateness_sem(replica_gains: np.ndarray, gate) -> np.ndarray:
    """Standard error of `gateness` of the replica-mean gains, `[..., R, 2^n - 1] -> [...]` (NaN for R = 1).

    Delta method: with `f(m)` the gate-ness of the mean gains `m` and `C` the sample covariance of the
    driven cases over the replicas (the cases of one replica share its jitter, so they are paired),
    `sem^2 = grad f(m)^T C grad f(m) / R`.
    """
    r = replica_gains.shape[-2]
    if r == 1:
        return np.full(replica_gains.shape[:-2], np.nan)
    high = _high(gate, cases(arity(gate))[1:])
    m = replica_gains.mean(-2)
    hi = np.sum(np.where(high, m, 0), -1) / high.sum()
    lo = np.sum(np.where(~high, m, 0), -1) / (~high).sum()
    with np.errstate(divide="ignore", invalid="ignore"):
        grad = np.where(high, 1 / (high.sum() * lo[..., None]), -hi[..., None] / ((~high).sum() * lo[..., None] ** 2))
        d = replica_gains - m[..., None, :]
        cov = np.einsum("...ri,...rj->...ij", d, d) / (r - 1)
        return np.sqrt(np.einsum("...i,...ij,...j->...", grad, cov, grad) / r)
