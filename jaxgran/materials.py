"""What `evaluate` simulates: a population of materials, each disk's stiffness and the two input ports.

A binary genome (the paper's: 1 = stiff, 0 = soft, the scene's input ports) is the special case of
`Materials` whose stiffnesses are `k_soft` or `k_stiff`; it is simulated exactly as before, bit for bit.
Continuous stiffnesses (GECCO 2023: per-disk stiffness in [1, 10]) and evolved ports are the general case.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from jaxgran.scene import Scene


class Materials(NamedTuple):
    """`G` materials: `stiffness [G, N]` (float64, each disk's, in `[Scene.k_soft, Scene.k_stiff]`) and
    `inputs [G, 2]` (int, the disks driven by input bits a and b: any two distinct disks but the output
    and the sources)."""

    stiffness: np.ndarray
    inputs: np.ndarray


def as_genomes(genomes, scene: Scene) -> np.ndarray:
    """Validated int8 `[G, N]` from bits `[G, N]` or `[N]`, or strings of '0'/'1'."""
    if isinstance(genomes, str) or (isinstance(genomes, (list, tuple)) and genomes
                                    and isinstance(genomes[0], str)):
        genomes = [genomes] if isinstance(genomes, str) else list(genomes)
        for g in genomes:
            if len(g) != scene.n_disks or set(g) - {"0", "1"}:
                raise ValueError(f"genome {g!r} must be {scene.n_disks} characters, each '0' or '1'")
        genomes = [[int(c) for c in g] for g in genomes]
    bits = np.asarray(genomes)
    if bits.ndim == 1:
        bits = bits[None]
    if bits.ndim != 2 or bits.shape[1] != scene.n_disks:
        raise ValueError(f"genomes must have shape [G, {scene.n_disks}] (one bit per disk), got {bits.shape}")
    if bits.shape[0] == 0:
        raise ValueError("genomes must hold at least one genome")
    if not np.isin(bits, (0, 1)).all():
        raise ValueError("genomes must hold bits 0 (soft) or 1 (stiff) only, got values "
                         f"{sorted(set(np.unique(bits).tolist()) - {0, 1})[:5]}")
    return bits.astype(np.int8)


def from_stiffness(stiffness, scene: Scene, inputs=None) -> Materials:
    """Validated `Materials` from stiffnesses `[G, N]` or `[N]` and `inputs [G, 2]` or `[2]` (default the
    scene's `input_disks` for every material)."""
    k = np.asarray(stiffness, np.float64)
    k = k[None] if k.ndim == 1 else k
    if k.ndim != 2 or k.shape[1] != scene.n_disks or not len(k):
        raise ValueError(f"stiffness must have shape [G, {scene.n_disks}] (one per disk, G >= 1), got {k.shape}")
    bad = ~(np.isfinite(k) & (k >= scene.k_soft) & (k <= scene.k_stiff))
    if bad.any():
        raise ValueError(f"stiffness must be finite and in [k_soft, k_stiff] = [{scene.k_soft:g}, "
                         f"{scene.k_stiff:g}], got {k[bad][:5].tolist()}")
    ports = np.broadcast_to(np.asarray(scene.input_disks if inputs is None else inputs), (len(k), 2))
    if not np.issubdtype(ports.dtype, np.integer):
        raise ValueError(f"inputs must be integer disk indices, got {ports.dtype}")
    reserved = set(scene.source_disks) | {scene.output_disk}
    for a, b in ports:
        if a == b or {a, b} & reserved or not (0 <= a < scene.n_disks and 0 <= b < scene.n_disks):
            raise ValueError(f"inputs must be two distinct disks in [0, {scene.n_disks - 1}], neither the output "
                             f"({scene.output_disk}) nor a source {scene.source_disks}; got ({a}, {b})")
    return Materials(k, np.array(ports, np.int64))


def as_materials(population, scene: Scene) -> Materials:
    """`Materials` as given (validated), or the binary genomes `population` (`as_genomes`) with the scene's
    ports: each stiff disk `k_stiff`, each soft one `k_soft`."""
    if isinstance(population, Materials):
        return from_stiffness(population.stiffness, scene, population.inputs)
    bits = as_genomes(population, scene)
    return Materials(np.where(bits == 1, scene.k_stiff, scene.k_soft), np.tile(scene.input_disks, (len(bits), 1)))


def fractions(population, scene: Scene) -> np.ndarray:
    """Each disk's stiffness fraction of the scene's range `[G, N]` (0: `k_soft`, 1: `k_stiff`), the
    variable of `physics.stiffness`: a binary genome's bits (so that soft and stiff stay two materials
    even where `k_soft == k_stiff`, as the pair table has it), or of `Materials`, `(k - k_soft) /
    (k_stiff - k_soft)` (exact at both ends; 0 when the range is one value)."""
    if not isinstance(population, Materials):
        return as_genomes(population, scene).astype(np.float64)
    span = scene.k_stiff - scene.k_soft
    return (population.stiffness - scene.k_soft) / (span if span > 0 else 1.0)


def binary_genomes(population, scene: Scene) -> np.ndarray | None:
    """int8 bits `[G, N]`: the genomes given, or of `Materials` when every one is a binary genome at the
    scene's ports; else None."""
    if not isinstance(population, Materials):
        return as_genomes(population, scene)
    binary = np.isin(population.stiffness, (scene.k_soft, scene.k_stiff)).all()
    if not binary or not (population.inputs == np.asarray(scene.input_disks)).all():
        return None
    return (population.stiffness == scene.k_stiff).astype(np.int8)


def ports(m: Materials, scene: Scene) -> np.ndarray:
    """Every driven disk of each material `[G, 2 + S]`: its inputs, then the scene's sources."""
    return np.concatenate([m.inputs, np.tile(np.array(scene.source_disks, np.int64), (len(m.inputs), 1))], axis=1)


def keys(population, scene: Scene) -> list[list[int]]:
    """Words that name each material (its replicas' noise is seeded by them): a binary genome at the
    scene's ports, its packed bits (the paper's search); otherwise its stiffnesses' float64 words and
    its ports."""
    bits = binary_genomes(population, scene)
    if bits is not None:
        return [np.packbits(b.astype(np.uint8)).tolist() for b in bits]
    return [np.ascontiguousarray(k).view(np.uint32).tolist() + [int(p) for p in inputs]
            for k, inputs in zip(population.stiffness, population.inputs)]
