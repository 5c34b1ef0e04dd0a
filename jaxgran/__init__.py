"""jaxgran: a differentiable, batched JAX simulator of granular metamaterials.

Importing jaxgran before JAX makes every CPU core a JAX device (unless `XLA_FLAGS` already sets
`--xla_force_host_platform_device_count`), so `evaluate` splits a population over all cores, and turns
on 64-bit floats (`Scene.dtype` picks float64 or float32 per scene).
"""

import os
import sys

if "jax" not in sys.modules and "xla_force_host_platform_device_count" not in os.environ.get("XLA_FLAGS", ""):
    _cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "")
                               + f" --xla_force_host_platform_device_count={_cores}").strip()

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

from jaxgran.evaluation import Evaluation, evaluate  # noqa: E402
from jaxgran.scene import PRESETS, Scene, gecco2022, physical, preset  # noqa: E402

__all__ = ["Evaluation", "PRESETS", "Scene", "evaluate", "gecco2022", "physical", "preset"]
