"""Where to look for a full adder: random materials measured in several layouts (docs/search.md,
"Beyond the paper").

    python experiments/studies/screen_full_adder.py [--samples 256] [--seed 0] [--set FIELD=VALUE ...]
                                            [--out runs/full-adder-screen.json]

A full adder reads three inputs under the superposed drive: the carry (MAJ3) at the first tone, the sum
(XOR3) at the second. For each layout (the three input disks, the two tones; physical model, 5 x 6 sheet,
output disk 27) the same `--samples` random materials are measured once (`Objective(("MAJ3", "XOR3"),
"contrast")`, replica 0), and the distribution of min(carry, sum) contrast is printed: its 90th and
99th percentiles and its best. The layout with the best upper tail seeds the full-adder search; a
random sample's tail is where a search starts from, not where it ends, so the screen only ranks.
"""

import argparse
import pathlib
import sys
import time

import jaxgran

jaxgran.configure()
import numpy as np  # noqa: E402

from jaxgran.cli import parse_assignments  # noqa: E402
from jaxgran.search.objectives import Objective  # noqa: E402
from jaxgran.search.runs import run_folder  # noqa: E402

INPUTS = ((1, 3, 5), (0, 2, 4), (0, 1, 2), (2, 3, 4))
TONES = ((7.0, 10.0), (10.0, 7.0), (13.5, 41.5))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--samples", type=int, default=256)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                        help="a Scene change for every layout (e.g. a shorter record for a smoke test)")
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("runs/full-adder-screen.json"))
    args = parser.parse_args()
    try:
        if args.samples < 1:
            raise ValueError(f"--samples must be at least 1, got {args.samples}")
        base = jaxgran.physical()
        base = base.replace(**parse_assignments(base, args.set))
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    goal = Objective(("MAJ3", "XOR3"), "contrast")
    genomes = np.random.default_rng(args.seed).integers(0, 2, (args.samples, base.n_disks))
    rows = []
    for inputs in INPUTS:
        for tones in TONES:
            start = time.perf_counter()
            f = goal(genomes, base.replace(input_disks=inputs, frequencies=tones), replicas=1, seed=args.seed)
            valid = np.isfinite(f).all(-1)
            worst = np.where(valid, f.min(-1), 0.0)
            row = {"input_disks": list(inputs), "frequencies": list(tones), "valid": int(valid.sum()),
                   "p90": float(np.percentile(worst, 90)), "p99": float(np.percentile(worst, 99)),
                   "best": float(worst.max()), "best_genome": "".join(map(str, genomes[worst.argmax()])),
                   "best_carry_sum": [float(v) for v in f[worst.argmax()]], "seconds": time.perf_counter() - start}
            rows.append(row)
            print(f"inputs {inputs} tones {tones}: min(carry, sum) p90 {row['p90']:.3g}, p99 {row['p99']:.3g}, "
                  f"best {row['best']:.3g} (carry {row['best_carry_sum'][0]:.3g}, sum {row['best_carry_sum'][1]:.3g}); "
                  f"{row['valid']}/{args.samples} valid, {row['seconds']:.0f} s", flush=True)
    run_folder.write_json(args.out, {"samples": args.samples, "seed": args.seed, "layouts": rows})
    print(f"results in {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
