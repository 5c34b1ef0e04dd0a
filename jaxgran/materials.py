"""What `evaluate` simulates: a population of materials, each disk's stiffness and the two input ports.

A binary genome (the paper's: 1 = stiff, 0 = soft, the scene's input ports) is the special case of
`Materials` whose stiffnesses are `k_soft` or `k_stiff`; it is simulated exactly as before, bit for bit.
Continuous stiffnesses (GECCO 2023: per-disk stiffness in [1, 10]) and evolved ports are the general case.

The public entry points (`evaluate`, `relax`, `multifunction.respond`, the command line, the searches)
take binary genomes or `Materials` and convert them once, with `validate`, into a validated, immutable
`Materials`: float64 stiffness, int64 ports, the genomes' bits (or None), and one noise key per
material, fixed by the material alone. Everything below them (`evaluation.drive`, `replica_runs`,
`measurement.jitter`, `fractions`, `ports`) accepts only that (`require`).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from jaxgran.scene import Scene


class Materials(NamedTuple):
    """`G` materials: `stiffness [G, N]` (float64, each disk's, in `[Scene.k_soft, Scene.k_stiff]`) and
    `inputs [G, 2]` (int, the disks driven by input bits a and b: any two distinct disks but the output
    and the sources; None: the scene's `input_disks` for every material).

    Build one with these two; `validate` fills the rest, which says that it is validated:
    `bits`: int8 `[G, N]`, the binary genomes (given as genomes, or every material a binary genome at
    the scene's ports), else None; `keys`: one tuple of words per material that seeds its replicas'
    noise (`measurement.jitter`): a binary genome's packed bits, else its stiffnesses' float64 words
    and its ports, decided material by material, so never by the batch; `checked_for`: the scene facts
    it was validated against (`_facts`)."""

    stiffness: np.ndarray
    inputs: np.ndarray | None = None
    bits: np.ndarray | None = None
    keys: tuple | None = None
    checked_for: tuple | None = None


def _facts(scene: Scene) -> tuple:
    """What validation depends on: a `Materials` checked against one scene is valid on another with these."""
    return scene.n_disks, scene.k_soft, scene.k_stiff, tuple(scene.input_disks), tuple(scene.source_disks), \
        scene.output_disk


def _as_bits(genomes, scene: Scene) -> np.ndarray:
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


def _checked(stiffness, inputs, scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """Validated float64 stiffness `[G, N]` (from `[G, N]` or `[N]`) and int64 ports `[G, 2]` (from
    `[G, 2]`, `[2]` or None: the scene's)."""
    try:
        k = np.array(stiffness, np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"stiffness must be an array of numbers [G, {scene.n_disks}], got {stiffness!r:.80}") from None
    k = k[None] if k.ndim == 1 else k
    if k.ndim != 2 or k.shape[1] != scene.n_disks or not len(k):
        raise ValueError(f"stiffness must have shape [G, {scene.n_disks}] (one per disk, G >= 1), got {k.shape}")
    bad = ~(np.isfinite(k) & (k >= scene.k_soft) & (k <= scene.k_stiff))
    if bad.any():
        raise ValueError(f"stiffness must be finite and in [k_soft, k_stiff] = [{scene.k_soft:g}, "
                         f"{scene.k_stiff:g}], got {k[bad][:5].tolist()}")
    ports = np.asarray(scene.input_disks if inputs is None else inputs)
    if not np.issubdtype(ports.dtype, np.integer):
        raise ValueError(f"inputs must be integer disk indices, got {ports.dtype}")
    if ports.shape not in ((2,), (len(k), 2)):
        raise ValueError(f"inputs must have shape [2] or [G, 2] = [{len(k)}, 2], got {ports.shape}")
    ports = np.array(np.broadcast_to(ports, (len(k), 2)), np.int64)
    reserved = set(scene.source_disks) | {scene.output_disk}
    for a, b in ports:
        if a == b or {a, b} & reserved or not (0 <= a < scene.n_disks and 0 <= b < scene.n_disks):
            raise ValueError(f"inputs must be two distinct disks in [0, {scene.n_disks - 1}], neither the output "
                             f"({scene.output_disk}) nor a source {scene.source_disks}; got ({a}, {b})")
    return k, ports


def _frozen(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


def validate(population, scene: Scene) -> Materials:
    """The validated, immutable `Materials` of `population`: binary genomes (bits `[G, N]` or `[N]`, or
    strings of '0'/'1'; the scene's ports, each stiff disk `k_stiff`, each soft one `k_soft`), or
    `Materials`. One validated against this scene's facts comes back as it is, unchecked again.

    A material given by stiffness is a binary genome when each stiffness is `k_soft` or `k_stiff`
    (`k_soft < k_stiff`) and its ports are the scene's: its key is then its bits' (as if it had been
    given as bits), whatever the other materials of the batch are. At `k_soft == k_stiff` no bits can be
    read back from stiffness: such materials keep float keys and no bits (give bits to keep soft and
    stiff two materials of the pair table)."""
    if isinstance(population, Materials) and population.checked_for == _facts(scene):
        return population
    if isinstance(population, Materials):
        k, ports = _checked(population.stiffness, population.inputs, scene)
        at_ports = (ports == np.asarray(scene.input_disks)).all(1)
        if population.bits is not None:
            bits = _as_bits(population.bits, scene)
            if bits.shape != k.shape or not (at_ports.all() and (k == np.where(bits == 1, scene.k_stiff,
                                                                               scene.k_soft)).all()):
                raise ValueError("Materials.bits must be the genomes of its stiffness at the scene's ports")
            row_bits = list(bits)
        else:
            binary = at_ports & np.isin(k, (scene.k_soft, scene.k_stiff)).all(1) & (scene.k_soft < scene.k_stiff)
            row_bits = [(row == scene.k_stiff).astype(np.int8) if b else None for row, b in zip(k, binary)]
            bits = np.stack(row_bits) if binary.all() else None
    else:
        bits = _as_bits(population, scene)
        k = np.where(bits == 1, scene.k_stiff, scene.k_soft)
        ports = np.tile(np.asarray(scene.input_disks, np.int64), (len(bits), 1))
        row_bits = list(bits)
    keys = tuple(tuple(np.packbits(b.astype(np.uint8)).tolist()) if b is not None else
                 tuple(np.ascontiguousarray(row).view(np.uint32).tolist()) + tuple(int(p) for p in inputs)
                 for b, row, inputs in zip(row_bits, k, ports))
    return Materials(_frozen(k), _frozen(ports), None if bits is None else _frozen(bits), keys, _facts(scene))


def require(m, scene: Scene) -> Materials:
    """`m` itself, if it is a `Materials` validated against `scene`'s facts (`validate`); else a TypeError:
    the functions below the entry points take only that."""
    if not (isinstance(m, Materials) and m.checked_for == _facts(scene)):
        raise TypeError("expected Materials validated for this scene: convert genomes or Materials once with "
                        "jaxgran.materials.validate(population, scene)")
    return m


def fractions(m: Materials, scene: Scene) -> np.ndarray:
    """Each disk's stiffness fraction of the scene's range `[G, N]` (0: `k_soft`, 1: `k_stiff`), the
    variable of `physics.stiffness`: a binary genome's bits (so that soft and stiff stay two materials
    even where `k_soft == k_stiff`, as the pair table has it), else `(k - k_soft) / (k_stiff - k_soft)`
    (exact at both ends; 0 when the range is one value)."""
    require(m, scene)
    if m.bits is not None:
        return m.bits.astype(np.float64)
    span = scene.k_stiff - scene.k_soft
    return (m.stiffness - scene.k_soft) / (span if span > 0 else 1.0)


def ports(m: Materials, scene: Scene) -> np.ndarray:
    """Every driven disk of each material `[G, 2 + S]`: its inputs, then the scene's sources."""
    require(m, scene)
    return np.concatenate([m.inputs, np.tile(np.array(scene.source_disks, np.int64), (len(m.inputs), 1))], axis=1)
