"""The paper's reproduction: docs/paper.md is what `paper.page` writes from the committed files under
docs/paper/, those files stay small, and the one command runs every part, resumes and refuses other
settings (at a smoke test's sizes, the slow tier)."""

import json
import pathlib

import numpy as np
import pytest

from jaxgran.search.runs import paper, random_search, run_folder

ROOT = pathlib.Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs" / "paper"


def test_the_page_is_what_the_committed_files_write():
    assert paper.page(DOCS) == (ROOT / "docs" / "paper.md").read_text(), \
        "docs/paper.md is not what docs/paper/ writes: rerun python experiments/reproduce_paper.py"


def test_the_committed_files_are_small_and_plain():
    files = [p for p in DOCS.rglob("*") if p.is_file()]
    assert sum(p.stat().st_size for p in files) <= 15 * 2 ** 20
    assert {p.suffix for p in files} <= {".json", ".npz", ".png"}
    assert not any(p.name in (run_folder.CHECKPOINT, run_folder.LOCK) for p in files)
    for p in files:
        if p.suffix == ".npz":
            with np.load(p, allow_pickle=False) as data:  # plain arrays only, never pickles
                assert all(data[k].dtype != object for k in data.files)


def test_every_part_records_where_it_came_from():
    timing = run_folder.read_json(DOCS / paper.TIMING)
    for preset in paper.PRESETS:
        for part in paper.PARTS:
            if not (DOCS / preset / part).exists():
                continue
            config = run_folder.read_json(DOCS / preset / part / "config.json")
            assert config["provenance"] and all(len(p["commit"]) == 40 for p in config["provenance"])
            assert f"{preset}/{part}" in timing


@pytest.mark.slow
def test_the_reproduction_runs_every_part_resumes_and_refuses_other_settings(tmp_path, capsys):
    out, docs = tmp_path / "runs", tmp_path / "docs" / "paper"
    timing = paper.run(out, docs=docs, tiny=True)
    assert set(timing) == {f"{p}/{part}" for p in paper.PRESETS for part in paper.PARTS}
    text = (tmp_path / "docs" / "paper.md").read_text()
    assert text == paper.page(docs)
    for heading in ("## The `gecco2022` model", "## The `physical` model", "### Fig. 3c: random search",
                    "### Figs. 5 and 6: the chosen material", "### The winner's curse"):
        assert heading in text
    # per model: Figs. 3a, 3b and 4 ("Verdict:"), Fig. 3c's column, Fig. 5's and Fig. 6's lines
    assert text.lower().count("verdict") >= 2 * 6
    capsys.readouterr()
    again = paper.run(out, tiny=True)  # everything finished: read back, nothing run, nothing timed again
    assert again == timing and capsys.readouterr().out.count("finished, checked") == 2 * len(paper.PARTS)
    other = random_search.default_config(**{**paper.configs("gecco2022", tiny=True)["random"], "samples": 25})
    with pytest.raises(ValueError, match="holds a run with other settings"):
        random_search.run(out / "gecco2022" / "random", other)
    front = json.loads((docs / "gecco2022" / "nsga2" / "front.json").read_text())
    assert all("confirmed" in p for p in front)
