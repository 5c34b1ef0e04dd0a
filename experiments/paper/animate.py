"""An animation of a material vibrating under the drive (GIF or MP4).

    python experiments/paper/animate.py (--genome BITS [--case 11] [--frequency 10] | --trajectory F.npz)
                                  [--preset physical] [--set FIELD=VALUE ...] [--frames 120] [--periods 3]
                                  [--fps 24] [--magnify auto] [--dpi 90] --out F.gif|F.mp4

The material is relaxed by FIRE, then driven for `Scene.steps` steps by `physics.drive`'s steps as
`physics.drive_fn` runs them (one tone `--frequency`, the inputs of `--case` driven, all pairs computed),
and every disk's position is recorded over the recorded window (the steady state). The frames cover the
last `--periods` drive periods of that window (0: the whole window): the relaxed configuration with each
disk's displacement from rest magnified (`auto`: the largest displacement drawn is 0.3 D), stiff disks
dark and soft disks light as in `jaxgran.plot`, the inputs (red; solid edge: driven, dashed: clamped)
and the output (blue) marked, and a side panel with the output disk's x over the window and over the
animated span, a marker at the current time.
The driven run is recorded once, beside the animation (`F.npz`: `Vibration`'s fields); `--trajectory`
draws a recorded run again (other frames, another magnification) without simulating, with the scene of
`--preset` and `--set` it was recorded with.
GIF is written with Pillow, MP4 with ffmpeg (exit 2 if it is missing). Bad input exits 2 with one line on
stderr.
"""

from __future__ import annotations

import argparse
import math
import pathlib
import sys
from typing import NamedTuple

import numpy as np

import jaxgran

jaxgran.configure()  # float64, JAXGRAN_CPU_DEVICES or one CPU device per core: before JAX starts
import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib import animation  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402
from PIL import Image  # noqa: E402
from tqdm import tqdm  # noqa: E402

from jaxgran import evaluation, materials, measurement, physics  # noqa: E402
from jaxgran.cli import parse_assignments  # noqa: E402
from jaxgran.scene import Scene  # noqa: E402

STIFF, SOFT = "0.25", "0.85"  # jaxgran.plot.draw_material's face colours
INPUT, OUTPUT = "red", "blue"
TARGET = 0.3  # --magnify auto: the largest displacement drawn, in disk diameters
EXTENSIONS = (".gif", ".mp4")


# ---- the driven run, every disk recorded ---------------------------------------------------------
def displacements_fn(scene: Scene):
    """`run(r0 [N,2,*B], k: Stiffness, w [F,*B], amplitudes [2,*B]) -> [window, N, 2, *B]`: every disk's
    displacement from `r0` over the recorded window of the driven run of `physics.drive_fn`, all pairs
    computed: `physics.drive`'s steps (offsets from `r0`), step `n` driven by `sum_f sin(w_f*n*dt)`.
    `drive_fn(scene.replace(candidate_shells=None), record=True)`'s record is `r0[out, 0]` plus
    `[:, out, 0]` of this (tests/test_animate.py)."""
    scene = scene.replace(candidate_shells=None)  # all pairs: no contact guard to close
    dtype = jnp.dtype(scene.dtype)
    precise = jnp.promote_types(dtype, jax.dtypes.canonicalize_dtype(jnp.float64))

    @jax.jit
    def run(r0, k: physics.Stiffness, w, amplitudes):
        init_fn, step_fn, _ = physics.drive(scene, r0, k, amplitudes)
        w = jnp.asarray(w, precise)

        def step(state, n):
            signal = jnp.sum(jnp.sin(w * n.astype(precise) * scene.time_step), axis=0).astype(dtype)
            state = step_fn(state, signal)
            return state, state.position

        state, _ = jax.lax.scan(lambda s, n: (step(s, n)[0], None), init_fn(), jnp.arange(scene.record_start))
        return jax.lax.scan(step, state, jnp.arange(scene.record_start, scene.steps))[1]

    return run


