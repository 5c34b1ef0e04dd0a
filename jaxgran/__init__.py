"""jaxgran: a differentiable, batched JAX simulator of granular metamaterials.

Importing jaxgran changes no global setting. Call `jaxgran.configure()` once, first, to turn on 64-bit
floats (float64 scenes, the default, need them) and to make one JAX CPU device per core (or
`JAXGRAN_CPU_DEVICES` of them), so that `evaluate` splits a population over all cores; see
`jaxgran.config`. The device count can only be chosen before JAX's backend starts.

`evaluate` and `Evaluation` load `jaxgran.evaluation` on first use: it imports jax_md, which starts JAX's
backend, so `configure()` and `jaxgran.cluster.initialize` have to come before that.
"""

import importlib
import importlib.metadata

from jaxgran.config import configure, require_dtype
from jaxgran.materials import Materials
from jaxgran.scene import (PRESETS, Scene, cgm2024, evoapps2022_mass, evoapps2022_stiffness, fast, gecco2022,
                           gecco2023, physical, preset)

try:
    __version__ = importlib.metadata.version("jaxgran")  # pyproject.toml's, as installed
except importlib.metadata.PackageNotFoundError:  # run from a checkout that is not installed
    __version__ = "unknown"

__all__ = ["Evaluation", "Materials", "PRESETS", "Scene", "cgm2024", "configure", "evaluate", "evoapps2022_mass",
           "evoapps2022_stiffness", "fast", "gecco2022", "gecco2023", "physical", "preset", "require_dtype"]


def __getattr__(name: str):
    """`Evaluation`, `evaluate` and the `evaluation` module, imported when first asked for."""
    if name in ("Evaluation", "evaluate", "evaluation"):
        evaluation = importlib.import_module("jaxgran.evaluation")
        return evaluation if name == "evaluation" else getattr(evaluation, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
