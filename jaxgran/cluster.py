"""A population split over processes (hosts), each evaluating its share on its own devices.

    from jaxgran import cluster
    cluster.initialize("10.0.0.1:1234", num_processes=2, process_id=0)  # 1 on the other host
    result = cluster.evaluate(genomes, jaxgran.physical())             # the same genomes everywhere

`initialize` is `jax.distributed.initialize`; on CPU, JAX's default cross-process collectives (gloo,
`jax_cpu_collectives_implementation`) carry the gather. It must run before anything starts JAX's
backend: before any computation, `jax.devices()`, or an import of `jaxgran.evaluation` (jax_md starts
the backend when imported, so `jaxgran` imports it only when `evaluate` is first used).
Every process needs the same number of local devices (`JAXGRAN_CPU_DEVICES` on CPU, see `jaxgran`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import jax
import numpy as np
from jax.experimental import multihost_utils

from jaxgran import materials
from jaxgran.scene import Scene

if TYPE_CHECKING:
    from jaxgran.evaluation import Evaluation


def initialize(coordinator: str, num_processes: int, process_id: int) -> None:
    """Join the `num_processes` processes of one run, this one as `process_id`.

    Args:
      coordinator: `HOST:PORT` of process 0, where it serves the coordination service (all processes
        pass the same address).
      num_processes: how many processes take part, >= 1.
      process_id: this process's index in `[0, num_processes)`.
    """
    host, _, port = coordinator.rpartition(":")
    if not host or not port.isdigit():
        raise ValueError(f"coordinator must be HOST:PORT, got {coordinator!r}")
    if num_processes < 1:
        raise ValueError(f"num_processes must be >= 1, got {num_processes}")
    if not 0 <= process_id < num_processes:
        raise ValueError(f"process_id must be in [0, {num_processes - 1}], got {process_id}")
    jax.distributed.initialize(coordinator, num_processes, process_id)


def evaluate(genomes, scene: Scene | None = None, replicas: int | None = None, jitter: float | None = None,
             seed: int = 0) -> Evaluation:
    """`jaxgran.evaluate` of a population split over all processes; the whole `Evaluation` on each.

    Every process passes the same `genomes` (bits `[G, N]` or `[N]`, or '0'/'1' strings). The population
    is padded to `P * L` genomes (`P` processes, `L = ceil(G / P)`, padding repeats the first genome);
    process `p` evaluates rows `[p * L, (p + 1) * L)` on its local devices, and every leaf of the
    results, `[L, ...]` per process, is gathered to `[P * L, ...]` on all processes and cut back to
    `[G, ...]`. With one process this is `jaxgran.evaluate(genomes, scene)`. `replicas`, `jitter`,
    `seed`: as `jaxgran.evaluate` (a genome's replicas do not depend on the process that runs them).
    """
    from jaxgran import evaluation  # here, not at the top: importing it starts the backend

    if jax.device_count() != jax.process_count() * jax.local_device_count():
        raise ValueError(f"every process needs the same number of local devices; this one has "
                         f"{jax.local_device_count()} of {jax.device_count()} on {jax.process_count()} "
                         "processes (set JAXGRAN_CPU_DEVICES to the same value on every host)")
    scene = Scene() if scene is None else scene
    m = materials.validate(genomes, scene)
    if m.bits is None:
        raise ValueError("genomes must be binary genomes at the scene's ports (bits or '0'/'1' strings)")
    bits = m.bits
    n_processes, rank = jax.process_count(), jax.process_index()
    per_process = -(-len(bits) // n_processes)  # L = ceil(G / P)
    padded = np.concatenate([bits, np.repeat(bits[:1], n_processes * per_process - len(bits), axis=0)])
    mine = padded[rank * per_process:(rank + 1) * per_process]
    local = evaluation.evaluate(mine, scene, n_devices=jax.local_device_count(), replicas=replicas,
                                jitter=jitter, seed=seed)
    per_genome = local._replace(replicas=None, materials=None)  # every leaf left is per genome
    gathered = multihost_utils.process_allgather(per_genome, tiled=True)
    return jax.tree.map(lambda leaf: np.asarray(leaf)[:len(bits)], gathered)._replace(replicas=local.replicas,
                                                                                      materials=m)
