"""How informative a gradient is, as the Lyapunov exponent and the horizon grow (docs/gradients.md, issue 36).

    python experiments/studies/gradient_informativeness.py [--interior 96] [--binary 64]
        [--front docs/paper/physical/nsga2/front.json] [--horizons 2000 5000 10000 20000] [--h 0.01]
        [--chunk 16] [--seed 0] [--out runs/gradient_informativeness]
        [--results docs/gradients/informativeness/informativeness.json] [--pilot]

Three groups of materials of the paper's physical scene (30 disks, stiffness fractions `s [N]`): `interior`,
random interior materials (`s ~ U[0.2, 0.8]` per disk, as benchmarks/gradient_check.py draws them) with a
random unit direction `v`; `binary`, uniform random binary genomes; `front`, the genomes of the committed
NSGA-II front of the physical model (`--front`). A binary material is stepped inward: `v` is a random unit
direction whose sign points into [0, 1] at every disk (`+` at a soft disk, `-` at a stiff one).

At each horizon (scene steps `T`, the record over its second half, `record_start = T // 2`, as
gradient_check.py has it) and for each material and objective (log AND-ness at w1, log XOR-ness at w2:
`gradient.scalarised_grad_fn`, `gradient.objectives`) it measures the change the gradient predicts at a
step of `h` in `s` along `v`, `h * grad . v`, against the measured change `f(s + h v) - f(s)`, their
relative error `|measured - predicted| / |predicted|`, and calls the gradient *informative* where that
error is below 0.1 (gradient_check.py's threshold). The default `h = 1e-2` is the step scale
gradient_check.py documents (a unit direction: about 2e-3 per disk). Per material it also runs the
tangent chaos map at the same horizon (`tangent.flags`, which takes continuous `Materials`): the largest
finite-time Lyapunov exponent over frequencies and cases, and whether any case is flagged chaotic.

The folder is a run folder (`run_folder.hold`): each group and horizon is one strict JSON file
(`<group>_<T>.json`), written once, so a killed run resumes; the results JSON holds every material's
numbers and the provenance (date, commit, machine, command) of every session that worked on the folder.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import time

import jaxgran

jaxgran.configure()  # float64, JAXGRAN_CPU_DEVICES or one CPU device per core: before JAX starts

import numpy as np  # noqa: E402

from jaxgran import materials, tangent  # noqa: E402
from jaxgran.search.algorithms import gradient  # noqa: E402
from jaxgran.search.runs import run_folder  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[2]
FRONT = ROOT / "docs/paper/physical/nsga2/front.json"
GROUPS = ("interior", "binary", "front")
OBJECTIVES = ("log AND-ness", "log XOR-ness")  # gradient.objectives' columns, ("AND", "XOR") at the scene's tones
THRESHOLD = 0.1  # informative: relative error below this (benchmarks/gradient_check.py's)
PILOT = {"interior": 2, "binary": 2, "front_members": 2, "horizons": [1000], "chunk": 2}


def directions(s: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Random unit directions `[G, N]` for materials `s [G, N]`; at a binary disk (s = 0 or 1) the sign
    points into [0, 1], so that `s + h v` is a material for `0 < h <= 1`."""
    v = rng.normal(size=s.shape)
    v = np.where(s == 0, np.abs(v), np.where(s == 1, -np.abs(v), v))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def groups(config: dict) -> dict:
    """Per group `(s [G, N], v [G, N], genomes: list of str or None)`, fixed by the config's seed."""
    rng = np.random.default_rng(config["seed"])
    interior = rng.uniform(0.2, 0.8, (config["interior"], 30))
    binary = rng.integers(0, 2, (config["binary"], 30)).astype(np.float64)
    front = [m["genome"] for m in run_folder.read_json(ROOT / config["front"])][:config["front_members"]]
    front = np.array([[int(c) for c in g] for g in front], np.float64).reshape(-1, 30)
    out = {}
    for name, s in zip(GROUPS, (interior, binary, front)):
        genomes = None if name == "interior" else ["".join(str(int(b)) for b in row) for row in s]
        out[name] = (s, directions(s, rng), genomes)
    return out


