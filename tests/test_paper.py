"""The paper's reproduction: docs/paper.md is what `paper.page` writes from the committed files under
docs/paper/, those files stay small, and the one command runs every part, resumes and refuses other
settings (at a smoke test's sizes, the slow tier)."""

import json
import pathlib

import numpy as np
import pytest

from jaxgran.search.runs import paper, random_search, run_folder

import experiment_scripts

ROOT = pathlib.Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs" / "paper"


def test_the_page_is_what_the_committed_files_write():
    assert paper.page(DOCS) == (ROOT / "docs" / "paper.md").read_text(), \
        "docs/paper.md is not what docs/paper/ writes: rerun python experiments/paper/reproduce_paper.py"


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
    files = {p: p.read_bytes() for p in out.rglob("*") if p.is_file() and p.name != run_folder.CONFIG}
    paper.run(out, tiny=True)  # everything finished: read back, nothing run, nothing timed again
    assert capsys.readouterr().out.count("finished, checked") == 2 * len(paper.PARTS)
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file() and p.name != run_folder.CONFIG} == files
    assert json.loads((docs / paper.TIMING).read_text()) == json.loads(files[out / paper.TIMING])
    other = random_search.default_config(**{**paper.configs("gecco2022", tiny=True)["random"], "samples": 25})
    with pytest.raises(ValueError, match="holds a run with other settings"):
        random_search.run(out / "gecco2022" / "random", other)
    front = json.loads((docs / "gecco2022" / "nsga2" / "front.json").read_text())
    assert all("confirmed" in p for p in front)


# ---- values read by hand from the committed records (docs/paper/) ----------------------------------
def _row(text: str, genome: str, after: str) -> list[str]:
    """The cells of the table row of `genome` below the heading `after` of page `text`."""
    section = text[text.index(after):]
    line = next(l for l in section.splitlines() if l.startswith(f"| `{genome}`"))
    return [c.strip() for c in line.strip("|").split("|")]


@pytest.mark.parametrize("preset, genome, labels", [
    # half_adder/front.json's confirmed "chaotic": rows w = 7, 10; columns the cases 00, 01, 10, 11
    ("gecco2022", "100101111110010001101111010000", "11@7, 11@10"),  # [[F,F,F,T],[F,F,F,T]]
    ("gecco2022", "010010000000001110111111110101", "10@7, 11@7, 10@10, 11@10"),  # [[F,F,T,T],[F,F,T,T]]
    ("physical", "110100001011110111010000001010", "01@7, 10@7, 11@7, 01@10, 10@10, 11@10"),  # [[F,T,T,T]]*2
])
def test_the_half_adder_table_labels_four_cases(preset, genome, labels):
    text = paper.page(DOCS)
    text = text[text.index(f"## The `{preset}` model"):]
    assert _row(text, genome, "### The half-adder search")[-1] == labels


def test_the_run0_extremes_are_the_searchs_largest_values():
    front = [{"run": 0, "genome": "a", "andness": 3.0, "xorness": 1.0},
             {"run": 1, "genome": "b", "andness": 9.0, "xorness": 9.0},  # another run: never an extreme
             {"run": 0, "genome": "c", "andness": 2.0, "xorness": 2.0},
             {"run": 0, "genome": "d", "andness": 1.0, "xorness": 5.0}]
    assert paper.run0_extremes(front) == {"andness": "a", "xorness": "d"}
    # a member invalid in the search (null values in front.json) is no extreme; nor is there one without a valid one
    assert paper.run0_extremes(front + [{"run": 0, "genome": "e", "andness": None, "xorness": None}]) == \
        {"andness": "a", "xorness": "d"}
    assert paper.run0_extremes([{"run": 0, "genome": "e", "andness": None, "xorness": None}]) == {}
    # the committed gecco2022 front: run 0's largest search AND-ness and XOR-ness (Fig. 4's green and red stars)
    committed = run_folder.read_json(DOCS / "gecco2022" / "nsga2" / "front.json")
    extremes = paper.run0_extremes(committed)
    assert extremes["xorness"] == "101010010110010111000000101000"  # XOR-ness 211.07, the front's first record
    assert paper.choose(committed)["genome"] == "011010010111110101000000010100"  # design/summary.json's


