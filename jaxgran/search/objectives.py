"""What a search maximises: one logic function per drive frequency, measured one of two ways.

- `measure="gain"` (the paper): each tone driven alone, one run per (tone, driven case), and the
  gain-ratio `gates.gateness` of the function at its tone. `("AND", "XOR")` at `(7, 10)` are exactly the
  paper's AND-ness and XOR-ness.
- `measure="contrast"`: every tone superposed in one run per case (`multifunction`, the half adder's
  drive), and the output contrast of the function at its tone (smallest 1-output over largest 0-output).

Individuals that could not be evaluated (FIRE did not converge, a run blew up, an objective not finite
or not positive) get `-inf` in every objective.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from jaxgran import evaluation, gates, multifunction
from jaxgran.scene import Scene

MEASURES = ("gain", "contrast")


@dataclasses.dataclass(frozen=True)
class Objective:
    """`functions`: one gate (a `gates.TRUTH_TABLES` name) per entry of `Scene.frequencies`."""

    functions: tuple = ("AND", "XOR")
    measure: str = "gain"

    def __post_init__(self):
        if self.measure not in MEASURES:
            raise ValueError(f"measure must be one of {MEASURES}, got {self.measure!r}")
        if not self.functions:
            raise ValueError("functions must name at least one gate")
        for gate in self.functions:  # unknown gates and gates this measure cannot tell apart are refused
            if self.measure == "gain":
                gates.gateness(np.ones(3), gate)
                continue
            table = gates.truth_table(gate)
            if table["00"] == 1 or all(table[c] == 1 for c in gates.CASES):
                raise ValueError(f"gate {gate!r} has no contrast to search for: case 00 drives nothing and "
                                 "always reads 0, so a gate needing 1 there, or 0 only there, is fixed by it")

    def check(self, scene: Scene) -> None:
        if len(self.functions) != len(scene.frequencies):
            raise ValueError(f"functions {list(self.functions)} need one Scene.frequencies entry each, "
                             f"got frequencies {scene.frequencies}")

    def names(self, scene: Scene) -> list[str]:
        """Short names, `andness` ... for gains, `and_contrast` ... for contrasts (`@w` where repeated)."""
        base = [g.lower() + ("ness" if self.measure == "gain" else "_contrast") for g in self.functions]
        return [b + (f"@{w:g}" if base.count(b) > 1 else "") for b, w in zip(base, scene.frequencies)]

    def labels(self, scene: Scene) -> list[str]:
        """Axis labels: `AND-ness (w=7)`, `XOR contrast (w=10)`."""
        kind = "-ness" if self.measure == "gain" else " contrast"
        return [f"{g}{kind} (w={w:g})" for g, w in zip(self.functions, scene.frequencies)]

    def __call__(self, genomes: np.ndarray, scene: Scene) -> np.ndarray:
        """Objectives `[G, M]` of `genomes [G, N]`, `-inf` in every column of an invalid individual."""
        self.check(scene)
        if self.measure == "gain":
            out = evaluation.evaluate(genomes, scene)
            f = np.stack([np.asarray(gates.gateness(out.gains[:, i], g)) for i, g in enumerate(self.functions)], -1)
            ok = out.relaxation.converged & out.finite
        else:
            out = multifunction.respond(genomes, scene)
            f = np.stack([multifunction.contrast(out.outputs[:, i], g) for i, g in enumerate(self.functions)], -1)
            ok = out.valid
        ok = ok & np.isfinite(f).all(-1) & (f > 0).all(-1)
        return np.where(ok[:, None], f, -np.inf)