class Vibration(NamedTuple):
    """One driven run: `rest [N, 2]` (the relaxed state), `positions [window, N, 2]`, `times [window]`,
    the genome's bits `[N]`, the case, the tone `w`, whether FIRE converged and the run stayed finite."""

    rest: np.ndarray
    positions: np.ndarray
    times: np.ndarray
    bits: np.ndarray
    case: str
    w: float
    converged: bool
    finite: bool


def save(vib: Vibration, path) -> None:
    """Record `vib` to `path` (an NPZ of its fields), atomically."""
    from jaxgran.search.runs import run_folder

    run_folder.write_atomic(pathlib.Path(path), lambda file: np.savez_compressed(file, **vib._asdict()))


def load(path, scene: Scene) -> Vibration:
    """The `Vibration` recorded at `path` (`save`); ValueError where it is not one of `scene` (its disks
    and recorded window)."""
    try:
        with np.load(path, allow_pickle=False) as f:
            vib = Vibration(**{k: f[k] for k in Vibration._fields})
    except (OSError, KeyError, ValueError) as error:
        raise ValueError(f"--trajectory {path}: not a recorded run ({' '.join(str(error).split())})") from None
    vib = vib._replace(case=str(vib.case), w=float(vib.w), converged=bool(vib.converged), finite=bool(vib.finite))
    if vib.positions.shape != (scene.window, scene.n_disks, 2):
        raise ValueError(f"--trajectory {path}: positions {vib.positions.shape} are not the scene's "
                         f"(window {scene.window}, {scene.n_disks} disks): give the --preset and --set it was "
                         "recorded with")
    return vib


def vibrate(genome, scene: Scene, case: str = "11", w: float = 10.0) -> Vibration:
    """Relax `genome` and drive the inputs of `case` at angular frequency `w`; every position recorded."""
    if case not in measurement.DRIVEN:
        raise ValueError(f"case must be one of {', '.join(measurement.DRIVEN)} (00 drives nothing), got {case!r}")
    scene = scene.replace(frequencies=(float(w),))  # validates w against the record's DFT range
    bits = materials.validate(genome, scene).bits[0]
    relaxed, _ = evaluation.relax(bits, scene)
    rest = np.asarray(relaxed.position[0])
    amplitudes = np.array([scene.amplitude * int(b) for b in case])
    k = physics.stiffness(bits.astype(scene.dtype), scene)
    trajectory = rest + np.asarray(displacements_fn(scene)(rest, k, np.array([float(w)]), amplitudes))
    times = np.arange(scene.record_start, scene.steps) * scene.time_step
    return Vibration(rest, trajectory, times, bits, case, float(w), bool(relaxed.converged[0]),
                     bool(np.isfinite(trajectory).all()))


