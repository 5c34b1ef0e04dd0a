"""run_nsga2.py: a run killed with SIGKILL and resumed, or extended, is bit-identical."""

import json
import pathlib
import signal
import subprocess
import sys
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
FAST = ["--population", "6", "--runs", "2", "--set", "steps=2000", "--set", "record_start=1000"]


def nsga2(out, generations, *extra, wait=True):
    cmd = [sys.executable, str(ROOT / "experiments" / "run_nsga2.py"), *FAST, "--generations", str(generations),
           "--out", str(out), *extra]
    if not wait:
        return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return subprocess.run(cmd, capture_output=True, text=True, timeout=900)


def generations_saved(out):
    try:
        return len(np.load(out / "checkpoint.npz")["genomes"]) - 1
    except (OSError, KeyError, ValueError):
        return -1


def test_kill_resume_and_extend_are_bit_identical(tmp_path):
    whole = nsga2(tmp_path / "whole", 6)
    assert whole.returncode == 0, whole.stderr
    reference = np.load(tmp_path / "whole" / "history.npz")

    killed = tmp_path / "killed"
    proc = nsga2(killed, 6, wait=False)
    deadline = time.time() + 600
    while generations_saved(killed) < 2 and time.time() < deadline and proc.poll() is None:
        time.sleep(0.2)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert 0 <= generations_saved(killed) < 6, "the kill must land mid-run"
    assert nsga2(killed, 6).returncode == 0

    extended = tmp_path / "extended"
    assert nsga2(extended, 3).returncode == 0
    assert nsga2(extended, 6).returncode == 0

    for folder in (killed, extended):
        again = np.load(folder / "history.npz")
        for name in ("genomes", "objectives", "hypervolume"):
            np.testing.assert_array_equal(again[name], reference[name])

    summary = json.loads((tmp_path / "whole" / "summary.json").read_text())
    assert summary["generations"] == 6 and summary["evaluations"] == 2 * 6 * 7
    assert 0 < summary["distinct_materials_simulated"] <= 2 * 6 * 7
    front = json.loads((tmp_path / "whole" / "front.json").read_text())
    assert front and set(front[0]) == {"run", "genome", "andness", "xorness"}
    for png in ("progress.png", "fronts.png", "pareto_configs.png"):
        assert (tmp_path / "whole" / png).stat().st_size > 10_000

    distinct = nsga2(tmp_path / "distinct", 2, "--distinct")
    assert distinct.returncode == 0, distinct.stderr
    final = np.load(tmp_path / "distinct" / "history.npz")["genomes"][-1]
    assert all(len({g.tobytes() for g in run}) == len(run) for run in final)

    refused = nsga2(killed, 6, "--seed", "1")
    assert refused.returncode == 2 and "other settings" in refused.stderr
