"""Several truth tables at several frequencies in one material: the half adder and polycomputing.

Inputs, outputs and contrasts are those of `jaxgran.measurement`. Two drives:

- `"superposed"` (the paper's description, default): an active input follows
  `amplitude * sum_f sin(w_f t)` over all the tones at once; one run per case, the output read at every
  tone. This is the half adder: carry at w1, sum at w2, from one run.
- `"sequential"`: each tone driven alone, from the relaxed state, one run per (tone, case); the
  authors' plots drove w1, a rest, then w2, which is this up to the transient left by the first segment.

A scene of `n` inputs has the `2^n` cases `measurement.cases(n)` (two inputs: 00, 01, 10, 11; three:
a full adder's eight). Without source disks the all-zero case drives nothing: the material rests at its
relaxed state and its output is 0, so it is not simulated (`tests/test_multifunction.py` simulates it
and checks); with sources
(GECCO 2023) it is run like the others. Every driven case is run `R` times
(replicas, `measurement.jitter`); outputs are replica means, and `measurement.worst_contrast` is the
contrast that separates every replica.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from jaxgran import evaluation, materials, measurement, physics
from jaxgran.measurement import cases
from jaxgran.scene import Scene


class Response(NamedTuple):
    """Outputs of `G` materials at `F` tones, `R` replicas: `replica_outputs [G, R, F, 2^n]` (every case
    of the scene's `n` inputs, `measurement.cases(n)`: `CASES` for two), their mean `outputs` and sample
    std `outputs_std [G, F, 2^n]` (NaN for one replica);
    `genomes` (int8 bits, or None unless every material is a binary genome at the scene's ports) and
    `materials`; per material `converged` (FIRE), `finite` (every run), `retried` (some run re-run over
    a wider table, `evaluation.wider_tables`), `valid` (converged to a stable minimum, every run finite
    and resolved, every output finite). `frequencies [F]`, `drive` as asked."""

    genomes: np.ndarray | None
    materials: materials.Materials
    frequencies: np.ndarray
    drive: str
    outputs: np.ndarray
    outputs_std: np.ndarray
    replica_outputs: np.ndarray
    converged: np.ndarray
    finite: np.ndarray
    retried: np.ndarray
    valid: np.ndarray


def _scene_with(scene: Scene, frequencies) -> Scene:
    return scene if frequencies is None else scene.replace(frequencies=tuple(float(w) for w in frequencies))


def respond(genomes, scene: Scene | None = None, frequencies=None, drive: str = "superposed",
            n_devices: int | None = None, replicas: int | None = None, jitter: float | None = None,
            seed: int = 0, first_replica=0) -> Response:
    """Relax every material and read its output at each tone for the four input cases.

    Args:
      genomes: `Materials`, or binary genomes: bits `[G, N]` or `[N]`, or strings of '0'/'1'.
      scene: the `Scene` (default the physical preset); its `frequencies` are the tones unless
        `frequencies` is given (validated as `Scene.frequencies`: inside the record's DFT range).
      drive: `"superposed"` or `"sequential"` (module docstring).
      replicas, jitter, seed, first_replica: as `evaluation.evaluate`.
    """
    scene = _scene_with(Scene() if scene is None else scene, frequencies)
    plan = measurement.drive_plan(scene, drive)
    replicas, jitter = evaluation.replica_settings(scene, replicas, jitter, seed)
    m = materials.validate(genomes, scene)
    relaxed, spectrum = evaluation.relax(m, scene, n_devices)
    out, runs = evaluation.replica_runs(m, relaxed.position, plan, scene, replicas, jitter, seed, n_devices,
                                        first_replica)
    g, f, c = len(m.stiffness), len(scene.frequencies), len(measurement.measured_cases(scene))
    # superposed: one run per case, read at every tone, [G, R, case, tone]; sequential: runs (tone, case)
    measured = out.swapaxes(2, 3) if drive == "superposed" else out.reshape(g, replicas, f, c)
    if scene.source_disks:
        per_case = measured
    else:  # the all-zero case reads 0
        per_case = np.concatenate([np.zeros(measured.shape[:-1] + (1,)), measured], axis=-1)
    stats = measurement.replica_summary(per_case, 1, measurement.chaos_floor(scene, jitter))
    finite = runs.finite.all(-1)
    valid = (measurement.sound(relaxed.converged, spectrum.minimum, finite, runs.resolved.all(-1))
             & np.isfinite(per_case).all((1, 2, 3)))
    return Response(m.bits, m, np.array(scene.frequencies), drive, stats.mean,
                    stats.std, per_case,
                    relaxed.converged, finite, runs.retried.any(-1), valid)


ADDERS = {2: ("AND", "XOR"), 3: ("MAJ3", "XOR3")}  # inputs -> (carry, sum): the half and the full adder


def adder(response: Response) -> list[dict]:
    """The adder read from a two-tone response: carry at the first tone, sum at the second; of two
    inputs the half adder (carry AND, sum XOR), of three the full adder (carry MAJ3, the majority; sum
    XOR3, the parity). One record per material: `{"genome"` (a binary genome's bits; any other material:
    `"stiffness"` and `"inputs"`, lists), `"frequencies", "drive", "replicas", "carry":
    {case: mean output}, "sum": {...}, "carry_std", "sum_std", "carry_contrast", "sum_contrast" (of the
    means), "carry_contrast_worst", "sum_contrast_worst" (separating every replica), "valid"}`."""
    if len(response.frequencies) != 2:
        raise ValueError(f"an adder reads two tones (carry, sum), got frequencies {response.frequencies}")
    n = int(np.log2(response.outputs.shape[-1]))
    if n not in ADDERS:
        raise ValueError(f"an adder has 2 inputs (half adder) or 3 (full adder), the scene has {n}")
    carry, total = ADDERS[n]
    m, records = response.materials, []
    for i in range(len(m.stiffness)):
        out, std, reps = response.outputs[i], response.outputs_std[i], response.replica_outputs[i]
        by_case = lambda v: dict(zip(cases(n), map(float, v)))
        records.append({
            **({"genome": "".join(map(str, response.genomes[i]))} if response.genomes is not None
               else {"stiffness": m.stiffness[i].tolist(), "inputs": m.inputs[i].tolist()}),
            "frequencies": {"carry": float(response.frequencies[0]), "sum": float(response.frequencies[1])},
            "drive": response.drive,
            "replicas": int(reps.shape[0]),
            "carry": by_case(out[0]),
            "sum": by_case(out[1]),
            "carry_std": by_case(std[0]),
            "sum_std": by_case(std[1]),
            "carry_contrast": float(measurement.contrast(out[0], carry)),
            "sum_contrast": float(measurement.contrast(out[1], total)),
            "carry_contrast_worst": float(measurement.worst_contrast(reps[:, 0], carry)),
            "sum_contrast_worst": float(measurement.worst_contrast(reps[:, 1], total)),
            "valid": bool(response.valid[i]),
        })
    return records


def traces(genome, scene: Scene | None = None, frequencies=None, drive: str = "superposed"):
    """The output disk's displacement from rest along the drive axis over the recorded window, for one
    material (`Materials` of one, or a binary genome), every case simulated (the all-zero one included), all pairs
    computed, no jitter. Returns `[T, 2^n, window]`: `T = 1` superposed, one per tone sequential."""
    scene = _scene_with(Scene() if scene is None else scene, frequencies)
    every = cases(len(scene.input_disks))
    plan = measurement.drive_plan(scene, drive, every)
    m = materials.validate(genome, scene)
    relaxed, _ = evaluation.relax(m, scene)
    n_runs = len(plan.w)
    r0 = np.repeat(relaxed.position[0][..., None], n_runs, -1)
    s = materials.fractions(m, scene)[0]
    k = physics.stiffness(np.repeat(s[:, None], n_runs, -1).astype(scene.dtype), scene)
    ports = np.repeat(materials.ports(m, scene)[0][:, None], n_runs, -1)
    mass = np.repeat(m.mass[0][:, None], n_runs, -1).astype(scene.dtype)
    out = physics.drive_fn(scene.replace(candidate_shells=None), record=True)(
        r0, k, *physics.batch_last((plan.w, plan.amplitudes, plan.bin0)), ports=ports, mass=mass)
    record = np.asarray(out.record) - relaxed.position[0][scene.output_disk, scene.axis]  # [window, R]
    return physics.batch_first(record).reshape(-1, len(every), scene.window)
