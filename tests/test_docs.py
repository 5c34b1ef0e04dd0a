"""The README's measured numbers name their date and command, and its relative links resolve (no JAX).

The rule for README.md's "## What it found" section (until the next "## " heading). The section is cut
into items: a bullet (a line starting "- ", with its indented continuation lines) or a paragraph (lines up
to a blank line or a bullet); images are skipped. An item holds a measured number if, once its code spans,
link targets and dates are removed, a digit is left that follows no letter or underscore (`w1` and
`gecco2022` are names, `0.54x` and `w = 10` are numbers). Such an item must
- name a command: a code span that starts with `python ` (e.g. `python experiments/studies/chaos_study.py
  --samples 1000`), and every `.py` file that command names must exist;
- name a date, YYYY-MM-DD, and a commit ("commit 1a2b3c4", 7 to 40 hex digits, a commit of this
  repository), itself or through a history header. A history header is a paragraph that starts
  "History: measured YYYY-MM-DD... at commit 1a2b3c4"; it dates the bullets that follow it, up to the
  next paragraph, as history. It needs no command of its own: the bullets under it still name theirs.
A new number without all three fails, as does a history paragraph that is not a header. No page of
the project names a session ("stop N"): dates and commits are what a reader can use.

Every relative link of README.md (`[text](path)`, images included) must point to an existing file, and a
`#fragment` into a markdown file to one of its headings (GitHub's anchors)."""

import pathlib
import re
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
README = ROOT / "README.md"

DATE = re.compile(r"\b\d{4}-\d{2}-\d{2}")
CODE = re.compile(r"`([^`]+)`")
LINK = re.compile(r"!?\[([^\]]*)\]\(([^)\s]+)\)")
NUMBER = re.compile(r"(?<![A-Za-z_\d])\d")
COMMIT = re.compile(r"\bcommit `?([0-9a-f]{7,40})\b")
HISTORY = re.compile(r"^History: measured (\d{4}-\d{2}-\d{2})\S* at commit `?([0-9a-f]{7,40})\b")
SESSION = re.compile(r"\bstops? \d+\b", re.I)


def section(text: str, title: str) -> str:
    """The body of the `## title` section of a markdown text."""
    match = re.search(rf"^## {re.escape(title)}\n(.*?)(?=^## |\Z)", text, re.S | re.M)
    assert match, f"README.md has no '## {title}' section"
    return match.group(1)


def items(body: str) -> list[tuple[str, str]]:
    """`(kind, text)` of each bullet ("bullet") and paragraph ("paragraph") of a section body, its lines
    joined by spaces (so a code span may wrap); images and fenced code are left out."""
    out, kind, lines, fenced = [], None, [], False

    def flush():
        if lines:
            out.append((kind, " ".join(line.strip() for line in lines)))
        lines.clear()

    for line in body.splitlines():
        if line.startswith("```"):
            flush()
            fenced = not fenced
            continue
        if fenced:
            continue
        if not line.strip():
            flush()
        elif line.startswith("- "):
            flush()
            kind = "bullet"
            lines.append(line[2:])
        elif line.startswith("!["):
            flush()
        elif line.startswith(" ") and lines and kind == "bullet":
            lines.append(line)
        else:
            if kind == "bullet" and lines:
                flush()
            kind = "paragraph" if not lines else kind
            lines.append(line)
    flush()
    return out


def bare(text: str) -> str:
    """The text without code spans, link targets and dates: what is left is prose and its numbers."""
    text = CODE.sub(" ", text)
    text = LINK.sub(lambda m: m.group(1), text)
    return DATE.sub(" ", text)


def commands(text: str) -> list[str]:
    return [c for c in CODE.findall(text) if c.startswith("python ")]


def problems(body: str) -> list[str]:
    """What breaks the rule in a section body (empty if nothing)."""
    found, history = [], None
    for kind, text in items(body):
        header = HISTORY.search(text)
        if kind == "paragraph":
            history = header.group(1) if header else None
            if header:
                continue
        if not NUMBER.search(bare(text)):
            continue
        head = text[:70] + "..."
        if not commands(text):
            found.append(f"no `python ...` command: {head}")
        if not (DATE.search(text) and COMMIT.search(text)) and history is None:
            found.append(f"no date (YYYY-MM-DD) and commit ('commit 1a2b3c4'), and no 'History: measured "
                         f"YYYY-MM-DD at commit 1a2b3c4' header above: {head}")
        for command in commands(text):
            for script in re.findall(r"[\w./-]+\.py\b", command):
                if not (ROOT / script).is_file():
                    found.append(f"the command names a missing file {script}: {head}")
    return found


