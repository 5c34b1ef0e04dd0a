"""The GECCO 2022 paper reproduced by one command: every part run, confirmed, and set beside the paper.

    python experiments/paper/reproduce_paper.py [--out runs/paper] [--preset gecco2022|physical ...]
                                          [--docs docs/paper] [--tiny]

For each preset (both by default: the paper's model gecco2022, then physical), in order
(`jaxgran.search.runs.paper`): NSGA-II 5 x 50 x 250; the random search, 5000 materials; the chosen material's
Figs. 5 and 6; the half-adder search. Each part is a run folder `--out/<preset>/<part>`: re-running the
command resumes where it stopped, skips what is finished and refuses changed settings. Then it copies
what the page needs into `--docs` (small files) and writes the page beside it (docs/paper.md).
`--tiny` runs every part at a smoke test's sizes (`paper.TINY`), for checking the command.
The authors' simulator judges our gecco2022 front separately: `python experiments/paper/judge_with_authors.py`.
"""

import argparse
import pathlib
import sys

import jaxgran

jaxgran.configure()  # float64, JAXGRAN_CPU_DEVICES or one CPU device per core: before JAX starts
from jaxgran.search.runs import paper  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("runs/paper"))
    parser.add_argument("--preset", nargs="+", default=list(paper.PRESETS), choices=paper.PRESETS)
    parser.add_argument("--docs", type=pathlib.Path, default=pathlib.Path("docs/paper"),
                        help="where the page's files go; the page is written beside it (<docs>.md)")
    parser.add_argument("--tiny", action="store_true", help="a smoke test's sizes (paper.TINY)")
    args = parser.parse_args()
    try:
        timing = paper.run(args.out, tuple(args.preset), args.docs, tiny=args.tiny)
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    total = sum(t["wall_seconds"] for t in timing.values())
    print(f"done: {total / 60:.1f} min of parts; page {args.docs.parent / (args.docs.name + '.md')}, runs in {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
