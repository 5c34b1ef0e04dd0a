"""How informative a gradient is (experiments/studies/gradient_informativeness.py, its section of
docs/gradients.md): the page's tables counted by hand on a small made-up record, the results file kept
out of the problem files, bad settings refused in one line, and (slow) the study's measurement on two
regular materials, whose predicted change must match the measured one at a small step."""

import json
import pathlib

import numpy as np
import pytest

import jaxgran
from jaxgran.search.runs import gradients_page

import experiment_scripts

ROOT = pathlib.Path(__file__).resolve().parents[1]


def study():
    return experiment_scripts.load("gradient_informativeness")


RECORD = {  # made up: 3 interior materials (one unsound), 2 binary at 2000 steps (one tangent overflowed), 1 at 5000
    "objectives": ["log AND-ness", "log XOR-ness"], "threshold": 0.1, "settings": {"h": 0.01},
    "groups": {
        "interior": {"horizons": {"2000": {"informative": [[True, True], [True, False], [None, None]],
                                           "lyapunov": [-0.3, -0.1, 0.7], "chaotic": [False, False, True]}}},
        "binary": {"horizons": {"2000": {"informative": [[False, False], [True, False]], "lyapunov": [0.6, None],
                                         "chaotic": [True, True]},
                                "5000": {"informative": [[False, True]], "lyapunov": [1.2], "chaotic": [True]}}},
        "front": {"horizons": {}}},
    "provenance": [{"started": "2026-12-24T00:00:00+0000", "commit": "abcdef123456", "dirty": False,
                    "devices": 1, "device_kind": "cpu", "host": "vm", "command": ["python", "study.py", "--pilot"]}]}


def test_the_tables_count_the_sound_materials_by_group_lyapunov_bin_and_chaos_flag():
    lines = gradients_page.informativeness(RECORD)
    assert "| 2000 | log AND-ness | 1.00 (2 of 2) | 0.50 (1 of 2) | - |" in lines
    assert "| 2000 | log XOR-ness | 0.50 (1 of 2) | 0.00 (0 of 2) | - |" in lines
    assert "| 5000 | log AND-ness | - | 0.00 (0 of 1) | - |" in lines
    assert "| 5000 | log XOR-ness | - | 1.00 (1 of 1) | - |" in lines
    assert "| steps | < -0.25 | -0.25 .. 0 | 0 .. 0.25 | 0.25 .. 0.5 | 0.5 .. 1 | >= 1 |" in lines
    # < -0.25: interior 0; -0.25..0: interior 1; 0.5..1: binary 0 (interior 2 is unsound); >= 1: binary 1 (overflowed)
    assert ("| 2000 | 1.00 (1 of 1) / 1.00 (1 of 1) | 1.00 (1 of 1) / 0.00 (0 of 1) | - / - | - / - | "
            "0.00 (0 of 1) / 0.00 (0 of 1) | 1.00 (1 of 1) / 0.00 (0 of 1) |") in lines
    assert "| 5000 | - / - | - / - | - / - | - / - | - / - | 0.00 (0 of 1) / 1.00 (1 of 1) |" in lines
    # regular: interior 0 and 1; chaotic: binary 0 and 1 (interior 2 is unsound)
    assert "| 2000 | 1.00 (2 of 2) / 0.50 (1 of 2) | 0.50 (1 of 2) / 0.00 (0 of 2) |" in lines
    assert "| 5000 | - / - | 0.00 (0 of 1) / 1.00 (1 of 1) |" in lines
    assert lines[-1] == "- 2026-12-24T00:00:00+0000, commit abcdef1234, 1 cpu device(s) on vm: `study.py --pilot`"


def test_the_results_file_is_a_section_of_the_page_not_a_problem(tmp_path):
    (tmp_path / "informativeness").mkdir()
    (tmp_path / gradients_page.INFORMATIVENESS).write_text(json.dumps(RECORD))
    assert gradients_page.collect(tmp_path) == []
    record = gradients_page.informativeness_record(tmp_path)
    assert record == RECORD and gradients_page.informativeness_record(tmp_path / "none") is None
    text = gradients_page.page([], "cmd", record)
    assert "## How informative a gradient is" in text and "| 2000 | log AND-ness | 1.00 (2 of 2)" in text
    assert "How informative" not in gradients_page.page([], "cmd")


@pytest.mark.parametrize("args, message", [
    (["--h", "0"], "--h must be in (0, 1], got 0.0"),
    (["--interior", "0"], "--interior must be an integer >= 1, got 0"),
    (["--front-members", "0"], "--front-members must be an integer >= 1, got 0"),
    (["--horizons", "2000", "99"], "--horizons must each be >= 100 steps, got [2000, 99]"),
])
def test_bad_settings_are_refused_in_one_line_before_any_work(args, message, tmp_path, capsys):
    assert study().main(args + ["--out", str(tmp_path / "run")]) == 2
    assert capsys.readouterr().err == f"error: {message}\n"
    assert not (tmp_path / "run").exists()


@pytest.mark.slow
def test_the_predicted_change_matches_the_measured_one_at_a_small_step():
    """Two interior materials (s ~ U[0.2, 0.8], regular at 1000 steps): at h = 1e-5 the one-sided change
    matches `h * grad . v` to 1 %, for both objectives; the chaos map calls them regular."""
    module = study()
    rng = np.random.default_rng(3)
    s = rng.uniform(0.2, 0.8, (2, 30))
    v = module.directions(s, rng)
    record = module.measure(s, v, jaxgran.physical(steps=1000, record_start=500), 1e-5, chunk=2)
    assert record["sound"] == [True, True] and record["chaotic"] == [False, False]
    assert all(lyapunov < 0 for lyapunov in record["lyapunov"])
    np.testing.assert_allclose(record["measured"], record["predicted"], rtol=1e-2)
    assert np.all(np.abs(record["predicted"]) > 1e-9)  # a change that is measured, not rounding
    assert record["informative"] == [[True, True], [True, True]]