def measure(s: np.ndarray, v: np.ndarray, scene, h: float, chunk: int) -> dict:
    """Predicted against measured change of each objective for materials `s [G, N]` stepped by `h` along
    unit directions `v [G, N]`, in chunks of `chunk` materials (the last one padded: one compilation).

    Returns lists (JSON): `value [G][M]` (f(s)), `predicted [G][M]` (`h * grad . v`), `measured [G][M]`
    (`f(s + h v) - f(s)`), `relative_error [G][M]`, `informative [G][M]` (relative error < THRESHOLD;
    None where the material is not sound), `grad_norm [G][M]`, `lyapunov [G]` (the largest finite-time
    exponent over frequencies and cases; None where not finite), `chaotic [G]` (any case flagged by the
    tangent's sensitivity), `sound [G]` (the runs at `s` and at `s + h v`, and the tangent's, all sound:
    `RelaxedObjectives.ok`, `TangentResult.sound`)."""
    grad_fn = gradient.scalarised_grad_fn(scene)
    m = len(OBJECTIVES)
    weights = np.repeat(np.eye(m), chunk, axis=0)  # [M*C, M]: one copy of the chunk per objective
    parts = []
    for start in range(0, len(s), chunk):
        n = min(chunk, len(s) - start)
        pad = lambda a: np.concatenate([a[start:start + n], np.repeat(a[start + n - 1:start + n], chunk - n, 0)])
        sc, vc = pad(s), pad(v)
        out, grad = grad_fn(np.tile(sc, (m, 1)), weights)
        grad = np.asarray(grad).reshape(m, chunk, -1)  # [M, C, N]: grad of objective i at copy i
        value, ok = np.asarray(out.value)[:chunk], np.asarray(out.ok)[:chunk]
        step = gradient.objectives(sc + h * vc, scene)
        k = scene.k_soft + sc * (scene.k_stiff - scene.k_soft)
        t = tangent.flags(materials.Materials(k), scene)
        parts.append({"value": value, "predicted": h * np.einsum("icn,cn->ci", grad, vc),
                      "measured": np.asarray(step.value) - value, "grad_norm": np.linalg.norm(grad, axis=-1).T,
                      "lyapunov": t.lyapunov.max(axis=(1, 2)), "chaotic": t.chaotic.any(axis=(1, 2)),
                      "sound": ok & np.asarray(step.ok) & t.sound})
        parts[-1] = {key: a[:n] for key, a in parts[-1].items()}
    data = {key: np.concatenate([p[key] for p in parts]) for key in parts[0]}
    predicted, measured = data["predicted"], data["measured"]
    with np.errstate(invalid="ignore"):  # a gradient that is not finite: NaN, not informative
        data["relative_error"] = np.abs(measured - predicted) / np.maximum(np.abs(predicted), 1e-12)
    finite = lambda a: [finite(x) for x in a] if np.ndim(a) else (float(a) if np.isfinite(a) else None)
    record = {key: finite(data[key])
              for key in ("value", "predicted", "measured", "relative_error", "grad_norm", "lyapunov")}
    record["informative"] = [[bool(e < THRESHOLD) for e in row] if ok else [None] * m
                             for row, ok in zip(data["relative_error"], data["sound"])]
    record["chaotic"] = data["chaotic"].tolist()
    record["sound"] = data["sound"].tolist()
    return record


