"""The noise-aware search end to end: guarded entrants accumulate replicas, budgets count replica-runs,
and the protocol study judges every protocol by its confirmed fronts."""

import json
import pathlib
import subprocess
import sys

import numpy as np
import pytest


ROOT = pathlib.Path(__file__).resolve().parents[1]


def area(points) -> float:
    """The area dominated by maximised points `(a, b)` above the origin: a sweep over `a`, written here."""
    hv, best_b = 0.0, 0.0
    points = sorted(points, reverse=True)
    for i, (a, b) in enumerate(points):
        best_b = max(best_b, b)
        hv += (a - (points[i + 1][0] if i + 1 < len(points) else 0.0)) * best_b
    return hv


@pytest.mark.slow
def test_winners_curse_study_end_to_end(tmp_path):
    cmd = [sys.executable, str(ROOT / "experiments" / "studies" / "winners_curse.py"), "--runs", "2", "--population", "6",
           "--generations", "3", "--confirm", "3", "--protocols", "paper", "guarded", "--set", "steps=2000",
           "--set", "record_start=1000", "--out", str(tmp_path)]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=1200)
    assert done.returncode == 0, done.stderr[-3000:]
    table = json.loads((tmp_path / "winners_curse.json").read_text())
    paper, guarded = table["paper"], table["guarded"]
    assert paper["generations"] == 3 and guarded["replica_runs"] >= paper["replica_runs"]
    # at most one generation past the budget: 2 runs x 6 offspring, plus the guarded entrants' new replicas
    assert guarded["replica_runs"] <= paper["replica_runs"] + 2 * 2 * 6
    history = np.load(tmp_path / "guarded" / "history.npz")
    assert (history["replica_runs"][1:] > history["replica_runs"][:-1]).all()
    for name, t in table.items():
        front = json.loads((tmp_path / name / "front.json").read_text())
        assert len(front) == t["front_points"] > 0 and all(p["confirmed"]["replicas"] == 3 for p in front)
        assert len(t["confirmed_hypervolume"]["per_run"]) == 2  # a run without a valid point counts as 0
    per_run = {}
    for name in table:  # each run's confirmed hypervolume, from its front's confirmed points, by hand
        front = json.loads((tmp_path / name / "front.json").read_text())
        per_run[name] = [area([(p["confirmed"]["andness"], p["confirmed"]["xorness"]) for p in front
                               if p["run"] == r and p["confirmed"]["valid"]]) for r in range(2)]
        np.testing.assert_allclose(table[name]["confirmed_hypervolume"]["per_run"], per_run[name], rtol=1e-12)
    u = sum((x > y) + 0.5 * (x == y) for x in per_run["guarded"] for y in per_run["paper"])
    assert guarded["against_paper"]["mann_whitney_u"] == u and 0 < guarded["against_paper"]["p_value"] <= 1
    assert "| paper |" in done.stdout and "| guarded |" in done.stdout
