"""What a number means under chaos: the measurements behind docs/chaos.md.

    python experiments/studies/chaos_study.py [--samples 1000] [--replicas 4] [--out runs/chaos]

Four studies, each written to the run folder as JSON (and the last two as figures), with markdown tables
printed at the end. The folder is held as a run folder (`run_folder.hold`): `config.json` records
`--samples` and `--replicas` with the results, and a rerun with other settings is refused (use another
--out) instead of reusing results measured with the old ones; a finished study is read back.
`median_spread_of_chaotic` is null where no case is chaotic.

1. `nudge.json`: the genomes whose chaos was measured on the authors' simulator, relaxed positions
   nudged by 1e-13 D (replicas at jitter 1e-13): which gains move, and by how much, in both presets.
2. `share.json`: the chaotic share of each case on `--samples` uniform random materials, both presets,
   `--replicas` replicas at the default jitter; `spread.png`, the distribution of the replicas' relative
   spread per case (the gap between regular and chaotic cases that the chaos criterion sits in).
   Done in chunks of 100 genomes, checkpointed (`share_*.npz`): a killed run resumes.
3. `sem.json`, `sem.png`: the error of the replica mean against R, measured over disjoint groups of 64
   replicas of chaotic genomes, against `std/sqrt(R)`.
4. `jitter.json`: the replica spread and mean of chaotic cases at jitters from 1e-13 D to 1e-8 D.
"""

from __future__ import annotations

import argparse
import pathlib
import sys

import jaxgran

jaxgran.configure()

import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

from jaxgran import evaluation, measurement  # noqa: E402
from jaxgran.search.runs import run_folder  # noqa: E402

# Measured on the authors' simulator (github AtoosaParsa/gecco-2022 at 342037e, folder AND-XOR): relaxed
# positions nudged by normal noise of std 1e-13 D, the runs at w = 10 repeated.
AUTHORS = {
    "100111110001111000011110100000": {"eps0": (0.778482, 0.157582, 0.404228), "nudged": (0.871923, 0.157582, 0.459181)},
    "111001000010101011101001111111": {"eps0": (0.098504, 0.075916, 0.057514), "nudged": (0.098504, 0.074026, 0.047598)},
    "001010111010000101101001000010": {"eps0": (0.567102, 0.356128, 0.0365678), "nudged": (0.567102, 0.356128, 0.0365682)},
}
CHAOTIC = list(AUTHORS)[:2] + ["011010011101000110101100101101"]


def nudge() -> dict:
    out = {}
    for name in ("gecco2022", "physical"):
        e = evaluation.evaluate(list(AUTHORS), jaxgran.preset(name), replicas=3, jitter=1e-13)
        out[name] = {g: {"gains_w10_per_replica": e.replica_gains[i, :, -1].tolist(),
                         "relative_spread_w10": (e.gains_std[i, -1] / e.gains[i, -1]).tolist(),
                         "chaotic_w10": e.chaotic[i, -1].tolist()} for i, g in enumerate(AUTHORS)}
    return out


def share(out: pathlib.Path, samples: int, replicas: int) -> dict:
    genomes = np.random.default_rng(2026).integers(0, 2, (samples, 30))
    result = {}
    for name in ("physical", "gecco2022"):
        path = out / f"share_{name}.npz"
        saved = dict(np.load(path)) if path.exists() else {"spread": np.zeros((0, 2, 3)), "valid": np.zeros(0, bool)}
        spread, valid = list(saved["spread"]), list(saved["valid"])
        for start in tqdm(range(len(spread), samples, 100), desc=f"chaotic share, {name}", unit="100 genomes"):
            e = evaluation.evaluate(genomes[start:start + 100], jaxgran.preset(name), replicas=replicas)
            spread += list(e.gains_std / e.gains)
            valid += list(e.valid)
            run_folder.write_atomic(path, lambda file: np.savez(file, spread=np.array(spread), valid=np.array(valid)))
        spread, valid = np.array(spread)[np.array(valid)], np.array(valid)
        threshold = measurement.CHAOS_FACTOR * measurement.chaos_floor(jaxgran.preset(name), measurement.JITTER["float64"])
        chaotic = spread > threshold
        result[name] = {
            "samples": int(len(valid)), "valid": int(valid.sum()), "replicas": replicas,
            "threshold": threshold,
            "chaotic_share": {f"{w:g}": {c: float(chaotic[:, f, i].mean())
                                          for i, c in enumerate(measurement.case_names(chaotic.shape[-1]))}
                              for f, w in enumerate(jaxgran.preset(name).frequencies)},
            "any_case_chaotic": float(chaotic.any((1, 2)).mean()),
            "median_spread_of_chaotic": float(np.median(spread[chaotic])) if chaotic.any() else None,  # null: none
            "log10_spread_histogram": {"edges": list(range(-16, 1)),
                                       "counts": np.histogram(np.log10(np.maximum(spread, 1e-16)),
                                                              bins=np.arange(-16, 1))[0].tolist()},
            "spread": spread.tolist(),
        }
    return result