def run(out: pathlib.Path, config: dict) -> dict:
    """Every group at every horizon into run folder `out` (resumes), and the results record."""
    materials_of = groups(config)
    with run_folder.hold(out, config) as folder:
        sessions = run_folder.read_json(folder.out / run_folder.CONFIG)[run_folder.PROVENANCE]
        results = {"provenance": sessions, "nproc": os.cpu_count(), "settings": config, "objectives": list(OBJECTIVES),
                   "threshold": THRESHOLD, "groups": {name: {"genomes": materials_of[name][2], "horizons": {}}
                                                      for name in GROUPS}}
        for steps in config["horizons"]:
            scene = jaxgran.physical(steps=steps, record_start=steps // 2)
            for name in GROUPS:
                s, v, _ = materials_of[name]
                path = folder.out / f"{name}_{steps}.json"
                if len(s) and not path.exists():
                    start = time.perf_counter()
                    part = measure(s, v, scene, config["h"], config["chunk"])
                    part["wall_s"] = time.perf_counter() - start
                    run_folder.write_json(path, part)
                    print(f"{name} at {steps} steps: {len(s)} materials, {part['wall_s']:.1f} s", flush=True)
                if len(s):
                    results["groups"][name]["horizons"][str(steps)] = run_folder.read_json(path)
        run_folder.write_json(folder.out / "results.json", results)
    return results


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--interior", type=int, default=96, help="random interior materials, s ~ U[0.2, 0.8] (>= 1)")
    parser.add_argument("--binary", type=int, default=64, help="random binary genomes (>= 1)")
    parser.add_argument("--front", type=pathlib.Path, default=FRONT, help="a front.json of the physical model")
    parser.add_argument("--front-members", type=int, default=None, help="its first members (>= 1; default all)")
    parser.add_argument("--horizons", type=int, nargs="+", default=[2000, 5000, 10000, 20000],
                        help="scene steps, each >= 100; the record is the second half")
    parser.add_argument("--h", type=float, default=1e-2, help="the step in s along a unit direction, in (0, 1]")
    parser.add_argument("--chunk", type=int, default=16, help="materials per call (>= 1)")
    parser.add_argument("--seed", type=int, default=0, help="the materials' and directions' seed")
    parser.add_argument("--pilot", action="store_true", help="a tiny run: 2 materials per group, 1000 steps")
    parser.add_argument("--out", type=pathlib.Path, default=None, help="run folder")
    parser.add_argument("--results", type=pathlib.Path, default=None,
                        help="also write the results JSON here (docs/gradients/informativeness/informativeness.json)")
    args = parser.parse_args(argv)

    def configure() -> dict:
        front = args.front.resolve()
        front = front.relative_to(ROOT) if front.is_relative_to(ROOT) else front  # the default: machine-free
        config = {"interior": args.interior, "binary": args.binary, "front": str(front),
                  "front_members": args.front_members, "horizons": args.horizons, "h": args.h,
                  "chunk": args.chunk, "seed": args.seed, "pilot": args.pilot}
        config.update(PILOT if args.pilot else {})
        for flag, low in (("interior", 1), ("binary", 1), ("front_members", 1), ("chunk", 1)):
            if config[flag] is not None and config[flag] < low:
                raise ValueError(f"--{flag.replace('_', '-')} must be an integer >= {low}, got {config[flag]}")
        if not 0 < config["h"] <= 1:
            raise ValueError(f"--h must be in (0, 1], got {config['h']}")
        if min(config["horizons"]) < 100:
            raise ValueError(f"--horizons must each be >= 100 steps, got {config['horizons']}")
        if not (ROOT / config["front"]).is_file():
            raise ValueError(f"--front must be a front.json file, got {config['front']}")
        return config

    def go(out: pathlib.Path, config: dict) -> dict:
        results = run(out, config)
        if args.results is not None:
            args.results.parent.mkdir(parents=True, exist_ok=True)
            run_folder.write_json(args.results, results)
        from jaxgran.search.runs import gradients_page

        print("\n".join(gradients_page.informativeness(results)))
        return {"groups": {name: sorted(g["horizons"], key=int) for name, g in results["groups"].items()}}

    return run_folder.command(go, configure, args.out, "gradient_informativeness")


if __name__ == "__main__":
    raise SystemExit(main())