def test_what_it_found_names_a_date_and_a_command_for_each_number():
    found = problems(section(README.read_text(), "What it found"))
    assert not found, "\n".join(found)


@pytest.mark.parametrize("text, broken", [
    ("A plain claim with no number.\n", False),
    ("**Speed** (2026-12-16, commit 4e07d10, `python benchmarks/bench_evaluate.py`). It is 2x faster.\n", False),
    ("**Speed**: it is 2x faster.\n", True),                                             # no date, no command
    ("**Speed** (2026-12-16, commit 4e07d10). It is 2x faster.\n", True),                # no command
    ("**Speed** (commit 4e07d10, `python benchmarks/bench_evaluate.py`). It is 2x.\n", True),  # no date
    ("**Speed** (2026-12-16, `python benchmarks/bench_evaluate.py`). It is 2x faster.\n", True),  # no commit
    ("**Speed** (2026-12-16, commit 4e07d10, `python benchmarks/no_such_script.py`). 2x.\n", True),  # missing
    ("History: measured 2026-12-13/14 at commit 80b4458.\n\n- Fast: `python -m jaxgran evaluate`, 2x.\n", False),
    ("History: measured 2026-12-13/14 at commit 80b4458.\n\n- Fast: 2x.\n", True),   # header gives no command
    ("History: measured 2026-12-13/14 at commit 80b4458.\n\nAn aside.\n\n- `python -m jaxgran`: 2x.\n", True),
    ("Measured 2026-12-13/14.\n\n- Fast: `python -m jaxgran evaluate`, 2x.\n", True),  # not a header
    ("- Uses `gecco2022` and w1, `python -m jaxgran evaluate`.\n", False),             # names, not numbers
    ("- At w = 10 it is chaotic, `python -m jaxgran evaluate`,\n  measured on\n  2026-12-16 (commit\n"
     "  4e07d10).\n", False),
])
def test_the_rule_catches_unsourced_numbers(text, broken):
    assert bool(problems(text)) == broken, problems(text)


def anchors(path: pathlib.Path) -> set[str]:
    """GitHub's anchors of a markdown file's headings: lower case, punctuation other than `-` and `_`
    dropped, spaces as hyphens."""
    out = set()
    for line in path.read_text().splitlines():
        match = re.match(r"#+ (.*)", line)
        if match:
            slug = re.sub(r"[^\w\- ]", "", match.group(1).strip().lower())
            out.add(slug.replace(" ", "-"))
    return out


def test_readme_relative_links_point_to_existing_files():
    text = re.sub(r"```.*?```", "", README.read_text(), flags=re.S)
    broken = []
    for _, target in LINK.findall(text):
        if re.match(r"[a-z]+:", target):
            continue  # https:, mailto:
        path, _, fragment = target.partition("#")
        file = ROOT / path if path else README
        if not file.is_file():
            broken.append(target)
        elif fragment and file.suffix == ".md" and fragment not in anchors(file):
            broken.append(f"{target} (no such heading)")
    assert not broken, broken


def test_every_commit_named_in_what_it_found_is_one_of_this_repository():
    body = section(README.read_text(), "What it found")
    named = set(COMMIT.findall(body)) | {m.group(2) for m in map(HISTORY.search, body.splitlines()) if m}
    assert named, "What it found names no commit"
    shallow = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--is-shallow-repository"], capture_output=True,
                             text=True).stdout.strip()
    if shallow == "true":  # said in the test report, with its reason: a shallow clone cannot check this
        pytest.skip("a shallow clone holds no history to find the named commits in")
    missing = [c for c in sorted(named) if subprocess.run(["git", "-C", str(ROOT), "cat-file", "-e", f"{c}^{{commit}}"],
                                                          capture_output=True).returncode != 0]
    assert not missing, f"commits named in README.md's What it found that this repository does not hold: {missing}"


def test_no_page_names_a_session():
    pages = [README, *sorted((ROOT / "docs").glob("*.md")), *sorted((ROOT / "tests").glob("*.py")),
             *sorted((ROOT / "jaxgran").rglob("*.py")), *sorted((ROOT / "experiments").rglob("*.py")),
             *sorted((ROOT / "benchmarks").glob("*.py"))]
    this = pathlib.Path(__file__).resolve()
    found = [f"{p.relative_to(ROOT)}:{i + 1}: {line.strip()[:80]}" for p in pages if p.resolve() != this
             for i, line in enumerate(p.read_text().splitlines()) if SESSION.search(line)]
    assert not found, "name dates and commits, not sessions:\n" + "\n".join(found)
