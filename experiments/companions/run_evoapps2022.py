"""The EvoApplications 2022 experiment reproduced and judged: is stiffness more evolvable than mass?

    python experiments/companions/run_evoapps2022.py [--out runs/evoapps2022] [--runs 10] [--generations 200]
                                          [--population 50] [--confirm 16] [--models mass stiffness]
                                          [--gates AND XOR]
                                          [--authors PATH [--judge-materials 10] [--judge-draws 2]
                                                          [--judge-replicas 16] [--judge-workers 2] [--judge-seed 0]]

Each arm (model x gate) is a run folder `--out/<model>_<gate>` of `jaxgran.search.runs.evoapps2022`
(their AFPO and settings; re-running resumes, skips what is finished and refuses changed settings), all
with the same seeds. Then, per gate, the two models' confirmed final bests are compared by a one-sided
Mann-Whitney U test (H1: the stiffness runs' bests are larger), and `--out/comparison.json` and
`--out/curves.png` (best and mean fitness per generation, mean and std over runs, the models side by
side) are written; in `comparison.json` null is a best invalid on its fresh replicas (ranked below every
valid one), or a median that falls on one. The arms committed under docs/evoapps2022 hold their
generations logs: `--out docs/evoapps2022` reads them back, and with more `--generations` extends them.

With `--authors PATH` (a checkout of github AtoosaParsa/AcousticLogicGates), the authors' own simulator then
judges our mass model (`authors_code.judge_mass_model`: `--judge-materials` mass genomes, all light, all
heavy, then random ones drawn with `--judge-seed`; `--judge-draws` trajectories of theirs per case against
`--judge-replicas` replicas of ours, on `--judge-workers` processes), into `--out/authors/authors.json`; a
judgement made with the same settings is read back. Until 2026-12-24 this was the script
`judge_mass_model.py`.
"""

import argparse
import pathlib
import sys

import jaxgran

jaxgran.configure()
import numpy as np  # noqa: E402
from scipy import stats  # noqa: E402

from jaxgran.search.runs import evoapps2022, run_folder  # noqa: E402

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "paper"))  # authors_code.py
import authors_code  # noqa: E402


def _number(value) -> float | None:
    return float(value) if np.isfinite(value) else None


def compare(out: pathlib.Path, summaries: dict) -> dict:
    """Per gate: both models' confirmed bests, medians, and the one-sided Mann-Whitney p (stiffness > mass).
    An invalid best (on its fresh replicas) ranks below every valid one; in `comparison.json` it is null,
    and a median is null where it falls on an invalid best."""
    result = {}
    for gate in sorted({g for _, g in summaries}):
        arms = {m: summaries[(m, gate)] for m in evoapps2022.MODELS if (m, gate) in summaries}
        values = {m: [b["confirmed"][s["objective"]] if b["confirmed"]["valid"] else -np.inf for b in s["bests"]]
                  for m, s in arms.items()}  # an invalid best ranks below every valid one
        entry = {m: {"confirmed_bests": [_number(x) for x in v], "median": _number(np.median(v))}
                 for m, v in values.items()}
        if len(values) == 2:
            test = stats.mannwhitneyu(values["stiffness"], values["mass"], alternative="greater")
            entry["mann_whitney"] = {"U": float(test.statistic), "p_stiffness_greater": float(test.pvalue)}
        result[gate] = entry
    run_folder.write_json(out / "comparison.json", result)
    return result


def plot(out: pathlib.Path, arms: list) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    gates = sorted({g for _, g in arms})
    fig, axes = plt.subplots(1, len(gates), figsize=(5.5 * len(gates), 4), squeeze=False)
    for ax, gate in zip(axes[0], gates):
        for model, colour in zip(evoapps2022.MODELS, ("tab:orange", "tab:blue")):
            if (model, gate) not in arms:
                continue
            with np.load(out / f"{model}_{gate}" / "history.npz") as h:
                for key, style in (("best", "-"), ("mean", ":")):
                    curve = h[key]  # [generations, runs]
                    m, s = curve.mean(1), curve.std(1)
                    ax.plot(m, style, color=colour, label=f"{model}: {key}")
                    ax.fill_between(np.arange(len(m)), m - s, m + s, color=colour, alpha=0.15 if key == "best" else 0.05)
        ax.set(xlabel="generation", ylabel=f"{gate}-ness (w = 7), search values", title=f"{gate}: mean ± std over runs")
        ax.legend(fontsize=8)
    fig.tight_layout()
    run_folder.save_figure(fig, out / "curves.png", dpi=120)
    plt.close(fig)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("runs/evoapps2022"))
    parser.add_argument("--runs", type=int, default=10)
    parser.add_argument("--generations", type=int, default=200)
    parser.add_argument("--population", type=int, default=50)
    parser.add_argument("--confirm", type=int, default=16)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--models", nargs="+", default=list(evoapps2022.MODELS), choices=evoapps2022.MODELS)
    parser.add_argument("--gates", nargs="+", default=list(evoapps2022.GATES), choices=evoapps2022.GATES)
    parser.add_argument("--authors", type=pathlib.Path,
                        help="a checkout of AtoosaParsa/AcousticLogicGates: their simulator judges our mass model")
    parser.add_argument("--judge-materials", type=int, default=10, help="with --authors: mass genomes judged")
    parser.add_argument("--judge-draws", type=int, default=2, help="with --authors: their trajectories per case")
    parser.add_argument("--judge-replicas", type=int, default=16, help="with --authors: our replicas per material")
    parser.add_argument("--judge-workers", type=int, default=2, help="with --authors: processes running their code")
    parser.add_argument("--judge-seed", type=int, default=0, help="with --authors: the random genomes' seed")
    args = parser.parse_args()
    arms = [(m, g) for g in args.gates for m in args.models]
    judge = dict(materials=args.judge_materials, draws=args.judge_draws, replicas=args.judge_replicas,
                 workers=args.judge_workers)
    try:
        if args.authors is not None:  # refused before any work
            authors_code.check(args.authors, authors_code.MASS_CODE, **judge)
            authors_code.held(args.out / "authors" / "authors.json", args.authors, args.judge_draws,
                              args.judge_replicas, authors_code.mass_genomes(args.judge_materials, args.judge_seed))
        configs = {arm: evoapps2022.default_config(model=arm[0], gate=arm[1], runs=args.runs, seed=args.seed,
                                                   generations=args.generations, population=args.population,
                                                   confirm=args.confirm) for arm in arms}
        summaries = {arm: evoapps2022.run(args.out / f"{arm[0]}_{arm[1]}", config) for arm, config in configs.items()}
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    result = compare(args.out, summaries)
    plot(args.out, arms)
    for gate, entry in result.items():
        line = ", ".join(f"{m} median {entry[m]['median']:.3g}" for m in evoapps2022.MODELS if m in entry)
        test = entry.get("mann_whitney")
        print(f"{gate}: {line}" + (f"; one-sided Mann-Whitney p (stiffness > mass) = {test['p_stiffness_greater']:.3g}"
                                   if test else ""))
    if args.authors is not None:  # after the arms
        try:
            authors_code.judge_mass_model(args.authors, args.out, seed=args.judge_seed, **judge)
        except ValueError as error:
            print(f"error: {error}", file=sys.stderr)
            return 2
    print(f"results in {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
