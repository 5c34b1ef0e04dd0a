"""Process-wide JAX settings that jaxgran needs, set only when asked: 64-bit floats and the CPU device count.

Importing jaxgran changes nothing. An entry point (the command line, the scripts under `experiments/` and
`benchmarks/`, the tests, the notebook) calls `configure()` first:

    import jaxgran
    jaxgran.configure()                  # float64 on, one JAX device per CPU core
    jaxgran.configure(cpu_devices=1)     # float64 on, one CPU device
    jaxgran.configure(x64=False)         # float32 only (every Scene must then be dtype="float32")

The CPU device count can only be chosen before JAX's backend starts (before the first computation,
`jax.devices()`, or an import of `jax_md`, which `jaxgran.evaluation` imports). Whether `jax` itself was
imported first does not matter. `require_dtype(scene)` is the check the simulation makes before it builds
arrays of a scene's float type: a float64 scene without 64-bit floats is an error, not a silent float32 run.
"""

from __future__ import annotations

import contextlib
import os
import re
import warnings

ENV_DEVICES = "JAXGRAN_CPU_DEVICES"
_FLAG = "--xla_force_host_platform_device_count"
_FLAG_RE = re.compile(re.escape(_FLAG) + r"=(\S*)")


def _core_count() -> int:
    """The cores this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def _positive_int(text: str, where: str) -> int:
    if not text.isdigit() or int(text) < 1:
        raise ValueError(f"{where} must be an integer >= 1, got {text!r}")
    return int(text)


def _backend_started() -> bool:
    from jax._src import xla_bridge  # jax has no public way to ask; this one exists in jax 0.4 to 0.10

    return xla_bridge.backends_are_initialized()


def requested_cpu_devices(cpu_devices: int | None = None) -> tuple[int, str]:
    """`(count, source)`: the CPU device count `configure` would set, and where it came from.

    In order: the argument; `JAXGRAN_CPU_DEVICES`; a `--xla_force_host_platform_device_count` already
    in `XLA_FLAGS`; the number of cores this process may run on.
    """
    if cpu_devices is not None:
        if isinstance(cpu_devices, bool) or not isinstance(cpu_devices, int) or cpu_devices < 1:
            raise ValueError(f"cpu_devices must be an integer >= 1, got {cpu_devices!r}")
        return cpu_devices, "argument"
    text = os.environ.get(ENV_DEVICES)
    if text is not None:
        return _positive_int(text, ENV_DEVICES), ENV_DEVICES
    found = _FLAG_RE.findall(os.environ.get("XLA_FLAGS", ""))
    if found:
        return _positive_int(found[-1], f"XLA_FLAGS {_FLAG}"), "XLA_FLAGS"
    return _core_count(), "cores"


def configure(x64: bool = True, cpu_devices: int | None = None) -> None:
    """Set the JAX options jaxgran relies on, for this process (and, through `XLA_FLAGS`, its children).

    Args:
      x64: turn JAX's 64-bit floats on (`jax_enable_x64`), as float64 scenes (the default) need; False
        turns them off (float32 scenes only). It can be changed at any time.
      cpu_devices: how many CPU devices JAX makes (`evaluate` splits a population over all of them).
        Default: `JAXGRAN_CPU_DEVICES` if set, else a count already in `XLA_FLAGS`, else one device per
        core. It is written to `XLA_FLAGS` (`--xla_force_host_platform_device_count`, replacing any
        count there) and to `jax_num_cpu_devices`.

    Raises:
      RuntimeError: JAX's backend has already started with another CPU device count, and the count was
        asked for (argument or `JAXGRAN_CPU_DEVICES`). When the count was not asked for, the running
        count is kept and a warning says so. Calling `configure` again with the same settings is harmless.
      ValueError: `cpu_devices` or `JAXGRAN_CPU_DEVICES` is not an integer >= 1.
    """
    count, source = requested_cpu_devices(cpu_devices)
    import jax

    if _backend_started():
        running = len(jax.devices("cpu"))
        if running != count:
            message = (f"JAX's backend has already started with {running} CPU device(s), so jaxgran cannot "
                       f"make {count} (from {source}): call jaxgran.configure() before anything starts JAX "
                       "(a computation, jax.devices(), or importing jax_md or jaxgran.evaluation), "
                       "e.g. right after `import jaxgran`")
            if source in ("argument", ENV_DEVICES):
                raise RuntimeError(message)
            warnings.warn(message + f"; running on {running}", RuntimeWarning, stacklevel=2)
    else:
        flags = _FLAG_RE.sub("", os.environ.get("XLA_FLAGS", "")).split()
        os.environ["XLA_FLAGS"] = " ".join(flags + [f"{_FLAG}={count}"])
        jax.config.update("jax_num_cpu_devices", count)
    jax.config.update("jax_enable_x64", bool(x64))


@contextlib.contextmanager
def children(cpu_devices: int, cores: set | None = None):
    """For the `with` block, the environment and CPU affinity that processes started in it inherit: JAX
    with `cpu_devices` CPU devices (`XLA_FLAGS`' count and `JAXGRAN_CPU_DEVICES`; a spawned child starts
    JAX as it imports jaxgran's modules, before its own code runs), pinned to `cores` (default this
    process's). This process's own are restored after; its running JAX is not touched."""
    count, _ = requested_cpu_devices(cpu_devices)
    saved, affinity = {k: os.environ.get(k) for k in ("XLA_FLAGS", ENV_DEVICES)}, os.sched_getaffinity(0)
    os.environ["XLA_FLAGS"] = " ".join(_FLAG_RE.sub("", saved["XLA_FLAGS"] or "").split() + [f"{_FLAG}={count}"])
    os.environ[ENV_DEVICES] = str(count)
    if cores is not None:
        os.sched_setaffinity(0, cores)
    try:
        yield
    finally:
        os.sched_setaffinity(0, affinity)
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def require_dtype(scene):
    """The JAX dtype of `scene.dtype` (a Scene, or a dtype name), after checking JAX can compute in it.

    Raises:
      RuntimeError: the dtype is 64-bit and JAX's 64-bit floats are off (JAX would silently compute
        in float32, and FIRE could never reach a float64 tolerance).
    """
    import jax
    import jax.numpy as jnp
    import numpy as np

    name = getattr(scene, "dtype", scene)
    if np.dtype(name).itemsize == 8 and not jax.config.jax_enable_x64:
        raise RuntimeError(f"this scene computes in {name}, but JAX's 64-bit floats are off: call "
                           "jaxgran.configure() first (it turns them on), or use dtype='float32'")
    return jnp.dtype(name)
