"""Gradient design against black-box search: every comparison, then docs/gradients.md (issue 36).

    python experiments/studies/gradients.py [--only cgm2024 straight_through] [--page-only]
        [--docs docs] [--pilot]

Runs each study of `STUDIES` with its own defaults (each is a resumable run folder under runs/: a killed
run picks up where it stopped, a finished one is read back), each writing its problem file under
`--docs`/gradients/; then, from every problem file there (`gradients_page.collect`), writes
`--docs`/gradients/summary.json and `--docs`/gradients.md. `--page-only` rewrites the page and summary
from the committed problem files without running anything; `--pilot` passes `--pilot` (a reduced budget,
so marked on the page) to every study.
"""

from __future__ import annotations

import argparse
import pathlib
import subprocess
import sys

from jaxgran.search.runs import gradients_page, run_folder

HERE = pathlib.Path(__file__).resolve().parent
STUDIES = {  # name: (script, its problem-file option)
    "cgm2024": ("cgm2024_comparison.py", "--results"),
    "straight_through": ("straight_through.py", "--json"),
    "large_sheet": ("large_sheet_comparison.py", "--results"),
}


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--only", nargs="+", choices=tuple(STUDIES), default=tuple(STUDIES))
    parser.add_argument("--page-only", action="store_true")
    parser.add_argument("--pilot", action="store_true")
    parser.add_argument("--docs", type=pathlib.Path, default=pathlib.Path("docs"))
    args = parser.parse_args()
    folder = args.docs / "gradients"
    if not args.page_only:
        for name in args.only:
            script, option = STUDIES[name]
            command = [sys.executable, str(HERE / script), option, str(folder / f"{name}.json")]
            subprocess.run(command + (["--pilot"] if args.pilot else []), check=True)
    folder.mkdir(parents=True, exist_ok=True)
    text, summary = gradients_page.of_folder(folder)
    run_folder.write_json(folder / gradients_page.SUMMARY, summary)
    run_folder.write_atomic(args.docs / "gradients.md", lambda f: f.write(text.encode()))
    print(f"{len(summary['problems'])} problems: {folder / gradients_page.SUMMARY}, {args.docs / 'gradients.md'}")


if __name__ == "__main__":
    main()
