"""jaxgran: a differentiable, batched JAX simulator of granular metamaterials.

Importing jaxgran before JAX makes every CPU core a JAX device (unless `XLA_FLAGS` already sets
`--xla_force_host_platform_device_count`), so `evaluate` splits a population over all cores, and turns
on 64-bit floats (`Scene.dtype` picks float64 or float32 per scene). The environment variable
`JAXGRAN_CPU_DEVICES` (an integer >= 1) sets that device count instead of the core count, e.g. one device
per process for `jaxgran.cluster`.

`evaluate` and `Evaluation` load `jaxgran.evaluation` on first use: it imports jax_md, which starts JAX's
backend, and `jaxgran.cluster.initialize` has to come before that.
"""

import importlib
import os
import sys


def _cpu_devices() -> int:
    """`JAXGRAN_CPU_DEVICES` if set, else the cores this process may run on."""
    text = os.environ.get("JAXGRAN_CPU_DEVICES")
    if text is None:
        return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    if not text.isdigit() or int(text) < 1:
        raise ValueError(f"JAXGRAN_CPU_DEVICES must be an integer >= 1, got {text!r}")
    return int(text)


if "jax" not in sys.modules and "xla_force_host_platform_device_count" not in os.environ.get("XLA_FLAGS", ""):
    os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "")
                               + f" --xla_force_host_platform_device_count={_cpu_devices()}").strip()

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

from jaxgran.scene import PRESETS, Scene, fast, gecco2022, physical, preset  # noqa: E402

__all__ = ["Evaluation", "PRESETS", "Scene", "evaluate", "fast", "gecco2022", "physical", "preset"]


def __getattr__(name: str):
    """`Evaluation`, `evaluate` and the `evaluation` module, imported when first asked for."""
    if name in ("Evaluation", "evaluate", "evaluation"):
        evaluation = importlib.import_module("jaxgran.evaluation")
        return evaluation if name == "evaluation" else getattr(evaluation, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
