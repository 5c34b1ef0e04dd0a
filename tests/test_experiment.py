"""run_nsga2.py: a run killed with SIGKILL and resumed, or extended, is bit-identical; the run folder
(`run_folder`) is held by one run at a time, written atomically and durably, and refuses what it
cannot resume."""

import fcntl
import json
import os
import pathlib
import signal
import stat
import subprocess
import sys
import time

import numpy as np
import pytest

from jaxgran.search import experiment, gradient_run, run_folder

ROOT = pathlib.Path(__file__).resolve().parents[1]
FAST = ["--population", "6", "--runs", "2", "--set", "steps=2000", "--set", "record_start=1000"]  # sizes, not calibration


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


@pytest.mark.slow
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
    assert front and set(front[0]) == {"run", "genome", "andness", "xorness", "andness_sem", "xorness_sem", "replicas"}
    for png in ("progress.png", "fronts.png", "pareto_configs.png"):
        assert (tmp_path / "whole" / png).stat().st_size > 10_000

    distinct = nsga2(tmp_path / "distinct", 2, "--distinct")
    assert distinct.returncode == 0, distinct.stderr
    final = np.load(tmp_path / "distinct" / "history.npz")["genomes"][-1]
    assert all(len({g.tobytes() for g in run}) == len(run) for run in final)

    refused = nsga2(killed, 6, "--seed", "1")
    assert refused.returncode == 2 and "other settings" in refused.stderr


def hold_lock(folder: pathlib.Path):
    """Take the folder's lock as a running experiment does; the caller closes the file to release it."""
    lock = open(folder / run_folder.LOCK, "a")
    fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
    return lock


def test_a_second_run_on_a_folder_in_use_is_refused(tmp_path):
    """While a run holds the folder, a second one (NSGA-II or gradient, in this process or from the
    command line) is refused before it writes anything; released, the folder can be held again."""
    with hold_lock(tmp_path):
        for run, config in ((experiment.run, experiment.default_config(population=2, generations=1, runs=1)),
                            (gradient_run.run, gradient_run.default_config(designs=1, steps=1))):
            with pytest.raises(ValueError, match="is in use by another run"):
                run(tmp_path, config)
        refused = nsga2(tmp_path, 1)
        assert refused.returncode == 2 and "is in use by another run" in refused.stderr, refused.stderr
        assert sorted(p.name for p in tmp_path.iterdir()) == [run_folder.LOCK]
    with run_folder.hold(tmp_path, {"seed": 0}) as folder:
        assert folder.load() is None


def test_a_folder_holding_other_settings_is_refused(tmp_path):
    with run_folder.hold(tmp_path, {"seed": 0, "generations": 2}):
        pass
    with run_folder.hold(tmp_path, {"seed": 0, "generations": 3}, may_change=("generations",)):
        pass
    assert json.loads((tmp_path / run_folder.CONFIG).read_text()) == {"seed": 0, "generations": 3}
    for other in ({"seed": 1, "generations": 3}, {"seed": 0}, {"seed": 0, "generations": 4}):
        with pytest.raises(ValueError, match="holds a run with other settings"):
            with run_folder.hold(tmp_path, other):
                pass


