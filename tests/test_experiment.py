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
import types

import jax
import numpy as np
import pytest

import jaxgran
from jaxgran.scene import sheet_fields
from jaxgran.search.runs import experiment, gradient_run, run_folder

ROOT = pathlib.Path(__file__).resolve().parents[1]
FAST = ["--population", "6", "--runs", "2", "--set", "steps=2000", "--set", "record_start=1000"]  # sizes, not calibration


def nsga2(out, generations, *extra, wait=True):
    cmd = [sys.executable, str(ROOT / "experiments" / "paper" / "run_nsga2.py"), *FAST, "--generations", str(generations),
           "--out", str(out), *extra]
    if not wait:
        return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return subprocess.run(cmd, capture_output=True, text=True, timeout=900)


def generations_saved(out):
    return len(list((out / run_folder.LOG).glob("*.npz"))) - 1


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
    # the paper's protocol: one replica-run per distinct material, duplicates cached
    assert summary["generations"] == 6 and 0 < summary["replica_runs"] == summary["distinct_materials_simulated"] <= 2 * 6 * 7
    front = json.loads((tmp_path / "whole" / "front.json").read_text())
    assert front and set(front[0]) == {"run", "genome", "andness", "xorness", "andness_sem", "xorness_sem", "replicas",
                                       "confirmed"}
    config = json.loads((tmp_path / "whole" / "config.json").read_text())
    scene = experiment.scene(config)
    point = front[0]["confirmed"]  # the front's record, reproduced by evaluate alone, bit for bit
    alone = jaxgran.evaluate(front[0]["genome"], scene, replicas=point["replicas"], seed=point["seed"], first_replica=1)
    assert point["replicas"] == 16 and point["seed"] == 10_000 and point["valid"] == bool(alone.valid[0])
    assert (point["andness"], point["xorness"]) == (alone.andness[0], alone.xorness[0])
    assert (point["andness_sem"], point["xorness_sem"]) == (alone.andness_sem[0], alone.xorness_sem[0])
    assert set(summary["confirmed_hypervolume"]) == {"per_run", "mean", "std"} and len(summary["confirmed_hypervolume"]["per_run"]) == 2
    for png in ("progress.png", "fronts.png", "confirmed_front.png", "pareto_configs.png"):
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


@pytest.mark.slow  # command-line subprocesses: half a minute or more on 2 cores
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
    written = json.loads((tmp_path / run_folder.CONFIG).read_text())
    sessions = written.pop(run_folder.PROVENANCE)
    assert written == {"seed": 0, "generations": 3} and len(sessions) == 2  # one provenance record per session
    assert sessions[-1]["jax"] == jax.__version__ and sessions[-1]["devices"] == len(jax.devices())
    assert sessions[-1]["jaxgran"] == jaxgran.__version__ and sessions[-1]["command"][0] == sys.executable
    head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True, text=True)
    assert sessions[-1]["commit"] == (head.stdout.strip() if head.returncode == 0 else "unknown")
    for other in ({"seed": 1, "generations": 3}, {"seed": 0}, {"seed": 0, "generations": 4}):
        with pytest.raises(ValueError, match="holds a run with other settings"):
            with run_folder.hold(tmp_path, other):
                pass