def test_the_page_reads_its_sizes_from_the_configs(tmp_path):
    import shutil
    docs = tmp_path / "paper"
    shutil.copytree(DOCS, docs)
    assert "over the 5 runs" in paper.page(docs) and "5000 materials" in paper.page(docs)
    config = run_folder.read_json(docs / "gecco2022" / "nsga2" / "config.json")
    run_folder.write_json(docs / "gecco2022" / "nsga2" / "config.json", {**config, "generations": 248, "runs": 7})
    summary = run_folder.read_json(docs / "gecco2022" / "random" / "summary.json")
    run_folder.write_json(docs / "gecco2022" / "random" / "summary.json", {**summary, "samples": 4321})
    text = paper.page(docs)
    gecco = text[text.index("## The `gecco2022` model"):text.index("## The `physical` model")]
    assert "over the 7 runs" in gecco and "at generations 0, 124 and 248" in gecco
    assert "4321 materials" in gecco and "of 4321" in gecco


def test_the_total_wall_time_counts_every_segment_of_a_resumed_part(tmp_path, monkeypatch):
    """A part killed after 100 s and resumed for 50 s took 150 s (a fake clock; the parts do nothing)."""
    clock = {"now": 0.0}
    monkeypatch.setattr(paper.time, "perf_counter", lambda: clock["now"])
    killed = {"once": True}

    def part(folder, config, *rest):
        clock["now"] += 100.0 if killed["once"] else 50.0
        if killed["once"]:
            killed["once"] = False
            raise KeyboardInterrupt  # the first session is stopped in the middle of the part
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "summary.json").write_text("{}")

    for name in ("experiment", "random_search"):
        monkeypatch.setattr(getattr(paper, name), "run", part)
    monkeypatch.setattr(paper, "_design", part)
    with pytest.raises(KeyboardInterrupt):
        paper.run(tmp_path, ("gecco2022",), tiny=True)
    timing = paper.run(tmp_path, ("gecco2022",), tiny=True)
    assert timing["gecco2022/nsga2"]["wall_seconds"] == 150.0  # 100 s stopped + 50 s resumed
    assert [timing[f"gecco2022/{p}"]["wall_seconds"] for p in paper.PARTS[1:]] == [50.0, 50.0, 50.0]
    assert run_folder.read_json(tmp_path / paper.TIMING) == timing


def test_plot_design_chooses_from_a_random_search_front():
    """A random search's front.json (docs/paper/gecco2022/random): no `_sem` beside the searched values;
    the confirmed AND-ness x XOR-ness decides (the authors' XOR-ness at w1 is no objective)."""
    module = experiment_scripts.load("plot_design")
    member = lambda genome, confirmed: {
        "sample": 1, "genome": genome, "andness": 1.0, "xorness": 1.0, "xorness_w1": 50.0,
        "confirmed": {"andness": confirmed[0], "xorness": confirmed[1], "xorness_w1": confirmed[2],
                      "andness_sem": 0.1, "xorness_sem": 0.1, "xorness_w1_sem": 0.1, "valid": True}}
    front = [member("a", (1.0, 2.0, 90.0)), member("b", (3.0, 4.0, 1.0)), member("c", (5.0, 1.0, 1.0))]
    assert module.chosen(front, "product")["genome"] == "b"  # 12 against 2 and 5
    assert module.chosen(front, "min")["genome"] == "b"  # 3 against 1 and 1
    committed = run_folder.read_json(DOCS / "gecco2022" / "random" / "front.json")
    best = max(committed, key=lambda p: p["confirmed"]["andness"] * p["confirmed"]["xorness"])
    assert module.chosen(committed, "product")["genome"] == best["genome"] != committed[0]["genome"]


def test_the_random_search_table_writes_a_dash_for_a_null_statistic():
    """No valid sample (every statistic null) and one valid sample (no standard error): the Fig. 3c table
    writes "-" for each missing number instead of failing to format None."""
    from jaxgran.search.runs import paper_page

    none = dict.fromkeys(("min", "max", "mean", "mean_sem", "median", "argmin", "argmax"))
    one = {"min": 2.0, "max": 2.0, "mean": 2.0, "mean_sem": None, "median": 2.0, "argmin": 0, "argmax": 0}
    summary = {"andness": none, "xorness": none, "xorness_w1": one, "paper": random_search.PAPER, "samples": 3,
               "invalid": 2, "marked": {}, "confirmation": {"replicas": 2}}
    rows = {line.split(" | ")[0]: line for line in paper_page._fig3c(summary, (7.0, 10.0)) if line.startswith("| ")}
    assert rows["| AND-ness, w = 7"].startswith("| AND-ness, w = 7 | - | - | - | 0.026 / 7.88 / 0.76 | - |")
    assert rows["| XOR-ness, w = 7 (the authors')"].startswith(
        "| XOR-ness, w = 7 (the authors') | 2 | 2 | 2 | 0.21 / 60.24 / 1.622 | - |")