def test_a_damaged_checkpoint_or_config_is_refused_with_what_to_do(tmp_path):
    config = experiment.default_config(population=2, generations=1, runs=1)
    with run_folder.hold(tmp_path, config) as folder:
        folder.save(genomes=np.zeros((1, 1, 2, 30), np.int8), wall_seconds=0.0)
    path = tmp_path / run_folder.CHECKPOINT
    whole = path.read_bytes()
    for damaged in (whole[: len(whole) // 2], b"not a checkpoint"):
        path.write_bytes(damaged)
        with pytest.raises(ValueError, match="is damaged .*delete it to restart .*or restore"):
            experiment.run(tmp_path, config)
    (tmp_path / run_folder.CONFIG).write_text('{"population": 2,')
    with pytest.raises(ValueError, match="config.json is damaged"):
        experiment.run(tmp_path, config)


def test_writes_are_atomic_and_durable(tmp_path, monkeypatch):
    """config.json and every checkpoint go through a temporary file of their own in the run folder,
    synced, renamed over the old file, then the folder synced; a failed write leaves the old file
    and no temporary one."""
    synced, renamed = [], []
    fsync, replace = os.fsync, os.replace
    monkeypatch.setattr(os, "fsync", lambda fd: synced.append(stat.S_IFMT(os.fstat(fd).st_mode)) or fsync(fd))
    monkeypatch.setattr(os, "replace", lambda a, b: renamed.append((pathlib.Path(a), pathlib.Path(b))) or replace(a, b))
    with run_folder.hold(tmp_path, {"seed": 0}) as folder:
        folder.save(x=np.arange(3))
        folder.save(x=np.arange(4))
    assert synced == [stat.S_IFREG, stat.S_IFDIR] * 3
    assert [b for _, b in renamed] == [tmp_path / run_folder.CONFIG] + [tmp_path / run_folder.CHECKPOINT] * 2
    temporaries = [a for a, _ in renamed]
    assert len(set(temporaries)) == 3 and all(a.parent == tmp_path for a in temporaries)

    def failing(file):
        file.write(b"half a checkpoint")
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        run_folder.write_atomic(tmp_path / run_folder.CHECKPOINT, failing)
    np.testing.assert_array_equal(np.load(tmp_path / run_folder.CHECKPOINT)["x"], np.arange(4))
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([run_folder.CHECKPOINT, run_folder.CONFIG,
                                                                 run_folder.LOCK])


def test_command_prints_the_summary_or_the_refusal(tmp_path, monkeypatch, capsys):
    """The command-line helper of run_nsga2.py and run_relax.py: default folder, summary, exit 0; a
    refused setting printed as `error: ...`, exit 2, nothing run."""
    monkeypatch.chdir(tmp_path)
    seen = []
    run = lambda out, config: seen.append((out, config)) or {"hypervolume": 1.5}
    assert run_folder.command(run, lambda: {"seed": 0}, None, "nsga2-physical") == 0
    (out, config), = seen
    assert config == {"seed": 0} and out.parent == pathlib.Path("runs") and out.name.startswith("nsga2-physical-")
    printed = capsys.readouterr().out
    assert json.loads(printed[: printed.index("results in")]) == {"hypervolume": 1.5}
    assert printed.endswith(f"results in {out}\n")

    def refused():
        raise ValueError("population must be an integer >= 1, got 0")

    assert run_folder.command(run, refused, None, "nsga2-physical") == 2
    assert capsys.readouterr().err == "error: population must be an integer >= 1, got 0\n"
    assert len(seen) == 1


def test_the_fast_preset_is_float32_unless_a_dtype_is_given(monkeypatch, capsys):
    """`--preset fast` runs in float32 in Python, the experiments and the command line; `--dtype`
    overrides a preset only when given."""
    import jaxgran
    import jaxgran.__main__ as cli
    from jaxgran import evaluation

    assert jaxgran.preset("fast").dtype == "float32" and jaxgran.preset("fast", dtype="float64").dtype == "float64"
    assert jaxgran.preset("physical").dtype == "float64"
    for dtype, expected in ((None, "float32"), ("float64", "float64")):
        config = experiment.default_config(preset="fast", dtype=dtype)
        assert config["dtype"] == expected and experiment.scene(config).dtype == expected
    seen = []

    def evaluate(genomes, scene, **settings):
        seen.append(scene.dtype)
        raise SystemExit(0)  # the scene is what this test reads: stop before simulating

    monkeypatch.setattr(evaluation, "evaluate", evaluate)
    for argv, expected in ((["--preset", "fast"], "float32"), (["--preset", "fast", "--dtype", "float64"], "float64"),
                           ([], "float64")):
        with pytest.raises(SystemExit):
            cli.main(["evaluate", "0" * 30] + argv)
        assert seen[-1] == expected, argv
