"""What `evaluate` simulates: a population of materials, each disk's stiffness and mass, and the two
input ports.

A binary genome (the paper's: 1 = stiff, 0 = soft, the scene's input ports; or, under
`Scene.genome="mass"`, the EvoApplications 2022 paper's: 1 = heavy, 0 = light) is the special case of
`Materials` whose stiffnesses are `k_soft` or `k_stiff` (masses `mass` or `mass_heavy`); it is
simulated exactly as before, bit for bit.
Continuous stiffnesses (GECCO 2023: per-disk stiffness in [1, 10]) and evolved ports are the general case.

The public entry points (`evaluate`, `relax`, `multifunction.respond`, the command line, the searches)
take binary genomes or `Materials` and convert them once, with `validate`, into a validated, immutable
`Materials`: float64 stiffness and masses, int64 ports, the genomes' bits (or None), and one noise key per
material, fixed by the material alone. Everything below them (`evaluation.drive`, `replica_runs`,
`measurement.jitter`, `fractions`, `ports`) accepts only that (`require`).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from jaxgran.scene import Scene


class Materials(NamedTuple):
    """`G` materials: `stiffness [G, N]` (float64, each disk's, in `[Scene.k_soft, Scene.k_stiff]`),
    `inputs [G, n]` (int, the disks driven by the `n` input bits, `n = len(Scene.input_disks)`, two by
    default: any distinct disks but the output and the sources; None: the scene's `input_disks` for
    every material) and `mass [G, N]` (float64, each
    disk's, at least `Scene.mass`, the lightest the time step is checked for; None: `Scene.mass` for
    every disk).

    Build one with these three; `validate` fills the rest, which says that it is validated:
    `bits`: int8 `[G, N]`, the binary genomes (given as genomes, or every material a binary genome of
    the scene's `genome` kind at its ports), else None; `keys`: one tuple of words per material that
    seeds its replicas' noise (`measurement.jitter`): a binary genome's packed bits, else its
    stiffnesses' float64 words (then its masses', where any differs from `Scene.mass`) and its ports,
    decided material by material, so never by the batch; `checked_for`: the scene facts it was
    validated against (`_facts`)."""

    stiffness: np.ndarray
    inputs: np.ndarray | None = None
    mass: np.ndarray | None = None
    bits: np.ndarray | None = None
    keys: tuple | None = None
    checked_for: tuple | None = None


def _facts(scene: Scene) -> tuple:
    """What validation depends on: a `Materials` checked against one scene is valid on another with these."""
    return scene.n_disks, scene.k_soft, scene.k_stiff, scene.mass, scene.mass_heavy, scene.genome, \
        tuple(scene.input_disks), tuple(scene.source_disks), scene.output_disk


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
        raise ValueError(f"genomes must hold bits 0 ({_BIT_NAMES[scene.genome][0]}) or 1 "
                         f"({_BIT_NAMES[scene.genome][1]}) only, got values "
                         f"{sorted(set(np.unique(bits).tolist()) - {0, 1})[:5]}")
    return bits.astype(np.int8)


_BIT_NAMES = {"stiffness": ("soft", "stiff"), "mass": ("light", "heavy")}


def _numbers(values, name: str, shape: tuple | None, scene: Scene) -> np.ndarray:
    """float64 `[G, N]` from `values` `[G, N]` or `[N]` (of `shape` when given), or a ValueError naming `name`."""
    try:
        a = np.array(values, np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an array of numbers [G, {scene.n_disks}], got {values!r:.80}") from None
    a = a[None] if a.ndim == 1 else a
    if a.ndim != 2 or a.shape[1] != scene.n_disks or not len(a) or (shape is not None and a.shape != shape):
        want = f"{list(shape)}, as stiffness" if shape is not None else f"[G, {scene.n_disks}] (one per disk, G >= 1)"
        raise ValueError(f"{name} must have shape {want}, got {a.shape}")
    return a


def _checked(stiffness, inputs, mass, scene: Scene) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Validated float64 stiffness `[G, N]` (from `[G, N]` or `[N]`), int64 ports `[G, n]` (from
    `[G, n]`, `[n]` or None: the scene's) and float64 masses `[G, N]` (None: the scene's `mass`)."""
    k = _numbers(stiffness, "stiffness", None, scene)
    bad = ~(np.isfinite(k) & (k >= scene.k_soft) & (k <= scene.k_stiff))
    if bad.any():
        raise ValueError(f"stiffness must be finite and in [k_soft, k_stiff] = [{scene.k_soft:g}, "
                         f"{scene.k_stiff:g}] (its fraction K = (k - k_soft)/(k_stiff - k_soft) in [0, 1]), got "
                         f"{k[bad][:5].tolist()}")
    m = np.full(k.shape, scene.mass) if mass is None else _numbers(mass, "mass", k.shape, scene)
    bad = ~(np.isfinite(m) & (m >= scene.mass))
    if bad.any():
        raise ValueError(f"mass must be finite and >= Scene.mass = {scene.mass:g} (the lightest disk, which the "
                         f"time step is checked for), got {m[bad][:5].tolist()}")
    ports = np.asarray(scene.input_disks if inputs is None else inputs)
    if not np.issubdtype(ports.dtype, np.integer):
        raise ValueError(f"inputs must be integer disk indices, got {ports.dtype}")
    n = len(scene.input_disks)
    if ports.shape not in ((n,), (len(k), n)):
        raise ValueError(f"inputs must have shape [{n}] or [G, {n}] = [{len(k)}, {n}] (the scene's {n} inputs), "
                         f"got {ports.shape}")
    ports = np.array(np.broadcast_to(ports, (len(k), n)), np.int64)
    reserved = set(scene.source_disks) | {scene.output_disk}
    for row in ports:
        if len(set(row.tolist())) < n or set(row.tolist()) & reserved or not ((0 <= row) & (row < scene.n_disks)).all():
            raise ValueError(f"inputs must be {n} distinct disks in [0, {scene.n_disks - 1}], neither the output "
                             f"({scene.output_disk}) nor a source {scene.source_disks}; got {tuple(row.tolist())}")
    return k, ports, m


def _of_bits(bits: np.ndarray, scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """The stiffness and masses `[G, N]` of binary genomes of the scene's `genome` kind."""
    if scene.genome == "mass":
        return np.full(bits.shape, scene.k_soft), np.where(bits == 1, scene.mass_heavy, scene.mass)
    return np.where(bits == 1, scene.k_stiff, scene.k_soft), np.full(bits.shape, scene.mass)


def _read_bits(k: np.ndarray, m: np.ndarray, scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """Which rows of stiffness `k` and masses `m` are binary genomes of the scene's kind, and their bits."""
    if scene.genome == "mass":
        binary = (k == scene.k_soft).all(1) & np.isin(m, (scene.mass, scene.mass_heavy)).all(1) \
            & (scene.mass < scene.mass_heavy)
        return binary, (m == scene.mass_heavy).astype(np.int8)
    binary = np.isin(k, (scene.k_soft, scene.k_stiff)).all(1) & (m == scene.mass).all(1) \
        & (scene.k_soft < scene.k_stiff)
    return binary, (k == scene.k_stiff).astype(np.int8)


def _frozen(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


def validate(population, scene: Scene) -> Materials:
    """The validated, immutable `Materials` of `population`: binary genomes (bits `[G, N]` or `[N]`, or
    strings of '0'/'1'; the scene's ports; under `Scene.genome="stiffness"` each stiff disk `k_stiff`,
    each soft one `k_soft`, every mass `Scene.mass`; under "mass" each heavy disk `mass_heavy`, each light
    one `mass`, every stiffness `k_soft`), or `Materials`. One validated against this scene's facts comes
    back as it is, unchecked again.

    A material given by stiffness and masses is a binary genome when they are what some bits give and
    its ports are the scene's (`_read_bits`): its key is then its bits' (as if it had been given as
    bits), whatever the other materials of the batch are. Where the scene's two values of its genome
    are one (`k_soft == k_stiff`, or `mass == mass_heavy`) no bits can be read back: such materials keep
    float keys and no bits (give bits to keep soft and stiff two materials of the pair table)."""
    if isinstance(population, Materials) and population.checked_for == _facts(scene):
        return population
    if isinstance(population, Materials):
        k, ports, m = _checked(population.stiffness, population.inputs, population.mass, scene)
        at_ports = (ports == np.asarray(scene.input_disks)).all(1)
        if population.bits is not None:
            bits = _as_bits(population.bits, scene)
            if bits.shape != k.shape or not at_ports.all() or any(
                    (given != want).any() for given, want in zip((k, m), _of_bits(bits, scene))):
                raise ValueError(f"Materials.bits must be the genomes of its stiffness and mass at the scene's "
                                 f"ports (Scene.genome={scene.genome!r})")
            row_bits = list(bits)
        else:
            binary, read = _read_bits(k, m, scene)
            binary &= at_ports
            row_bits = [row if b else None for row, b in zip(read, binary)]
            bits = read if binary.all() else None
    else:
        bits = _as_bits(population, scene)
        k, m = _of_bits(bits, scene)
        ports = np.tile(np.asarray(scene.input_disks, np.int64), (len(bits), 1))
        row_bits = list(bits)
    words = lambda a: tuple(np.ascontiguousarray(a).view(np.uint32).tolist())
    keys = tuple(tuple(np.packbits(b.astype(np.uint8)).tolist()) if b is not None else
                 words(row) + (words(masses) if (masses != scene.mass).any() else ()) + tuple(int(p) for p in inputs)
                 for b, row, masses, inputs in zip(row_bits, k, m, ports))
    return Materials(_frozen(k), _frozen(ports), _frozen(m), None if bits is None else _frozen(bits), keys,
                     _facts(scene))


def require(m, scene: Scene) -> Materials:
    """`m` itself, if it is a `Materials` validated against `scene`'s facts (`validate`); else a TypeError:
    the functions below the entry points take only that."""
    if not (isinstance(m, Materials) and m.checked_for == _facts(scene)):
        raise TypeError("expected Materials validated for this scene: convert genomes or Materials once with "
                        "jaxgran.materials.validate(population, scene)")
    return m


def fractions(m: Materials, scene: Scene) -> np.ndarray:
    """Each disk's stiffness fraction of the scene's range `[G, N]` (0: `k_soft`, 1: `k_stiff`), the
    variable of `physics.stiffness`: a binary stiffness genome's bits (so that soft and stiff stay two
    materials even where `k_soft == k_stiff`, as the pair table has it), else
    `(k - k_soft) / (k_stiff - k_soft)` (exact at both ends; 0 when the range is one value, as for every
    mass genome: one stiffness, every pair `k_soft`)."""
    require(m, scene)
    if m.bits is not None and scene.genome == "stiffness":
        return m.bits.astype(np.float64)
    span = scene.k_stiff - scene.k_soft
    return (m.stiffness - scene.k_soft) / (span if span > 0 else 1.0)


def ports(m: Materials, scene: Scene) -> np.ndarray:
    """Every driven disk of each material `[G, 2 + S]`: its inputs, then the scene's sources."""
    require(m, scene)
    return np.concatenate([m.inputs, np.tile(np.array(scene.source_disks, np.int64), (len(m.inputs), 1))], axis=1)