# ---- the animation -------------------------------------------------------------------------------
class GifWriter(animation.PillowWriter):
    """matplotlib's PillowWriter, every frame quantised without dithering to one palette (that of the
    first frame, `colors` entries): flat colours and unchanged regions then compress, a few times smaller."""

    def __init__(self, *args, colors: int = 64, **kwargs):
        super().__init__(*args, **kwargs)
        self.colors = colors

    def finish(self):
        frames = [f.convert("RGB") for f in self._frames]
        palette = frames[0].quantize(self.colors, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
        frames = [f.quantize(palette=palette, dither=Image.Dither.NONE) for f in frames]
        frames[0].save(self.outfile, save_all=True, append_images=frames[1:], duration=int(1000 / self.fps),
                       loop=0, optimize=True)


def frame_steps(scene: Scene, w: float, frames: int, periods: float) -> np.ndarray:
    """Indices into the recorded window of the frames: evenly over its last `periods` drive periods
    (the whole window when `periods` is 0 or longer than it), the end left out so that a periodic
    steady state loops seamlessly."""
    window = scene.window
    span = window if periods <= 0 else min(window, periods * 2 * math.pi / (w * scene.time_step))
    first = window - span
    return np.minimum(np.round(first + np.arange(frames) * span / frames).astype(int), window - 1)


def magnification(vib: Vibration, steps: np.ndarray, scene: Scene, magnify="auto") -> float:
    """The factor displacements are drawn with: `auto` makes the largest one of the frames `TARGET*D`."""
    if magnify != "auto":
        return float(magnify)
    largest = float(np.max(np.linalg.norm(vib.positions[steps] - vib.rest, axis=-1)))
    return TARGET * scene.diameter / largest if largest > 0 else 1.0


def animate(vib: Vibration, scene: Scene, path, frames: int = 120, periods: float = 3.0, fps: int = 24,
            magnify="auto", dpi: int = 90, progress: bool = True) -> dict:
    """Write the animation of `vib` to `path` (.gif with Pillow, .mp4 with ffmpeg). Returns what it drew."""
    path = pathlib.Path(path)
    steps = frame_steps(scene, vib.w, frames, periods)
    m = magnification(vib, steps, scene, magnify)
    lx, ly = scene.box
    radius = scene.diameter / 2 * 0.95
    out, inputs = scene.output_disk, scene.input_disks
    driven = [bit == "1" for bit in vib.case]
    x_out = vib.positions[:, out, 0] - vib.rest[out, 0]

    fig = plt.figure(figsize=(8.6, 3.6))
    grid = fig.add_gridspec(2, 2, width_ratios=(1.45, 1.0), height_ratios=(1.0, 1.6), wspace=0.12,
                            hspace=0.6, left=0.01, right=0.98, top=0.87, bottom=0.13)
    ax = fig.add_subplot(grid[:, 0])
    names = "".join("AB"[j] + (" driven" if driven[j] else " clamped") + (", " if j == 0 else "") for j in range(2))
    fig.suptitle(f"case {vib.case} ({names}), ω = {vib.w:g}; displacements ×{m:.3g}", fontsize=10)

    # the sheet: every disk and its periodic images in x, rest centres as dots, walls as bars
    patches = []
    for i, (x, y) in enumerate(vib.rest):
        stiff = vib.bits[i] == 1
        port = i in inputs or i == out
        edge = INPUT if i in inputs else OUTPUT if i == out else "black"
        style = "--" if i in inputs and not driven[inputs.index(i)] else "-"
        for image in (-lx, 0.0, lx):
            patch = plt.Circle((x + image, y), radius, facecolor=STIFF if stiff else SOFT, edgecolor=edge,
                               linewidth=2.2 if port else 0.5, linestyle=style, zorder=2 if port else 1)
            ax.add_patch(patch)
            patches.append((i, image, patch))
    ax.plot(vib.rest[:, 0], vib.rest[:, 1], ".", color="C1", ms=2.5, zorder=3)
    arrows = LineCollection([], colors="C1", linewidths=1.4, zorder=5)  # rest centre -> drawn centre
    ax.add_collection(arrows)
    labels = {inputs[0]: "A", inputs[1]: "B", out: "out"}
    below = np.array([0.0, -0.45 * radius])  # labels off the centre: the displacement shows
    texts = {i: ax.text(*(vib.rest[i] + below), t, ha="center", va="center", fontsize=8, zorder=4, fontweight="bold",
                        color="white" if vib.bits[i] == 1 else "black") for i, t in labels.items()}
    for y in (0.0, ly):
        ax.axhline(y, color="0.35", lw=3, zorder=0)
    ax.set_xlim(-scene.diameter / 2, lx - scene.diameter / 2)  # one period of the x-periodic sheet
    ax.set_ylim(-0.03 * ly, 1.03 * ly)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    ax.text(0.0, -0.03, "dark stiff, light soft; red inputs (dashed: clamped), blue output;\n"
            "orange: rest → now (magnified); periodic in x", transform=ax.transAxes, fontsize=7, va="top",
            color="0.3")

    # the output's x: the whole recorded window (the animated span shaded), and the animated span
    scale = 10 ** math.floor(math.log10(max(np.max(np.abs(x_out)), 1e-300)))
    unit = f"(×{scale:.0e})".replace("e-0", "e-").replace("e+0", "e")
    top, bottom = fig.add_subplot(grid[0, 1]), fig.add_subplot(grid[1, 1])
    top.plot(vib.times, x_out / scale, color="C2", lw=0.5)
    top.axvspan(vib.times[steps[0]], vib.times[steps[-1]], color="0.8", zorder=0)
    top.set_title(f"output x − rest {unit}, recorded window", fontsize=8)
    span = np.arange(steps[0], steps[-1] + 1)
    bottom.plot(vib.times[span], x_out[span] / scale, color="C2", lw=1.2)
    bottom.set_xlim(vib.times[span[0]], vib.times[span[-1]])
    bottom.set_title(f"output x − rest {unit}, animated", fontsize=8)
    bottom.set_xlabel("time (simulation units)", fontsize=8)
    for a in (top, bottom):
        a.tick_params(labelsize=7)
        a.axhline(0, color="0.6", lw=0.5)
    marker = bottom.axvline(vib.times[steps[0]], color="k", lw=0.8)
    dot, = bottom.plot([], [], "o", color="C3", ms=5, zorder=5)
    top_marker = top.axvline(vib.times[steps[0]], color="k", lw=0.6)
    clock = ax.text(1.0, 1.01, "", transform=ax.transAxes, ha="right", va="bottom", fontsize=8)

    def draw(f: int):
        n = steps[f]
        shown = vib.rest + m * (vib.positions[n] - vib.rest)
        for i, image, patch in patches:
            patch.center = (shown[i, 0] + image, shown[i, 1])
        arrows.set_segments(np.stack([vib.rest, shown], axis=1))
        for i, text in texts.items():
            text.set_position(shown[i] + below)
        t = vib.times[n]
        marker.set_xdata([t, t])
        top_marker.set_xdata([t, t])
        dot.set_data([t], [x_out[n] / scale])
        clock.set_text(f"t = {t:.2f}")
        return []

    if path.suffix == ".gif":
        writer = GifWriter(fps=fps)
    else:
        writer = animation.FFMpegWriter(fps=fps, codec="libx264", extra_args=["-pix_fmt", "yuv420p"])
    path.parent.mkdir(parents=True, exist_ok=True)
    movie = animation.FuncAnimation(fig, draw, frames=len(steps), blit=False)
    with tqdm(total=len(steps), desc=f"frames -> {path.name}", unit="frame", disable=not progress) as bar:
        movie.save(str(path), writer=writer, dpi=dpi, progress_callback=lambda i, n: bar.update(1))
    plt.close(fig)
    return {"frames": len(steps), "magnify": m, "steps": [int(steps[0]), int(steps[-1])],
            "largest_displacement": float(np.max(np.linalg.norm(vib.positions[steps] - vib.rest, axis=-1))),
            "output_amplitude": float(np.max(np.abs(x_out[span])))}


# ---- command line --------------------------------------------------------------------------------
class _Refused(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, not the usage block: main exits 2
        raise _Refused(message)


def _magnify(text: str):
    if text == "auto":
        return text
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"--magnify must be 'auto' or a number > 0, got {text!r}")
    return value


def _scene(args) -> Scene:
    """The checked scene (tone `--frequency`), or ValueError for any bad input."""
    if any(a.split("=", 1)[0].strip() == "frequencies" for a in args.set):
        raise ValueError("--set frequencies: the drive is one tone, give it as --frequency")
    if args.case not in measurement.DRIVEN:
        raise ValueError(f"--case must be one of {', '.join(measurement.DRIVEN)} (00 drives nothing), "
                         f"got {args.case!r}")
    if not math.isfinite(args.frequency):
        raise ValueError(f"--frequency must be finite, got {args.frequency!r}")
    try:  # the tone first: the changes (a shorter record) are checked with it
        scene = jaxgran.preset(args.preset).replace(frequencies=(args.frequency,))
        scene = scene.replace(**parse_assignments(scene, args.set))
    except ValueError as error:
        if str(error).startswith("Scene.frequencies"):
            raise ValueError(f"--frequency {args.frequency:g}: {error}") from None
        raise
    if args.genome is not None:
        materials.validate(args.genome, scene)
    if args.frames < 2:
        raise ValueError(f"--frames must be at least 2, got {args.frames}")
    if args.fps < 1:
        raise ValueError(f"--fps must be at least 1, got {args.fps}")
    if args.periods < 0 or not math.isfinite(args.periods):
        raise ValueError(f"--periods must be >= 0 (0: the whole recorded window), got {args.periods}")
    suffix = args.out.suffix.lower()
    if suffix not in EXTENSIONS:
        raise ValueError(f"--out must end in {' or '.join(EXTENSIONS)}, got {str(args.out)!r}")
    if suffix == ".mp4" and not animation.writers.is_available("ffmpeg"):
        raise ValueError("--out .mp4 needs ffmpeg, which is not installed (or not on PATH): install it, "
                         "or write a .gif")
    return scene


def main(argv=None) -> int:
    parser = _Parser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    which = parser.add_mutually_exclusive_group(required=True)
    which.add_argument("--genome", help="one bit per disk, 1 = stiff")
    which.add_argument("--trajectory", type=pathlib.Path, help="a recorded run (F.npz) to draw, not simulated")
    parser.add_argument("--case", default="11", help="inputs driven: 01, 10 or 11")
    parser.add_argument("--frequency", type=float, default=10.0, help="angular frequency of the drive")
    parser.add_argument("--preset", default="physical", choices=sorted(jaxgran.PRESETS))
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                        help="change a Scene field (e.g. steps=2000 --set record_start=1000)")
    parser.add_argument("--frames", type=int, default=120)
    parser.add_argument("--periods", type=float, default=3.0,
                        help="drive periods the frames cover, at the end of the window (0: all of it)")
    parser.add_argument("--fps", type=int, default=24)
    parser.add_argument("--magnify", type=_magnify, default="auto",
                        help=f"'auto' (largest displacement drawn {TARGET} D) or a factor")
    parser.add_argument("--dpi", type=int, default=90)
    parser.add_argument("--out", type=pathlib.Path, required=True, help="F.gif or F.mp4")
    try:
        args = parser.parse_args(argv)
        scene = _scene(args)
    except (_Refused, ValueError, OSError) as error:
        print(f"animate.py: error: {' '.join(str(error).split())}", file=sys.stderr)
        return 2
    if args.trajectory is not None:
        try:
            vib = load(args.trajectory, scene)
        except ValueError as error:
            print(f"animate.py: error: {error}", file=sys.stderr)
            return 2
    else:
        vib = vibrate(args.genome, scene, args.case, args.frequency)
        save(vib, args.out.with_suffix(".npz"))
    if not (vib.converged and vib.finite):
        print(f"animate.py: warning: FIRE converged {vib.converged}, run finite {vib.finite}", file=sys.stderr)
    drawn = animate(vib, scene, args.out, args.frames, args.periods, args.fps, args.magnify, args.dpi)
    print(f"{args.out}: {drawn['frames']} frames, steps {drawn['steps'][0]}..{drawn['steps'][1]} of the window, "
          f"displacements x{drawn['magnify']:.3g} (largest {drawn['largest_displacement']:.3g}, "
          f"output amplitude {drawn['output_amplitude']:.3g})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
