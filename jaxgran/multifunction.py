"""Several truth tables at several frequencies in one material: the half adder and polycomputing.

Input case `"ab"` drives input disk `Scene.input_disks[0]` when `a == 1` and `input_disks[1]` when
`b == 1`. Two drives (SPEC.md section 9):

- `"superposed"` (the paper's description, default): an active input follows
  `amplitude * sum_f sin(w_f t)` over all the tones at once; one run per case, the output read at every
  tone. This is the half adder: carry at w1, sum at w2, from one run.
- `"sequential"`: each tone driven alone, from the relaxed state, one run per (tone, case); the
  authors' plots drove w1, a rest, then w2, which is this up to the transient left by the first segment.

An output is the output disk's x-displacement spectrum at the tone, `|DFT|/window` interpolated between
the two bins around it (SPEC.md section 5). Case `"00"` drives nothing: the material rests at its FIRE
minimum and its output is 0, so it is not simulated (`tests/test_multifunction.py` simulates it and
checks). How well a material computes `gate` at a tone is its contrast: the smallest output of the cases
that must read 1 over the largest of those that must read 0 (`> 1` separates them with a threshold).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from jaxgran import evaluation, gates, physics, spectra
from jaxgran.scene import Scene

CASES = ("00", "01", "10", "11")
DRIVES = ("superposed", "sequential")


class Response(NamedTuple):
    """Outputs of `G` genomes at `F` tones: `outputs [G, F, 4]` (cases `CASES`), and per genome
    `converged` (FIRE), `finite` (every run), `exact_fallback` (some run re-run with all pairs),
    `valid` (all of these and every output finite). `frequencies [F]`, `drive` as asked."""

    genomes: np.ndarray
    frequencies: np.ndarray
    drive: str
    outputs: np.ndarray
    converged: np.ndarray
    finite: np.ndarray
    exact_fallback: np.ndarray
    valid: np.ndarray


def _scene_with(scene: Scene, frequencies, drive: str) -> Scene:
    if drive not in DRIVES:
        raise ValueError(f"drive must be one of {DRIVES}, got {drive!r}")
    return scene if frequencies is None else scene.replace(frequencies=tuple(float(w) for w in frequencies))


def respond(genomes, scene: Scene | None = None, frequencies=None, drive: str = "superposed",
            n_devices: int | None = None) -> Response:
    """Relax every genome and read its output at each tone for the four input cases.

    Args:
      genomes: bits `[G, N]` or `[N]`, or strings of '0'/'1'.
      scene: the `Scene` (default the physical preset); its `frequencies` are the tones unless
        `frequencies` is given (validated as `Scene.frequencies`: inside the record's DFT range).
      drive: `"superposed"` or `"sequential"` (module docstring).
    """
    scene = _scene_with(Scene() if scene is None else scene, frequencies, drive)
    bits = evaluation.as_genomes(genomes, scene)
    relaxed, _ = evaluation.relax(bits, scene, n_devices)
    w, amplitudes, bin0, fraction = evaluation.drive_plan(scene, drive)
    runs = evaluation.drive(bits, relaxed.position, w, amplitudes, bin0, scene, n_devices)
    out = np.asarray(spectra.interpolate(runs.bins, fraction, scene.window))  # [G, R, T]
    g, f = len(bits), len(scene.frequencies)
    driven = np.moveaxis(out, 1, 2) if drive == "superposed" else out.reshape(g, f, len(gates.CASES))
    by_case = dict(zip(gates.CASES, np.moveaxis(driven, -1, 0)))
    outputs = np.stack([np.zeros((g, f)) if c == "00" else by_case[c] for c in CASES], axis=-1)
    finite = runs.finite.all(-1)
    valid = relaxed.converged & finite & np.isfinite(outputs).all((1, 2))
    return Response(bits, np.array(scene.frequencies), drive, outputs, relaxed.converged, finite,
                    runs.exact_fallback.any(-1), valid)


def contrast(outputs: np.ndarray, gate) -> np.ndarray:
    """min(outputs that must read 1) / max(outputs that must read 0) over the cases `CASES`, `[..., 4]`."""
    table = gates.truth_table(gate)
    high = np.array([table[c] == 1 for c in CASES])
    if high.all() or not high.any():
        raise ValueError(f"gate {gate!r} reads the same bit in every case; a contrast needs both")
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.min(outputs[..., high], axis=-1) / np.max(outputs[..., ~high], axis=-1)


def half_adder(response: Response) -> list[dict]:
    """The half adder read from a two-tone response: carry (AND) at the first tone, sum (XOR) at the
    second. One record per genome: `{"genome", "carry": {case: output}, "sum": {...},
    "carry_contrast", "sum_contrast", "valid"}`."""
    if len(response.frequencies) != 2:
        raise ValueError(f"a half adder reads two tones (carry, sum), got frequencies {response.frequencies}")
    records = []
    for genome, out, ok in zip(response.genomes, response.outputs, response.valid):
        records.append({
            "genome": "".join(map(str, genome)),
            "frequencies": {"carry": float(response.frequencies[0]), "sum": float(response.frequencies[1])},
            "drive": response.drive,
            "carry": dict(zip(CASES, map(float, out[0]))),
            "sum": dict(zip(CASES, map(float, out[1]))),
            "carry_contrast": float(contrast(out[0], "AND")),
            "sum_contrast": float(contrast(out[1], "XOR")),
            "valid": bool(ok),
        })
    return records


def traces(genome, scene: Scene | None = None, frequencies=None, drive: str = "superposed"):
    """The output disk's x displacement from rest over the recorded window, for one genome, all four
    cases simulated (00 included), all pairs computed. Returns `[T, 4, window]`: `T = 1` superposed,
    one per tone sequential."""
    scene = _scene_with(Scene() if scene is None else scene, frequencies, drive)
    bits = evaluation.as_genomes(genome, scene)[0]
    relaxed, _ = evaluation.relax(bits, scene)
    w, amplitudes, bin0, _ = evaluation.drive_plan(scene, drive, CASES)
    n_runs = len(w)
    r0 = np.repeat(relaxed.position[0][..., None], n_runs, -1)
    k = physics.stiffness(np.repeat(bits[:, None], n_runs, -1).astype(scene.dtype), scene)
    out = physics.drive_fn(scene.replace(candidate_shells=None), record=True)(r0, k, w.T, amplitudes.T, bin0.T)
    record = np.asarray(out.record) - relaxed.position[0][scene.output_disk, 0]  # [window, R]
    return record.T.reshape(-1, len(CASES), scene.window)