def sem(group: int = 64, chunks=(2, 4, 8, 16, 32)) -> dict:
    e = evaluation.evaluate(CHAOTIC, jaxgran.physical(), replicas=group * 2, seed=5)
    chaotic = e.chaotic
    values = e.replica_gains[:, 1:]  # the jittered replicas only: exchangeable draws
    rows = []
    for r in chunks:
        groups = values[:, : (values.shape[1] // r) * r].reshape(values.shape[0], -1, r, *values.shape[2:])
        means = groups.mean(2)  # [G, groups, F, 3]
        measured = means.std(1, ddof=1) / np.abs(e.gains)
        predicted = values.std(1, ddof=1) / np.sqrt(r) / np.abs(e.gains)
        rows.append({"R": r, "groups": int(groups.shape[1]),
                     "measured_relative_error": float(np.median(measured[chaotic])),
                     "std_over_sqrt_R": float(np.median(predicted[chaotic]))})
    return {"genomes": CHAOTIC, "replicas": int(values.shape[1]), "rows": rows}


def jitter_scan(sizes=(1e-13, 1e-12, 1e-11, 1e-10, 1e-9, 1e-8), replicas: int = 16) -> dict:
    rows = []
    for i, size in enumerate(sizes):
        e = evaluation.evaluate(CHAOTIC, jaxgran.physical(), replicas=replicas, jitter=size, seed=100 + i)
        rows.append({"jitter": size, "gains": e.gains.tolist(), "gains_std": e.gains_std.tolist(),
                     "chaotic": e.chaotic.tolist()})
    return {"genomes": CHAOTIC, "replicas": replicas, "rows": rows}


def figures(out: pathlib.Path, results: dict):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True, constrained_layout=True)
    for ax, (name, r) in zip(axes, results["share"].items()):
        spread = np.log10(np.maximum(np.array(r["spread"]), 1e-16))
        for f, w in enumerate((7, 10)):
            for i, c in enumerate(measurement.case_names(spread.shape[-1])):
                ax.hist(spread[:, f, i], bins=np.arange(-16, 0.25, 0.5), histtype="step", label=f"case {c}, w={w}")
        ax.axvline(np.log10(r["threshold"]), color="k", ls="--", label="chaos threshold")
        ax.set(title=f"{name}: {r['samples']} random materials, {r['replicas']} replicas",
               xlabel="log10(replica std / mean) of a gain", ylabel="cases")
    axes[0].legend(fontsize=7)
    run_folder.save_figure(fig, out / "spread.png", dpi=120)
    fig, ax = plt.subplots(figsize=(5, 4), constrained_layout=True)
    rows = results["sem"]["rows"]
    ax.loglog([r["R"] for r in rows], [r["measured_relative_error"] for r in rows], "o-", label="measured")
    ax.loglog([r["R"] for r in rows], [r["std_over_sqrt_R"] for r in rows], "k--", label="std / sqrt(R)")
    ax.set(xlabel="replicas R", ylabel="relative error of the mean gain (median, chaotic cases)")
    ax.legend()
    run_folder.save_figure(fig, out / "sem.png", dpi=120)
    plt.close("all")


def tables(results: dict) -> str:
    lines = ["| preset | case | w = 7 | w = 10 |", "|---|---|---|---|"]
    for name, r in results["share"].items():
        for c in r["chaotic_share"]["7"]:  # the cases it measured
            lines.append(f"| {name} | {c} | {r['chaotic_share']['7'][c]:.1%} | {r['chaotic_share']['10'][c]:.1%} |")
        median = "-" if r["median_spread_of_chaotic"] is None else f"{r['median_spread_of_chaotic']:.2%}"
        lines.append(f"| {name} | any case | {r['any_case_chaotic']:.1%} (median spread of a chaotic gain "
                     f"{median}) | |")
    lines += ["", "| R | groups | measured error of the mean | std/sqrt(R) |", "|---|---|---|---|"]
    lines += [f"| {r['R']} | {r['groups']} | {r['measured_relative_error']:.2e} | {r['std_over_sqrt_R']:.2e} |"
              for r in results["sem"]["rows"]]
    lines += ["", "| jitter (D) | median relative spread, chaotic cases | mean gains (w = 10, genome 1) |", "|---|---|---|"]
    for r in results["jitter"]["rows"]:
        spread = np.array(r["gains_std"]) / np.array(r["gains"])
        lines.append(f"| {r['jitter']:g} | {np.median(spread[np.array(r['chaotic'])]):.2e} | "
                     + " / ".join(f"{g:.4f}" for g in r["gains"][0][1]) + " |")
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--samples", type=int, default=1000)
    parser.add_argument("--replicas", type=int, default=4)
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("runs/chaos"))
    args = parser.parse_args()
    studies = (("nudge", nudge), ("share", lambda: share(args.out, args.samples, args.replicas)),
               ("sem", sem), ("jitter", jitter_scan))
    try:
        if not (args.out / run_folder.CONFIG).exists() and any((args.out / f"{n}.json").exists() for n, _ in studies):
            raise ValueError(f"{args.out} holds results without their settings ({run_folder.CONFIG}); use another --out")
        with run_folder.hold(args.out, {"samples": args.samples, "replicas": args.replicas}):
            results = {}
            for name, study in studies:
                path = args.out / f"{name}.json"
                if not path.exists():
                    run_folder.write_json(path, study())
                results[name] = run_folder.read_json(path)
            figures(args.out, results)
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print(tables(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
