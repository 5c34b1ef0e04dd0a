"""What a search maximises: one logic function per drive frequency (of the scene's inputs: two, or
more, e.g. the full adder's `("XOR3", "MAJ3")`), measured one of three ways.

- `measure="gain"` (the paper): each tone driven alone, one run per (tone, driven case), and the
  gain-ratio `measurement.gateness` of the function at its tone. `("AND", "XOR")` at `(7, 10)` are exactly the
  paper's AND-ness and XOR-ness.
- `measure="contrast"`: every tone superposed in one run per case (`multifunction`, the half adder's
  drive), and the output contrast of the function at its tone that separates every replica
  (`measurement.worst_contrast`: smallest 1-output of any replica over largest 0-output of any replica).
- `measure="error"` (GECCO 2023's polycomputing): each tone alone, every case (a scene with source
  disks), and minus the replica mean of each run's worst gate error over the cases
  (`measurement.gate_error_stats`: gains rounded to 2 decimals, as the authors do); an error may be 0.

Every driven case is run in replicas (`evaluation.evaluate`): `sample` measures replicas of genomes,
`score` turns the pooled replicas of each genome into objectives (gain: of the replica means, or their
one-sided lower confidence bound; contrast: the worst-replica contrast). Individuals that could not be
evaluated (FIRE did not converge, a run blew up or was not resolved by the float type, an objective
mean not finite, or for a ratio not positive) get `-inf` in every objective (`measurement.valid`).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import scipy.stats

from jaxgran import evaluation, measurement, multifunction
from jaxgran.scene import Scene

MEASURES = ("gain", "contrast", "error")


def lcb_quantile(level: float, replicas: int) -> float:
    """The one-sided Student-t quantile at `level` for `replicas - 1` degrees of freedom: the `t` of the
    lower confidence bound `mean - t * sem` of a mean of `replicas` normal samples."""
    if not 0.5 <= level < 1:
        raise ValueError(f"lcb_level must be a confidence level in [0.5, 1), got {level!r}")
    if replicas < 2:
        raise ValueError(f"a lower confidence bound needs replicas >= 2, got {replicas}")
    return float(scipy.stats.t.ppf(level, replicas - 1))


@dataclasses.dataclass(frozen=True)
class Objective:
    """`functions`: one gate (a `measurement.truth_table` name or table, of the scene's inputs) per entry
    of `Scene.frequencies`. A contrast compares every case, the all-zero one included: without source
    disks it drives nothing and reads 0, so a gate that needs 1 there (NAND) is refused by `check`; with
    them (GECCO 2023) it is measured like the others."""

    functions: tuple = ("AND", "XOR")
    measure: str = "gain"

    def __post_init__(self):
        if self.measure not in MEASURES:
            raise ValueError(f"measure must be one of {MEASURES}, got {self.measure!r}")
        if not self.functions:
            raise ValueError("functions must name at least one gate")
        for gate in self.functions:  # unknown gates and gates this measure cannot tell apart are refused
            if self.measure == "gain":
                measurement.gateness(np.ones(2 ** measurement.arity(gate) - 1), gate)
                continue
            if self.measure == "error":
                measurement.truth_table(gate)
                continue
            measurement.contrast(np.ones(2 ** measurement.arity(gate)), gate)

    @classmethod
    def paper(cls, scene: Scene) -> "Objective":
        """The paper's two gain ratios of the scene's inputs (`measurement.paper_gates`: AND and XOR of two,
        AND{n} and XOR{n} of n), at `Scene.frequencies[0]` and `[-1]`: what gradient-relaxed design, the
        random search and the search comparison optimise and confirm."""
        return cls(measurement.paper_gates(len(scene.input_disks)))

    def check(self, scene: Scene) -> None:
        if len(self.functions) != len(scene.frequencies):
            raise ValueError(f"functions {list(self.functions)} need one Scene.frequencies entry each, "
                             f"got frequencies {scene.frequencies}")
        for gate in self.functions:
            if measurement.arity(gate) != len(scene.input_disks):
                raise ValueError(f"gate {gate!r} has {measurement.arity(gate)} inputs, the scene "
                                 f"{len(scene.input_disks)} (Scene.input_disks {scene.input_disks})")
        if self.measure == "contrast":  # superposed tones: one amplitude for all, refused before any run
            measurement.drive_plan(scene, "superposed")
        for gate in self.functions if self.measure == "contrast" and not scene.source_disks else ():
            table = measurement.truth_table(gate)
            zero, *driven = measurement.cases(measurement.arity(gate))
            if table[zero] == 1 or all(table[c] == 1 for c in driven):
                raise ValueError(f"gate {gate!r} has no contrast to search for without source disks: the all-zero "
                                 "case (case 00 of two inputs) drives nothing and always reads 0, so a gate "
                                 "needing 1 there, or 0 only there, is fixed by it")
        if self.measure == "error" and not scene.source_disks:
            raise ValueError("measure 'error' reads all four cases: the scene needs source disks (case 00 "
                             "drives nothing without them)")

    def names(self, scene: Scene) -> list[str]:
        """Short names, `andness` ... for gains, `and_contrast` ... for contrasts, `minus_nand_error` ... for
        errors (`@w` where repeated)."""
        suffix = {"gain": "ness", "contrast": "_contrast", "error": "_error"}[self.measure]
        base = [("minus_" if self.measure == "error" else "") + g.lower() + suffix for g in self.functions]
        return [b + (f"@{w:g}" if base.count(b) > 1 else "") for b, w in zip(base, scene.frequencies)]

    def labels(self, scene: Scene) -> list[str]:
        """Axis labels: `AND-ness (w=7)`, `XOR contrast (w=10)`, `-worst NAND error (w=10)`."""
        if self.measure == "error":
            return [f"-worst {g} error (w={w:g})" for g, w in zip(self.functions, scene.frequencies)]
        kind = "-ness" if self.measure == "gain" else " contrast"
        return [f"{g}{kind} (w={w:g})" for g, w in zip(self.functions, scene.frequencies)]

    def sample(self, genomes: np.ndarray, scene: Scene, replicas: int | None = None, first_replica=0,
               seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """Replicas `first_replica, ...` of each material (binary genomes `[G, N]`, or `Materials`):
        `(values [G, R, F, K], sound [G])`, the gains (`K` the measured cases `measurement.case_names(K)`:
        the `2^n - 1` driven ones, all `2^n` with source disks) or the outputs (`K = 2^n`), and whether the simulation is sound (relaxed
        to a stable minimum, every run finite and resolved). Samples of one material from several calls
        may be pooled (`score`)."""
        self.check(scene)
        settings = dict(replicas=replicas, seed=seed, first_replica=first_replica)
        if self.measure in ("gain", "error"):
            out = evaluation.evaluate(genomes, scene, **settings)
            return out.replica_gains, out.sound
        out = multifunction.respond(genomes, scene, **settings)
        return out.replica_outputs, out.valid

    def score(self, values: np.ndarray, sound: np.ndarray,
              lcb_level: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Objectives and their standard errors `[G, M]` from replica samples `values [G, R, F, K]`.

        gain: the gate-ness of the replica-mean gains of the driven cases (`measurement.driven`: case 00
        left out where a scene with source disks measured it), standard error by the delta method (NaN for one
        replica); with `lcb_level`, the one-sided lower confidence bound at that level,
        `mean - t * sem` with `t` the Student-t quantile for `R - 1` degrees of freedom (12.7 at
        level 0.975 for 2 replicas, 1.96 for many), which may be 0 or less for a valid material.
        contrast: the worst-replica contrast, already a bound over the replicas (no standard error;
        `lcb_level` does not apply). error: minus the replica mean of the worst gate error, its standard
        error over the replicas. An individual that is not `sound`, or whose objectives are not finite
        (for a gain or a contrast: not positive), gets `-inf`.
        """
        if self.measure == "gain":
            driven = measurement.driven(values)
            f = np.stack([np.asarray(measurement.gateness(driven[:, :, i].mean(1), g))
                          for i, g in enumerate(self.functions)], -1)
            sem = np.stack([measurement.gateness_sem(driven[:, :, i], g) for i, g in enumerate(self.functions)], -1)
        elif self.measure == "error":
            stats = [measurement.gate_error_stats(values[:, :, i:i + 1], g) for i, g in enumerate(self.functions)]
            f = -np.concatenate([e.worst for e in stats], -1)
            sem = np.concatenate([e.worst_sem for e in stats], -1)
        else:
            f = np.stack([measurement.worst_contrast(values[:, :, i], g) for i, g in enumerate(self.functions)], -1)
            sem = np.full(f.shape, np.nan)
        ok = measurement.valid(sound, f, ratio=self.measure != "error")
        if lcb_level is not None and self.measure == "gain":
            f = f - lcb_quantile(lcb_level, values.shape[1]) * sem
            ok &= np.isfinite(f).all(-1)
        return np.where(ok[:, None], f, -np.inf), sem

    def __call__(self, genomes, scene: Scene, replicas: int | None = None, seed: int = 0) -> np.ndarray:
        """Objectives `[G, M]` of `genomes` (`[G, N]`, or `Materials`; `replicas` and `seed` as
        `evaluation.evaluate`), `-inf` in every column of an invalid individual."""
        return self.score(*self.sample(genomes, scene, replicas, seed=seed))[0]
