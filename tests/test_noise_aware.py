"""The noise-aware search end to end: survivors accumulate replicas, budgets count replica-runs, and the
winner's-curse study re-measures every final front with fresh replicas."""

import json
import pathlib
import subprocess
import sys

import numpy as np
import pytest

from jaxgran import multifunction

ROOT = pathlib.Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_winners_curse_study_end_to_end(tmp_path):
    cmd = [sys.executable, str(ROOT / "experiments" / "winners_curse.py"), "--runs", "2", "--population", "6",
           "--generations", "3", "--fresh", "4", "--protocols", "paper", "noise-aware", "--set", "steps=2000",
           "--set", "record_start=1000", "--out", str(tmp_path)]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=1200)
    assert done.returncode == 0, done.stderr[-3000:]
    table = json.loads((tmp_path / "winners_curse.json").read_text())
    paper, aware = table["paper"], table["noise-aware"]
    assert paper["generations"] == 3 and aware["replica_runs"] >= paper["replica_runs"]
    # at most one generation past the budget: 2 runs x 6 offspring, plus their survivors' new replicas
    assert aware["replica_runs"] <= paper["replica_runs"] + 2 * 2 * 6
    history = np.load(tmp_path / "noise-aware" / "history.npz")
    assert history["final_replicas"].max() > 1  # survivors were measured again
    assert (history["replica_runs"][1:] > history["replica_runs"][:-1]).all()
    front = json.loads((tmp_path / "noise-aware" / "front.json").read_text())
    assert all(set(p) >= {"run", "genome", "andness", "xorness", "andness_sem", "xorness_sem", "replicas"}
               for p in front)
    for name in ("paper", "noise-aware"):
        t = table[name]
        assert 0 <= t["confirmed_share"] <= 1 and len(t["points"]) == t["front_points"] > 0
        assert all(np.isfinite(p["fresh_andness"]) and p["fresh_andness_sem"] >= 0 for p in t["points"])
    assert "| paper |" in done.stdout and "| noise-aware |" in done.stdout


def test_worst_contrast_is_never_above_the_contrast_of_the_means(short, random_genomes):
    """The worst-replica contrast of every genome is at most the contrast of its replica means."""
    records = multifunction.half_adder(multifunction.respond(random_genomes[:4], short, replicas=4))
    for r in records:
        assert r["replicas"] == 4 and set(r["carry_std"]) == {"00", "01", "10", "11"}
        assert r["carry_contrast_worst"] <= r["carry_contrast"] and r["sum_contrast_worst"] <= r["sum_contrast"]
