"""The GECCO 2022 paper reproduced by one command: every part run, confirmed, and set beside the paper.

    python experiments/paper/reproduce_paper.py [--out runs/paper] [--preset gecco2022|physical ...]
                                          [--docs docs/paper] [--tiny]
                                          [--authors PATH [--judge-draws 4] [--judge-replicas 16] [--judge-workers 2]]

For each preset (both by default: the paper's model gecco2022, then physical), in order
(`jaxgran.search.runs.paper`): NSGA-II 5 x 50 x 250; the random search, 5000 materials; the chosen material's
Figs. 5 and 6; the half-adder search. Each part is a run folder `--out/<preset>/<part>`: re-running the
command resumes where it stopped, skips what is finished and refuses changed settings. Then it copies
what the page needs into `--docs` (small files) and writes the page beside it (docs/paper.md).
`--tiny` runs every part at a smoke test's sizes (`paper.TINY`), for checking the command.
With `--authors PATH` (a checkout of github AtoosaParsa/gecco-2022), the authors' own simulator then judges
our gecco2022 front (`authors_code.judge_front`: four materials of run 0, `--judge-draws` trajectories of
theirs per case against `--judge-replicas` replicas of ours, on `--judge-workers` processes), into
`--out/gecco2022/authors/authors.json`, before the page is written, which reports it; a judgement made
with the same settings is read back. Until 2026-12-24 this was the script `judge_with_authors.py`.
"""

import argparse
import pathlib
import sys

import jaxgran

jaxgran.configure()  # float64, JAXGRAN_CPU_DEVICES or one CPU device per core: before JAX starts
from jaxgran.search.runs import paper  # noqa: E402

import authors_code  # noqa: E402  (beside this file)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("runs/paper"))
    parser.add_argument("--preset", nargs="+", default=list(paper.PRESETS), choices=paper.PRESETS)
    parser.add_argument("--docs", type=pathlib.Path, default=pathlib.Path("docs/paper"),
                        help="where the page's files go; the page is written beside it (<docs>.md)")
    parser.add_argument("--tiny", action="store_true", help="a smoke test's sizes (paper.TINY)")
    parser.add_argument("--authors", type=pathlib.Path,
                        help="a checkout of AtoosaParsa/gecco-2022: their simulator judges our gecco2022 front")
    parser.add_argument("--judge-draws", type=int, default=4, help="with --authors: their trajectories per case")
    parser.add_argument("--judge-replicas", type=int, default=16, help="with --authors: our replicas per material")
    parser.add_argument("--judge-workers", type=int, default=2, help="with --authors: processes running their code")
    args = parser.parse_args()
    presets = tuple(args.preset)
    judge = dict(draws=args.judge_draws, replicas=args.judge_replicas, workers=args.judge_workers)
    try:
        if args.authors is not None:  # refused before any work
            if "gecco2022" not in presets:
                raise ValueError("--authors judges the gecco2022 front: --preset must include gecco2022")
            authors_code.check(args.authors, authors_code.FRONT_CODE, **judge)
            authors_code.held(args.out / "gecco2022" / "authors" / "authors.json", args.authors, args.judge_draws,
                              args.judge_replicas)
        timing = paper.run(args.out, presets, None if args.authors else args.docs, tiny=args.tiny)
        if args.authors is not None:  # after the parts it judges, before the page that reports it
            authors_code.judge_front(args.authors, args.out, **judge)
            paper.export(args.out, args.docs, presets)
            paper.write_page(args.docs)
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    total = sum(t["wall_seconds"] for t in timing.values())
    print(f"done: {total / 60:.1f} min of parts; page {args.docs.parent / (args.docs.name + '.md')}, runs in {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
