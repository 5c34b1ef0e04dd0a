"""The one configuration object of jaxgran: a frozen, validated `Scene`.

A `Scene` holds every constant of the simulated experiment (geometry, contact law, driven protocol,
FIRE relaxation, contact model and float type). Its defaults are the values measured on the authors'
simulator (docs/protocol.md). Derived quantities (disk diameter, box, time step, DFT bins) are
properties, so a Scene is fully described by its fields and is hashable: it is the static argument of
every jitted function.

Presets are functions returning Scenes: `physical()` (the default, no contact is ever missed),
`gecco2022()` (the authors' Verlet lists, emulated exactly, so that the paper's numbers reproduce) and
`gecco2023()` (the same authors' polycomputing simulator: continuous stiffness, a source disk) and
`cgm2024()` (their gradient paper's crystal: 105 disks in a box, Hertzian contacts). What
each preset measures, and how it was checked: docs/protocol.md. The command line's `--set FIELD=VALUE`
is read in `jaxgran.cli`.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Optional

import numpy as np

# Largest number of equal disks that can touch one disk in 2-D (the kissing number), plus one wall:
# the Gershgorin bound on the stiffest row of the dynamical matrix uses it.
_MAX_CONTACTS = 7

CONTACT_MODELS = ("physical", "gecco2022")
FIRE_TOLERANCE_RULES = ("per_disk", "sum")  # `Scene.fire_tolerance_rule`
DTYPES = ("float64", "float32")
PAIR_RULES = ("table", "authors", "harmonic")
DRIVE_AXES = ("x", "y")
GAIN_REFERENCES = ("inputs", "driven")
GENOMES = ("stiffness", "mass")  # what a binary genome's bits set: `Scene.genome`
RELAXATIONS = ("fire", "steepest_descent")  # `Scene.relaxation`
SPECTRA = ("auto", "full", "minimum")  # `Scene.spectrum`: what `spectra.spectrum` computes at a relaxed state
LATTICES = ("periodic", "boxed")  # `Scene.lattice`


@dataclasses.dataclass(frozen=True)
class Scene:
    """Every constant of one simulated experiment.

    Geometry: a hexagonal lattice of spacing `d0` and `rows` rows, numbered row by row from the bottom;
    `lattice="periodic"` (the 2022 paper's): `cols` disks per row, periodic in x, between flat walls in
    y; "boxed" (CGM-Torch's): rows of `cols` and `cols - 1` disks in turn, the first at `x = d0/2`, in a
    box with flat walls on all four sides. All disks share one diameter `D = d0*sqrt(1 + dphi/phi0)`
    (see `diameter`).
    Contacts: `U = (k/alpha)*(1 - r/D)^alpha` for `r < D` (`alpha = contact_exponent`: 2, harmonic, by
    default; 2.5, Hertzian), `k` from the pair table (`k_soft`, `k_stiff`, `k_mixed`, default
    `k_soft*k_stiff/(k_soft+k_stiff)`); walls act as a disk's mirror image, of the disk's own
    stiffness, or of `wall_stiffness` for every disk when it is set.
    Materials: each disk has a stiffness in `[k_soft, k_stiff]` and a mass of at least `mass` (a binary
    genome, `genome="stiffness"`: `k_soft` or `k_stiff`, every disk of mass `mass`; `genome="mass"`, the
    EvoApplications 2022 mass contrast: `mass` or `mass_heavy`, one stiffness `k_soft == k_stiff`);
    `pair_rule` gives a pair's: "table", the bilinear extension of the 2x2 table in the disks' stiffness
    fractions (exact at binary disks); "authors", the GECCO 2023 rule (`k` for equal disks, in series
    `k_i k_j/(k_i + k_j)` for unequal ones: the table at binary disks when `k_mixed` is None);
    "harmonic", `2 k_i k_j/(k_i + k_j)` (smooth, `k` for equal disks); under "authors", two disks are
    equal when their stiffnesses differ by less than `pair_tolerance` (0: exactly equal, GECCO 2023's;
    CGM-Torch's 1e-3). A disk meets a wall with its own.
    Driven runs: velocity Verlet with time step `dt` (default `D/40`) for `steps` steps, `a = F/m`, linear
    drag `drag` (force `-drag*v`), each disk tethered to its rest position by an on-site spring of
    force `-tether*u/(D/2)^2` at displacement `u` (`tether=0`: none, the 2022 paper; 1: the
    EvoApplications mass model, their `Force_FixedPos_YFixed_calc`), inputs `input_disks` (two or more:
    the default ports; a material may bring its own) driven as
    `amplitude*sin(w*t)` along `drive_axis` for each `w` in `frequencies` (angular frequencies; one
    amplitude per frequency in `tone_amplitudes`, when given), the `source_disks` driven alike in every
    case (case 00 included), every driven disk held at rest when off and in the other axis; the output
    disk's motion along `drive_axis` recorded from step `record_start` on. Gains: the output's spectrum
    over the input spectrum times the number of driven inputs (`gain_reference="inputs"`, the paper's),
    or over the sum of the spectra of every driven disk, sources included ("driven", GECCO 2023's).
    Relaxation: FIRE with the authors' parameters (`fire_dt0` default `0.01*D*sqrt(10/11)` at their
    stiffnesses, scaled by `sqrt(10/k_max)`, see `fire_dt_initial`; `dt_max`, `dt_min` as ratios of it);
    converged when the L1 norm of all force components is below `fire_tol`: `fire_tolerance`, by default
    the authors' 1e-11 on their 30 disks scaled by the dtype's machine epsilon, by `k_max/10` and (rule
    "per_disk") by `n_disks/30` (1e-11 in float64, 5.4e-3 in float32, at the authors' sheet and
    stiffnesses); `fire_tolerance_rule="sum"` keeps 1e-11 for the whole sheet at any size.
    `relaxation="steepest_descent"` relaxes by the EvoApplications mass model's steepest descent instead
    (`x += descent_rate*F/m*dt`, `dt = D/40`, at most `descent_steps` steps, to the same tolerance).
    `contact_model`: "physical" never misses a contact; "gecco2022" emulates the authors' lists.
    `candidate_shells`: in the physical model, the driven runs compute only the pairs of lattice sites
    at most this many neighbour shells apart, and prove every `guard_interval` steps, from the largest
    displacements, that no other pair came into contact; runs that cannot be proven are re-run with
    all pairs. `None` computes all pairs in every run (the exact path, slower).
    Spectrum at each relaxed state (`spectra.spectrum`): `spectrum="full"` computes its eigenfrequencies
    (the band gap above `spectrum_cutoff`, and the check that the state is a minimum, read from them);
    `"minimum"` only the check, by a banded Cholesky factorisation (`spectra.is_minimum`: the same rule,
    linear in the disks for a fixed sheet width), eigenfrequencies and band gap NaN; `"auto"` (default):
    "full" below `spectra.BANDED_FROM` degrees of freedom (256 disks; the paper's sheet), "minimum" from there.
    """

    rows: int = 5
    cols: int = 6
    lattice: str = "periodic"
    d0: float = 0.1
    dphi: float = 0.1
    k_soft: float = 1.0
    k_stiff: float = 10.0
    k_mixed: Optional[float] = None
    wall_stiffness: Optional[float] = None
    contact_exponent: float = 2.0
    mass: float = 1.0
    mass_heavy: float = 10.0
    genome: str = "stiffness"
    tether: float = 0.0
    drag: float = 1.0
    dt: Optional[float] = None
    steps: int = 10_000
    record_start: int = 5_000
    amplitude: float = 0.01
    frequencies: tuple = (7.0, 10.0)
    input_disks: tuple = (2, 4)
    output_disk: int = 27
    source_disks: tuple = ()
    drive_axis: str = "x"
    tone_amplitudes: Optional[tuple] = None
    gain_reference: str = "inputs"
    pair_rule: str = "table"
    pair_tolerance: float = 0.0
    contact_model: str = "physical"
    candidate_shells: Optional[int] = 1
    guard_interval: int = 10
    verlet_cutoff: float = 1.2
    verlet_skin: float = 0.2
    dtype: str = "float64"
    fire_dt0: Optional[float] = None
    fire_dt_max_ratio: float = 10.0
    fire_dt_min_ratio: float = 0.05
    fire_n_delay: int = 20
    fire_f_inc: float = 1.1
    fire_f_dec: float = 0.5
    fire_alpha_start: float = 0.15
    fire_f_alpha: float = 0.99
    fire_tolerance: Optional[float] = None
    fire_tolerance_rule: str = "per_disk"
    fire_max_uphill: int = 2000
    fire_max_steps: int = 1_000_000
    relaxation: str = "fire"
    descent_rate: float = 0.1
    descent_steps: int = 100_000
    spectrum_cutoff: float = 1e-4
    spectrum: str = "auto"

    def __post_init__(self):
        object.__setattr__(self, "frequencies", tuple(float(w) for w in self.frequencies))
        object.__setattr__(self, "input_disks", tuple(int(i) for i in self.input_disks))
        object.__setattr__(self, "source_disks", tuple(int(i) for i in self.source_disks))
        if self.tone_amplitudes is not None:
            object.__setattr__(self, "tone_amplitudes", tuple(float(a) for a in self.tone_amplitudes))
        _validate(self)

    # ---- derived geometry -------------------------------------------------------------------
    @property
    def n_disks(self) -> int:
        """`rows*cols`; in a boxed lattice every second row (from the second) holds one disk less."""
        return self.rows * self.cols - (self.rows // 2 if self.lattice == "boxed" else 0)

    @property
    def periodic(self) -> bool:
        """Whether x is periodic (lattice "periodic"); else walls close the box in x too ("boxed")."""
        return self.lattice == "periodic"

    @property
    def wall_axes(self) -> tuple:
        """The axes with walls at `0` and at the box's length: `(1,)` (y) when periodic in x, else `(1, 0)`."""
        return (1,) if self.periodic else (1, 0)

    @property
    def box(self) -> tuple:
        """`(Lx, Ly)`: the periodic length in x (or the distance between the x walls, "boxed"), and the
        distance between the walls in y."""
        return self.cols * self.d0, (self.rows - 1) * math.sqrt(3) / 2 * self.d0 + self.d0

    @property
    def diameter(self) -> float:
        lx, ly = self.box
        phi0 = self.n_disks * math.pi * self.d0**2 / 4 / (lx * ly)
        return self.d0 * math.sqrt(1 + self.dphi / phi0)

    @property
    def packing_fraction(self) -> float:
        lx, ly = self.box
        return self.n_disks * math.pi * self.diameter**2 / 4 / (lx * ly)

    @property
    def k_mix(self) -> float:
        """Stiffness of a soft-stiff pair in the pair table (`pair_rule="table"`, and `"authors"` at binary
        disks): `k_mixed`, or in series by default. The harmonic rule does not use it: its soft-stiff pair
        is `2 k_soft k_stiff / (k_soft + k_stiff)`, twice this default."""
        if self.k_mixed is not None:
            return self.k_mixed
        return self.k_soft * self.k_stiff / (self.k_soft + self.k_stiff)

    def tone_amplitude(self, index: int) -> float:
        """The drive amplitude of `frequencies[index]`."""
        return self.amplitude if self.tone_amplitudes is None else self.tone_amplitudes[index]

    @property
    def axis(self) -> int:
        """The coordinate the disks are driven and the output read along: 0 (x) or 1 (y)."""
        return DRIVE_AXES.index(self.drive_axis)

    @property
    def k_max(self) -> float:
        """The stiffest contact: the largest of `k_soft`, `k_stiff`, `k_mix` (continuous materials, the
        bilinear extension of `physics.stiffness`, never exceed it) and `wall_stiffness`."""
        return max(self.k_soft, self.k_stiff, self.k_mix, self.wall_stiffness or 0.0)

    # ---- derived protocol -------------------------------------------------------------------
    @property
    def time_step(self) -> float:
        return self.diameter / 40 if self.dt is None else self.dt

    @property
    def window(self) -> int:
        """Number of recorded samples (the DFT length)."""
        return self.steps - self.record_start

    @property
    def max_stable_dt(self) -> float:
        """Velocity-Verlet limit `2/omega_max`, `omega_max^2` the Gershgorin bound of the stiffest disk of
        the lightest mass (`mass`: no disk is lighter), its tether included. The bound is the harmonic
        contact's; a contact of exponent `alpha > 2` is softer at overlaps below `(alpha - 1)^(-1/(alpha - 2))`
        (0.44 at 2.5; the disks' overlaps are a few percent), so it holds for it too."""
        k_max = self.k_max
        omega_max = math.sqrt((2 * _MAX_CONTACTS * k_max + 4 * self.tether) / (self.mass * self.diameter**2))
        return 2.0 / omega_max

    def frequency_bin(self, w: float) -> float:
        """Fractional DFT bin of angular frequency `w` in the recorded window."""
        return w * self.window * self.time_step / (2 * math.pi)

    @property
    def nyquist(self) -> float:
        """Largest angular frequency whose two surrounding bins exist (`pi/dt` less one bin)."""
        return 2 * math.pi * (self.window // 2 - 1) / (self.window * self.time_step)

    @property
    def min_frequency(self) -> float:
        """Smallest angular frequency read without the mean (bin 0): one bin spacing."""
        return 2 * math.pi / (self.window * self.time_step)

    # ---- derived relaxation -----------------------------------------------------------------
    @property
    def fire_dt_initial(self) -> float:
        """FIRE's first time step `dt0`: `fire_dt0`, by default the authors' `0.01*D*sqrt(10/11)` scaled
        by `sqrt(10/k_max)`, so exactly theirs at their stiffnesses (`k_max = 10`); why it is scaled:
        docs/protocol.md, section 3."""
        if self.fire_dt0 is not None:
            return self.fire_dt0
        return 0.01 * self.diameter * math.sqrt(10 / 11) * math.sqrt(10 / self.k_max)

    @property
    def fire_tol(self) -> float:
        """FIRE's tolerance on the L1 norm of all force components: `fire_tolerance`, by default the
        authors' 1e-11 scaled by the dtype's machine epsilon (relative to float64's), by `k_max/10` and,
        under `fire_tolerance_rule="per_disk"` (the default), by `n_disks/30` (exactly theirs on their
        sheet); why: docs/protocol.md, section 3."""
        if self.fire_tolerance is not None:
            return self.fire_tolerance
        per_disk = self.n_disks / 30 if self.fire_tolerance_rule == "per_disk" else 1.0
        return 1e-11 * float(np.finfo(self.dtype).eps / np.finfo(np.float64).eps) * (self.k_max / 10) * per_disk

    def replace(self, **changes) -> "Scene":
        """A copy with `changes` applied (validated); unknown field names raise `ValueError`."""
        known = {f.name for f in dataclasses.fields(self)}
        unknown = sorted(set(changes) - known)
        if unknown:
            raise ValueError(f"unknown Scene field(s) {unknown}; known fields: {sorted(known)}")
        return dataclasses.replace(self, **changes)


def physical(**changes) -> Scene:
    """The default scene: the authors' constants, no contact ever missed."""
    return Scene().replace(**changes)


def gecco2022(**changes) -> Scene:
    """The authors' simulator as run for the paper, Verlet-list contact misses included."""
    return Scene(contact_model="gecco2022").replace(**changes)


def sheet_fields(rows: int, cols: int, lattice: str = "periodic") -> dict:
    """The Scene fields of a `rows x cols` sheet with its ports placed by the paper's rule: inputs in the
    bottom row at columns `cols//3` and `2*cols//3`, output in the top row at its middle column (6x5:
    disks 2, 4 and 27, the paper's). `lattice`: "boxed" numbers its rows of `cols - 1` disks too."""
    top = rows - 1
    first, length = (top * cols, cols) if lattice == "periodic" else (top * cols - top // 2, cols - top % 2)
    return dict(rows=rows, cols=cols, input_disks=(cols // 3, 2 * cols // 3), output_disk=first + length // 2)


def sheet(rows: int, cols: int, **changes) -> Scene:
    """A `rows x cols` physical scene, ports placed by the paper's rule (`sheet_fields`)."""
    return Scene(**sheet_fields(rows, cols)).replace(**changes)


def fast(**changes) -> Scene:
    """The paper's scene for searches that need rankings, not digits: float32, `dt` twice the default
    (D/20) over the same simulated time (5000 steps, record from 2500), the contact guard every 5 steps
    (the same simulated time between proofs as the default's 10). How far it is from `physical()`, and
    where float32 does not resolve the output (soft materials: use `fast(dtype="float64")`):
    docs/protocol.md, section 15."""
    base = Scene()
    return base.replace(dtype="float32", dt=2 * base.time_step, steps=5000, record_start=2500,
                        guard_interval=5).replace(**changes)


def gecco2023(**changes) -> Scene:
    """The authors' GECCO 2023 polycomputing simulator (docs/protocol.md, "GECCO 2023"): the paper's
    sheet and FIRE, per-disk stiffness in [1, 10] with their pair rule, a source disk (3) driven in every
    case, inputs (a material's own ports; these defaults are the 2022 paper's) and source at amplitude
    1e-3 in x, off inputs held at rest, angular frequencies 10 and 20, gains over the sum of every
    driven disk's spectrum. The physical contact model computes what their contact lists do
    (docs/protocol.md, section 13)."""
    return Scene(amplitude=1e-3, frequencies=(10.0, 20.0), source_disks=(3,), gain_reference="driven",
                 pair_rule="authors").replace(**changes)


def evoapps2022_mass(**changes) -> Scene:
    """The same authors' EvoApplications 2022 mass-contrast model (AtoosaParsa/AcousticLogicGates,
    `AND-ness/` and `XOR-ness/`; docs/protocol.md, "EvoApplications 2022"): one contact stiffness 1, bit 1
    a heavy disk (mass 10), bit 0 a light one (1); their steepest-descent relaxation; every disk
    tethered to its relaxed position (tether 1), drag 1, `a = F/m`; both gates read at w = 7. Their
    descent stops at 1e-11, below these forces' rounding floor; this preset at 1e-10 (`fire_tolerance`),
    as measured in docs/protocol.md, section 14."""
    return Scene(k_soft=1.0, k_stiff=1.0, mass_heavy=10.0, genome="mass", tether=1.0,
                 relaxation="steepest_descent", fire_tolerance=1e-10, frequencies=(7.0,)).replace(**changes)


def evoapps2022_stiffness(**changes) -> Scene:
    """The EvoApplications 2022 stiffness-contrast model (`AND-ness_stiffness/`, `XOR-ness_stiffness/`):
    the 2022 paper's simulator (`gecco2022`: stiffnesses 1 and 10, unit masses, FIRE, the authors'
    Verlet lists, no tethers), both gates read at w = 7."""
    return gecco2022(frequencies=(7.0,)).replace(**changes)


def cgm2024(**changes) -> Scene:
    """The same authors' gradient paper's granular crystal (CGM-Torch, arXiv 2404.04825; docs/protocol.md,
    "CGM-Torch 2024"): 105 disks, 11 rows of 10 and 9 in turn, in a box walled on all four sides (wall
    stiffness 1), Hertzian contacts (exponent 5/2: our reading, their force file is missing),
    per-disk stiffness `1 + 9 K` (K in [0, 1]) with their pair rule (equal within 1e-3), unit masses, drag 1; inputs at
    disks 19 and 76 (their 0-based indices) driven in x at amplitude 1e-3, held at rest when off; output
    disk 56 read in x; AND at w = 15; dt = 5e-3, 6000 steps per case, gains over the second half; FIRE
    up to 1e5 steps. The physical contact model, lattice-shell pairs with their proof."""
    return Scene(lattice="boxed", rows=11, cols=10, wall_stiffness=1.0, contact_exponent=2.5, pair_rule="authors",
                 pair_tolerance=1e-3, dt=5e-3, steps=6000, record_start=3000, amplitude=1e-3, frequencies=(15.0,), input_disks=(19, 76),
                 output_disk=56, fire_max_steps=100_000).replace(**changes)


PRESETS = {"physical": physical, "gecco2022": gecco2022, "gecco2023": gecco2023, "fast": fast,
           "evoapps2022_mass": evoapps2022_mass, "evoapps2022_stiffness": evoapps2022_stiffness,
           "cgm2024": cgm2024}


def preset(name: str, dtype: Optional[str] = None, **changes) -> Scene:
    """The preset `name` with `changes`; `dtype` overrides the preset's float type only when given
    (`fast` is float32, the others float64)."""
    if name not in PRESETS:
        raise ValueError(f"preset must be one of {sorted(PRESETS)}, got {name!r}")
    return PRESETS[name](**changes, **({} if dtype is None else {"dtype": dtype}))


# ---- validation ---------------------------------------------------------------------------------
def _positive(scene: Scene, name: str, allow_none: bool = False):
    value = getattr(scene, name)
    if value is None and allow_none:
        return
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"Scene.{name} must be a finite number > 0, got {value!r}")
    if not math.isfinite(value) or value <= 0:
        raise ValueError(f"Scene.{name} must be a finite number > 0, got {value!r}")


def _integer(scene: Scene, name: str, low: int, high: Optional[int] = None):
    value = getattr(scene, name)
    ok = isinstance(value, int) and not isinstance(value, bool) and value >= low
    ok = ok and (high is None or value <= high)
    if not ok:
        bound = f"in [{low}, {high}]" if high is not None else f">= {low}"
        raise ValueError(f"Scene.{name} must be an integer {bound}, got {value!r}")


def _validate(s: Scene):
    for name in ("d0", "dphi", "k_soft", "k_stiff", "mass", "mass_heavy", "descent_rate", "drag", "amplitude",
                 "verlet_cutoff", "verlet_skin", "fire_dt_max_ratio", "fire_dt_min_ratio", "fire_f_inc", "fire_f_dec",
                 "fire_alpha_start", "fire_f_alpha", "spectrum_cutoff"):
        _positive(s, name)
    for name in ("k_mixed", "wall_stiffness", "dt", "fire_dt0", "fire_tolerance"):
        _positive(s, name, allow_none=True)
    if s.lattice not in LATTICES:
        raise ValueError(f"Scene.lattice must be one of {LATTICES}, got {s.lattice!r}")
    exponent = s.contact_exponent
    if isinstance(exponent, bool) or not isinstance(exponent, (int, float)) or not (math.isfinite(exponent)
                                                                                   and exponent >= 2):
        raise ValueError(f"Scene.contact_exponent must be a finite number >= 2 (2: harmonic, 2.5: Hertzian), got "
                         f"{exponent!r}")
    _integer(s, "rows", 2)
    _integer(s, "cols", 3)
    _integer(s, "steps", 2)
    _integer(s, "record_start", 0, s.steps - 4)
    _integer(s, "fire_n_delay", 0)
    _integer(s, "fire_max_uphill", 1)
    _integer(s, "fire_max_steps", 1)
    _integer(s, "guard_interval", 1)
    _integer(s, "descent_steps", 1)
    if isinstance(s.tether, bool) or not isinstance(s.tether, (int, float)) or not (math.isfinite(s.tether)
                                                                                   and s.tether >= 0):
        raise ValueError(f"Scene.tether must be a finite number >= 0 (0: no on-site springs), got {s.tether!r}")
    for name, allowed in (("genome", GENOMES), ("relaxation", RELAXATIONS), ("spectrum", SPECTRA)):
        if getattr(s, name) not in allowed:
            raise ValueError(f"Scene.{name} must be one of {allowed}, got {getattr(s, name)!r}")
    if s.genome == "mass" and (s.k_soft != s.k_stiff or s.mass_heavy < s.mass):
        raise ValueError(f"Scene.genome='mass' needs one stiffness (k_soft == k_stiff, got {s.k_soft!r}, "
                         f"{s.k_stiff!r}) and mass_heavy >= mass (got {s.mass_heavy!r}, {s.mass!r})")
    if s.candidate_shells is not None:
        _integer(s, "candidate_shells", 1)
    if s.fire_tolerance_rule not in FIRE_TOLERANCE_RULES:
        raise ValueError(f"Scene.fire_tolerance_rule must be one of {FIRE_TOLERANCE_RULES}, got "
                         f"{s.fire_tolerance_rule!r}")
    if s.contact_model not in CONTACT_MODELS:
        raise ValueError(f"Scene.contact_model must be one of {CONTACT_MODELS}, got {s.contact_model!r}")
    if s.dtype not in DTYPES:
        raise ValueError(f"Scene.dtype must be one of {DTYPES}, got {s.dtype!r}")
    for name, allowed in (("pair_rule", PAIR_RULES), ("drive_axis", DRIVE_AXES),
                          ("gain_reference", GAIN_REFERENCES)):
        if getattr(s, name) not in allowed:
            raise ValueError(f"Scene.{name} must be one of {allowed}, got {getattr(s, name)!r}")
    if s.k_stiff < s.k_soft:
        raise ValueError(f"Scene.k_stiff must be >= k_soft (the disks' stiffnesses lie between them), got "
                         f"k_soft={s.k_soft!r}, k_stiff={s.k_stiff!r}")
    tolerance = s.pair_tolerance
    if isinstance(tolerance, bool) or not isinstance(tolerance, (int, float)) or not (math.isfinite(tolerance)
                                                                                     and tolerance >= 0):
        raise ValueError(f"Scene.pair_tolerance must be a finite number >= 0 (0: equal disks exactly equal), got "
                         f"{tolerance!r}")
    if tolerance and s.pair_rule != "authors":
        raise ValueError(f"Scene.pair_tolerance applies to pair_rule='authors' only, got pair_rule={s.pair_rule!r}")
    if s.k_mixed is not None and s.pair_rule != "table":
        raise ValueError(f"Scene.k_mixed applies to pair_rule='table' only, got pair_rule={s.pair_rule!r}")
    if s.tone_amplitudes is not None:
        if len(s.tone_amplitudes) != len(s.frequencies):
            raise ValueError(f"Scene.tone_amplitudes must hold one amplitude per frequency "
                             f"({len(s.frequencies)}), got {s.tone_amplitudes}")
        for a in s.tone_amplitudes:
            if not math.isfinite(a) or a <= 0:
                raise ValueError(f"Scene.tone_amplitudes must be finite numbers > 0, got {s.tone_amplitudes}")
    if s.time_step >= s.max_stable_dt:
        raise ValueError(
            f"Scene.dt = {s.time_step:.4g}{' (the default, D/40)' if s.dt is None else ''} is past the "
            f"stability limit of the stiffest contact: it must be in (0, {s.max_stable_dt:.4g}) for "
            f"k = {s.k_max:g}, mass = {s.mass:g}, D = {s.diameter:.4g}; set dt below "
            f"that (e.g. dt={0.5 * s.max_stable_dt:.3g}), or lower the stiffnesses or raise the mass")
    if not s.frequencies:
        raise ValueError("Scene.frequencies must hold at least one angular frequency")
    for w in s.frequencies:
        if not math.isfinite(w) or not s.min_frequency <= w <= s.nyquist:
            raise ValueError(
                f"Scene.frequencies: {w!r} must be in [{s.min_frequency:.4g}, {s.nyquist:.4g}] (one DFT bin "
                f"up to the Nyquist limit of a {s.window}-sample record at dt = {s.time_step:.4g})")
    if s.source_disks and s.gain_reference == "inputs":
        raise ValueError("Scene.gain_reference must be 'driven' with source_disks: case 00 drives no input, so "
                         f"a gain referred to the inputs divides by 0 (source_disks {s.source_disks})")
    disks = s.input_disks + s.source_disks + (s.output_disk,)
    if len(s.input_disks) < 2 or len(set(disks)) != len(disks):
        raise ValueError(f"Scene.input_disks must be two or more distinct disks, other than output_disk and the "
                         f"source_disks; got inputs {s.input_disks}, sources {s.source_disks}, output {s.output_disk}")
    for i in disks:
        if not isinstance(i, int) or not 0 <= i < s.n_disks:
            raise ValueError(f"Scene.input_disks/source_disks/output_disk must be disk indices in "
                             f"[0, {s.n_disks - 1}], got {i!r}")