def test_a_damaged_checkpoint_log_or_config_is_refused_with_what_to_do(tmp_path):
    config = experiment.default_config(population=2, generations=1, runs=1)
    with run_folder.hold(tmp_path, config) as folder:
        folder.save(genomes=np.zeros((1, 1, 2, 30), np.int8), wall_seconds=0.0)
        folder.append(0, population=np.zeros((1, 2, 30), np.int8))
    for path, advice in ((tmp_path / run_folder.CHECKPOINT, "delete it to restart .*or restore"),
                         (tmp_path / run_folder.LOG / "000000.npz", "delete it and the entries after it .*or restore")):
        whole = path.read_bytes()
        for damaged in (whole[: len(whole) // 2], b"not a checkpoint"):
            path.write_bytes(damaged)
            with pytest.raises(ValueError, match=f"is damaged .*{advice}"):
                with run_folder.hold(tmp_path, config) as folder:
                    folder.load() if path.name == run_folder.CHECKPOINT else folder.log()
        path.write_bytes(whole)
    (tmp_path / run_folder.LOG / "000002.npz").write_bytes(whole)
    with pytest.raises(ValueError, match="is not a complete log"):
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


TINY = dict(sheet_fields(3, 4), steps=1000, record_start=500)  # a 3 x 4 sheet, a short record: sizes only


@pytest.mark.slow  # several NSGA-II runs: half a minute or more on 2 cores
def test_resume_extend_and_budget_in_process(tmp_path):
    """The fast subset's resume: a guarded search run for 2 generations and extended to 3 equals one
    run for 3, bit for bit; a budget stops at the first generation that reaches it, and the summary
    counts every replica-run the search simulated."""
    settings = dict(population=4, runs=2, max_replicas=4, confirm=2, scene=TINY)
    experiment.run(tmp_path / "whole", experiment.default_config(generations=3, **settings))
    experiment.run(tmp_path / "extended", experiment.default_config(generations=2, **settings))
    extended = experiment.run(tmp_path / "extended", experiment.default_config(generations=3, **settings))
    whole = np.load(tmp_path / "whole" / "history.npz")
    again = np.load(tmp_path / "extended" / "history.npz")
    for name in ("genomes", "objectives", "replica_runs", "final_replicas"):
        np.testing.assert_array_equal(again[name], whole[name])
    fronts = [json.loads((tmp_path / d / "front.json").read_text()) for d in ("whole", "extended")]
    assert fronts[0] == fronts[1]
    assert extended["replica_runs"] == whole["replica_runs"][-1] >= extended["distinct_materials_simulated"]
    budget = int(whole["replica_runs"][1]) + 1
    stopped = experiment.run(tmp_path / "budget", experiment.default_config(generations=50, budget=budget, **settings))
    assert stopped["generations"] == 2 and stopped["replica_runs"] >= budget


@pytest.mark.parametrize("wall", [0, -1.0, float("inf"), "60", True])
def test_a_bad_wall_budget_is_refused_in_one_line(wall):
    with pytest.raises(ValueError, match=r"^wall_budget must be None or a finite number of seconds > 0, got "):
        experiment.default_config(wall_budget=wall)


@pytest.mark.slow  # a tiny NSGA-II run, extended once, and two confirmations
def test_a_wall_budget_stops_before_a_generation_that_would_end_past_it(tmp_path, monkeypatch):
    """On a clock where every generation takes 1 s (the first population included), a wall budget of
    3.5 s stops after generations 0..2 (a fourth would end at 4 s); raised to 5.5 s, the run resumes and
    stops after generation 4, equal bit for bit to a run of 4 generations."""
    ticks = iter(np.arange(0.0, 1e4, 1.0))  # two clock reads per generation, 1 s apart
    monkeypatch.setattr(experiment, "time", types.SimpleNamespace(perf_counter=lambda: next(ticks)))
    settings = dict(population=2, runs=1, confirm=2, scene=TINY, generations=50)
    stopped = experiment.run(tmp_path / "clock", experiment.default_config(wall_budget=3.5, **settings))
    assert stopped["generations"] == 2
    longer = experiment.run(tmp_path / "clock", experiment.default_config(wall_budget=5.5, **settings))
    assert longer["generations"] == 4
    fixed = experiment.run(tmp_path / "fixed", experiment.default_config(**dict(settings, generations=4)))
    np.testing.assert_array_equal(np.load(tmp_path / "clock" / "history.npz")["genomes"],
                                  np.load(tmp_path / "fixed" / "history.npz")["genomes"])
    assert fixed["generations"] == 4


@pytest.mark.slow  # a tiny NSGA-II run and its confirmation: a minute on 2 cores
def test_a_finished_run_is_left_as_it_is(tmp_path, monkeypatch):
    """A rerun of a finished run (every generation done, confirmed, summary written) with the same
    settings reads its summary back: nothing simulated, confirmed or written again."""
    config = experiment.default_config(population=2, runs=1, generations=1, confirm=2, scene=TINY)
    summary = experiment.run(tmp_path, config)
    files = {p.name: p.read_bytes() for p in tmp_path.iterdir() if p.is_file() and p.name != "config.json"}

    def refuse(*args, **kwargs):
        raise AssertionError("a finished run simulated, confirmed or plotted again")

    monkeypatch.setattr(experiment.confirm, "confirm", refuse)
    monkeypatch.setattr(experiment._Cache, "add", refuse)
    assert experiment.run(tmp_path, config) == summary
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir() if p.is_file() and p.name != "config.json"} == files
