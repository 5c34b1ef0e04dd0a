"""Gradients against black-box search on a problem of 100 parameters: the paper's XOR on a 10x10 sheet
at a small drive, at equal wall time (issue 36, item 4).

    python experiments/studies/large_sheet_comparison.py [--pilot] [--seeds 10] [--budget-s 60]
        [--rows 10] [--cols 10] [--amplitude 1e-5] [--frequency 10] [--learning-rate 0.05]
        [--population 16] [--confirm 16] [--methods adam hybrid feasible_ascent cmaes
        real_coded_ga random]
        [--out runs/large-sheet-comparison] [--results docs/gradients/large_sheet.json]

Per seed, each method for `--budget-s` seconds of wall time on the linear-response XOR-ness
(`jaxgran.search.runs.large_sheet`): Adam on one design, the hybrid (CMA-ES, then Adam from its best),
the feasible ascent (Polyak steps to G11 = 0, then up along that set), CMA-ES, a real-coded GA and
random search; every best confirmed by the driven runs on `--confirm` fresh replicas. The run folder
(`--out`) resumes per (method, seed); more seeds and methods may be added. `--results` gets
the problem file (the row of docs/gradients/summary.json: `jaxgran.search.runs.gradients_page` reads it);
`--pilot` runs a reduced budget and marks it so. It runs on one CPU device (every search is one design
or one generation at a time; the committed result ran pinned to one core, `taskset -c 1`).
"""

import argparse
import pathlib

import jaxgran

jaxgran.configure(cpu_devices=1)  # float64, one CPU device: before JAX starts

from jaxgran.search.runs import large_sheet  # noqa: E402

PILOT = dict(seeds=2, budget_s=5.0, confirm=4)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    defaults = large_sheet.compare_config()
    for name in ("seeds", "budget_s", "rows", "cols", "amplitude", "frequency", "learning_rate", "population",
                 "confirm"):
        kind = int if isinstance(defaults[name], int) else float
        pilot = f" ({PILOT[name]:g} with --pilot)" if name in PILOT else ""
        parser.add_argument("--" + name.replace("_", "-"), type=kind, help=f"default {defaults[name]:g}{pilot}")
    parser.add_argument("--methods", nargs="+", default=list(large_sheet.METHODS))
    parser.add_argument("--out", type=pathlib.Path, help="default runs/large-sheet-comparison (runs/large-sheet-pilot)")
    parser.add_argument("--results", type=pathlib.Path, default=pathlib.Path("docs/gradients/large_sheet.json"))
    parser.add_argument("--pilot", action="store_true", help="a reduced budget, so labelled in the results")
    args = parser.parse_args()
    config = {name: getattr(args, name) for name in defaults if name != "methods" and getattr(args, name) is not None}
    if args.pilot:
        config = {**PILOT, **config}
    config["methods"] = args.methods
    out = args.out or pathlib.Path("runs/large-sheet-pilot" if args.pilot else "runs/large-sheet-comparison")
    try:
        config = large_sheet.compare_config(**config)
        results = large_sheet.compare(out, config)
    except ValueError as error:
        parser.exit(2, f"error: {error}\n")
    args.results.parent.mkdir(parents=True, exist_ok=True)
    row = large_sheet.write_results(args.results, out, results, config, args.pilot)
    print({name: {k: m[k] for k in ("confirmed", "wall_s")} for name, m in row["methods"].items()})
    print(f"results in {out} and {args.results}")


if __name__ == "__main__":
    main()
