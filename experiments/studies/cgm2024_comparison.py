"""The gradient paper's claim on its own crystal, at equal wall time (issue 36, item 3).

    python experiments/studies/cgm2024_comparison.py [--pilot] [--seeds 10] [--epochs 500] [--population 16]
        [--confirm 16] [--methods adam_protocol adam cmaes real_coded_ga random] [--workers 1]
        [--out runs/cgm2024-comparison] [--mirror docs/gradients/cgm2024/results.json]
        [--results docs/gradients/cgm2024.json]

Per seed: their protocol (CGM-Torch's train.py: Adam at 1e-3, MultiStepLR [150, 300, 400] x 0.1 per
epoch, 6 windows of 3000 steps per epoch, the L1 loss on the probe's energy; `jaxgran.search.runs.cgm2024`)
for `--epochs`, then our Adam on the exact gradient of AND-ness, CMA-ES, a real-coded GA and random
search, each on AND-ness for the protocol's wall time of that seed; every method's best confirmed on
`--confirm` fresh replicas (AND-ness with chaos flags). The run folder (`--out`) resumes: the protocol by
epoch, the others per (method, seed); more seeds and methods may be added. `--workers W` runs W seeds at
once, each in its own process pinned to its own core (so each seed's wall time is still its own).
`--mirror` keeps a copy of the folder's results (default docs/gradients/cgm2024/results.json, to commit;
none with `--pilot`): a new folder of the same settings is rebuilt from it, so that finished seeds outlive
a machine. `--results` gets the problem file (the row of docs/gradients/summary.json, with the loss
curves and provenance: `jaxgran.search.runs.gradients_page` reads it); `--pilot` marks it as a reduced
budget.
"""

import argparse
import pathlib

import jaxgran

jaxgran.configure()  # float64, one CPU device per core: before JAX starts

from jaxgran.search.runs import cgm2024  # noqa: E402

FULL = dict(seeds=10, epochs=cgm2024.Protocol().epochs, confirm=cgm2024.confirm.REPLICAS)  # the claim's test
PILOT = dict(seeds=2, epochs=3, confirm=4)  # what 2 shared cores ran on 2026-12-24 (docs/gradients/cgm2024.json)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, help=f"default {FULL['seeds']} ({PILOT['seeds']} with --pilot)")
    parser.add_argument("--epochs", type=int, help=f"default {FULL['epochs']} ({PILOT['epochs']} with --pilot)")
    parser.add_argument("--population", type=int, default=16)
    parser.add_argument("--confirm", type=int, help=f"default {FULL['confirm']} ({PILOT['confirm']} with --pilot)")
    parser.add_argument("--methods", nargs="+", default=list(cgm2024.METHODS))
    parser.add_argument("--out", type=pathlib.Path, help="default runs/cgm2024-comparison (runs/cgm2024-pilot)")
    parser.add_argument("--results", type=pathlib.Path, default=pathlib.Path("docs/gradients/cgm2024.json"))
    parser.add_argument("--workers", type=int, default=1, help="seeds run at once, one process and core each")
    parser.add_argument("--mirror", type=pathlib.Path, help="a copy of the run folder's results to commit, read "
                        "when the folder has none (default docs/gradients/cgm2024/results.json; none with --pilot)")
    parser.add_argument("--pilot", action="store_true", help="a reduced budget, so labelled in the results")
    args = parser.parse_args()
    budget = PILOT if args.pilot else FULL
    config = {name: budget[name] if getattr(args, name) is None else getattr(args, name)
              for name in ("seeds", "epochs", "confirm")}
    config.update(population=args.population, methods=args.methods)
    args.out = args.out or pathlib.Path("runs/cgm2024-pilot" if args.pilot else "runs/cgm2024-comparison")
    if args.mirror is None and not args.pilot:
        args.mirror = pathlib.Path("docs/gradients/cgm2024/results.json")
    try:
        config = cgm2024.compare_config(**config)
        results = cgm2024.compare(args.out, config, args.workers, args.mirror)
    except ValueError as error:
        parser.exit(2, f"error: {error}\n")
    args.results.parent.mkdir(parents=True, exist_ok=True)
    row = cgm2024.write_results(args.results, args.out, results, config, args.pilot)
    print({name: {k: m[k] for k in ("confirmed", "wall_s")} for name, m in row["methods"].items()})
    print(f"results in {args.out} and {args.results}")


if __name__ == "__main__":
    main()
