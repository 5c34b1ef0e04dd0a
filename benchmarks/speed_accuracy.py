"""Speed against accuracy: what each setting costs and what it changes in the objectives.

    python benchmarks/speed_accuracy.py [--samples 1000] [--seed 0] [--out runs/speed-accuracy]

Every setting evaluates the same random genomes, one after the other in this process, as one batch
(timed after a compile on a small batch). Against the reference (the physical preset in float64, the
paper's protocol) it reports, for AND-ness and XOR-ness: the median and worst relative error, the
Spearman rank correlation, and the Jaccard overlap of the non-dominated sets of the whole sample.
A coarser `dt` keeps the simulated time (steps and record scaled), so the frequency bins stay the same.
(All pairs instead of the guarded lattice-bond search is measured by `benchmarks/shortcuts.py`: at this
batch it would take most of the benchmark's time.)
Writes `table.md`, `results.json` and `time_vs_error.png`.
"""

import argparse
import json
import pathlib
import time

import numpy as np

import jaxgran

jaxgran.configure()  # float64, JAXGRAN_CPU_DEVICES or one CPU device per core: before JAX starts
import jax  # noqa: E402
from jaxgran.search import nsga2  # noqa: E402

REFERENCE = jaxgran.physical()


def retimed(scene, factor: float, **changes):
    """`scene` with `dt` times `factor` over the same simulated time."""
    return scene.replace(dt=scene.time_step * factor, steps=round(scene.steps / factor),
                         record_start=round(scene.record_start / factor), **changes)


SETTINGS = {
    "reference (physical, float64, dt=D/40)": REFERENCE,
    "float32": REFERENCE.replace(dtype="float32"),
    "dt x2": retimed(REFERENCE, 2),
    "dt x4": retimed(REFERENCE, 4),
    "dt / 2": retimed(REFERENCE, 0.5),
    "steps 6000 / record 3000": REFERENCE.replace(steps=6000, record_start=3000),
    "steps 4000 / record 2000": REFERENCE.replace(steps=4000, record_start=2000),
    "FIRE tolerance x1e3": REFERENCE.replace(fire_tolerance=REFERENCE.fire_tol * 1e3),
    "gecco2022 contact model": jaxgran.gecco2022(),
    "float32, dt x2": retimed(REFERENCE, 2, dtype="float32"),
    "float32, dt x4": retimed(REFERENCE, 4, dtype="float32"),
    "fast preset": jaxgran.fast(),
}


def spearman(a: np.ndarray, b: np.ndarray) -> float:
    rank = lambda x: np.argsort(np.argsort(x))
    return float(np.corrcoef(rank(a), rank(b))[0, 1])


def front(f: np.ndarray) -> set:
    return set(np.flatnonzero(np.asarray(nsga2.non_dominated_rank(f)) == 0).tolist())


def measure(scene, genomes):
    jaxgran.evaluate(genomes[:8], scene)  # compile
    start = time.perf_counter()
    out = jaxgran.evaluate(genomes, scene)
    return out, (time.perf_counter() - start) / len(genomes)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--samples", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--only", nargs="+", default=None, metavar="SETTING",
                        help="measure only the settings whose names contain one of these (and the reference)")
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("runs/speed-accuracy"))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    genomes = np.random.default_rng(args.seed).integers(0, 2, (args.samples, REFERENCE.n_disks))
    rows, ref, ref_time = [], None, None
    reference_name = next(iter(SETTINGS))
    for name, scene in SETTINGS.items():
        if args.only and name != reference_name and not any(o in name for o in args.only):
            continue
        out, seconds = measure(scene, genomes)
        f = np.stack([out.andness, out.xorness], -1)
        if ref is None:
            ref, ref_time, ref_front = f, seconds, front(f)
        ok = out.valid
        err = np.abs(f[ok] / ref[ok] - 1)
        row = {"setting": name, "ms_per_eval": 1e3 * seconds, "speedup": ref_time / seconds,
               "invalid": int((~ok).sum()), "fallback": float(out.exact_fallback.mean())}
        for i, obj in enumerate(("and", "xor")):
            row[f"{obj}_median_rel_error"] = float(np.median(err[:, i]))
            row[f"{obj}_worst_rel_error"] = float(err[:, i].max())
            row[f"{obj}_spearman"] = spearman(f[ok, i], ref[ok, i])
        fr = front(np.where(ok[:, None], f, -np.inf))
        row["front_jaccard"] = len(fr & ref_front) / len(fr | ref_front)
        rows.append(row)
        print(json.dumps(row), flush=True)

    head = ("| setting | ms/eval | speed-up | AND median / worst rel. error | AND Spearman | "
            "XOR median / worst rel. error | XOR Spearman | front Jaccard | invalid | fallback |")
    lines = [head, "|" + "---|" * 10]
    for r in rows:
        lines.append(f"| {r['setting']} | {r['ms_per_eval']:.1f} | {r['speedup']:.2f}x | "
                     f"{r['and_median_rel_error']:.1e} / {r['and_worst_rel_error']:.1e} | {r['and_spearman']:.4f} | "
                     f"{r['xor_median_rel_error']:.1e} / {r['xor_worst_rel_error']:.1e} | {r['xor_spearman']:.4f} | "
                     f"{r['front_jaccard']:.2f} | {r['invalid']} | {100 * r['fallback']:.1f}% |")
    table = "\n".join(lines)
    (args.out / "table.md").write_text(f"{args.samples} random genomes, seed {args.seed}, "
                                       f"devices {len(jax.devices())}\n\n{table}\n")
    (args.out / "results.json").write_text(json.dumps(rows, indent=1))
    print(table)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 4.5), constrained_layout=True)
    for i, r in enumerate(rows[1:]):
        worst = max(r["and_median_rel_error"], r["xor_median_rel_error"])
        ax.scatter(r["ms_per_eval"], max(worst, 1e-16), color=f"C{i % 10}", marker="os^D"[i // 10],
                   label=r["setting"])
    ax.axvline(rows[0]["ms_per_eval"], color="k", ls=":", label="reference time")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("time per evaluation (ms, FIRE + 6 driven runs)")
    ax.set_ylabel("median relative error (worse of AND, XOR)")
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1, 0.5))
    fig.savefig(args.out / "time_vs_error.png", dpi=120)


if __name__ == "__main__":
    main()
