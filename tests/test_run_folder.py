"""Run folders: every file replaced atomically (an interrupted write leaves the old file and no partial
one), strict JSON, and a finished or stale folder left as it is."""

import json
import pathlib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from jaxgran.search.runs import run_folder  # noqa: E402

import experiment_scripts  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]


def strict(text: str):
    """`json.loads` that refuses NaN and the infinities, which are not JSON."""
    def refuse(constant):
        raise ValueError(f"{constant} is not JSON")
    return json.loads(text, parse_constant=refuse)


def test_strict_parser_refuses_what_python_writes_by_default():
    assert strict('{"a": null, "b": 1.5}') == {"a": None, "b": 1.5}
    for value in (float("-inf"), float("nan")):
        with pytest.raises(ValueError, match="not JSON"):
            strict(json.dumps({"a": value}))


def test_every_json_under_docs_is_strict():
    paths = sorted((ROOT / "docs").rglob("*.json"))
    assert len(paths) > 10
    for path in paths:
        strict(path.read_text())


def test_write_json_refuses_non_finite_and_leaves_the_old_file(tmp_path):
    path = tmp_path / "summary.json"
    run_folder.write_json(path, {"best": 1.0})
    with pytest.raises(ValueError):
        run_folder.write_json(path, {"best": float("-inf")})
    assert strict(path.read_text()) == {"best": 1.0}
    assert [p.name for p in tmp_path.iterdir()] == ["summary.json"]


def _interrupted(file):
    file.write(b"half of a file")
    raise KeyboardInterrupt  # a kill, midway


def test_an_interrupted_write_leaves_the_old_file_and_no_partial_one(tmp_path):
    path = tmp_path / "samples.npz"
    run_folder.write_atomic(path, lambda file: np.savez(file, a=np.arange(3)))
    before = path.read_bytes()
    with pytest.raises(KeyboardInterrupt):
        run_folder.write_atomic(path, _interrupted)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["samples.npz"]


@pytest.mark.parametrize("name", ["figure.png", "figure.pdf"])
def test_save_figure_is_atomic(tmp_path, monkeypatch, name):
    path = tmp_path / name
    fig, ax = plt.subplots()
    ax.plot([0, 1], [1, 0])
    run_folder.save_figure(fig, path, dpi=50)
    before = path.read_bytes()
    assert before[:4] == (b"\x89PNG" if name.endswith(".png") else b"%PDF")  # the suffix's format
    monkeypatch.setattr(fig, "savefig", lambda file, **kw: _interrupted(file))
    with pytest.raises(KeyboardInterrupt):
        run_folder.save_figure(fig, path)
    plt.close(fig)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == [name]


def test_a_random_search_with_no_valid_sample_writes_a_strict_summary(tmp_path, monkeypatch):
    """Every sample invalid: statistics null (no valid sample to take them over), an empty front, no
    material to confirm, and strict JSON throughout."""
    from jaxgran.search.objectives import Objective
    from jaxgran.search.runs import random_search

    monkeypatch.setattr(Objective, "sample", lambda self, genomes, scene, replicas=None, *a, **k: (
        np.ones((len(genomes), replicas, 2, 3)), np.zeros(len(genomes), bool)))
    summary = random_search.run(tmp_path, random_search.default_config(samples=3, chunk=2, replicas=2, confirm=2))
    assert strict((tmp_path / "summary.json").read_text()) == summary
    assert strict((tmp_path / "front.json").read_text()) == []
    assert summary["invalid"] == 3 and summary["marked"] == {}
    assert summary["andness"] == {k: None for k in ("min", "max", "mean", "mean_sem", "median", "argmin", "argmax")}
    assert summary["front_hypervolume"] == summary["confirmed_front_hypervolume"] == 0.0


def test_a_resumed_random_search_counts_the_wall_time_of_every_session(tmp_path, monkeypatch):
    """A fake clock: each chunk takes 10 s; the first session is killed in its second chunk, the second
    does it again: 10 + 10 s of chunks done, not the last session's 10 (a killed chunk's time is lost with
    it, as a killed generation's in `experiment`). The summary names
    the front's objectives, and Fig. 3c is drawn though no sample is valid (it says so)."""
    from jaxgran.search.objectives import Objective
    from jaxgran.search.runs import random_search

    clock, calls = {"now": 0.0}, {"n": 0}

    def sample(self, genomes, scene, replicas=None, *a, **k):
        clock["now"] += 10.0
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt  # killed in the middle of chunk 1
        return np.ones((len(genomes), replicas, 2, 3)), np.zeros(len(genomes), bool)

    monkeypatch.setattr(random_search.time, "perf_counter", lambda: clock["now"])
    monkeypatch.setattr(Objective, "sample", sample)
    config = random_search.default_config(samples=3, chunk=2, replicas=2, confirm=2)
    with pytest.raises(KeyboardInterrupt):
        random_search.run(tmp_path, config)
    summary = random_search.run(tmp_path, config)
    assert summary["wall_seconds"] == 20.0  # chunk 0 (10 s, first session), chunk 1 (10 s, second)
    assert summary["objectives"] == ["andness", "xorness"]
    assert (tmp_path / "histograms.png").stat().st_size > 0


@pytest.mark.parametrize("preset", ["evoapps2022_mass", "evoapps2022_stiffness"])
def test_a_random_search_on_one_frequency_is_refused_before_any_work(tmp_path, preset):
    from jaxgran.search.runs import random_search

    with pytest.raises(ValueError, match="two drive frequencies"):
        random_search.default_config(preset=preset)


def test_the_chaos_study_refuses_results_of_other_settings(tmp_path, monkeypatch, capsys):
    """chaos_study.py records its settings with its results: a rerun with other settings is refused in one
    line before any work, instead of printing the old results as if they were the new ones."""
    study = experiment_scripts.load("chaos_study")
    calls = []
    for name in ("nudge", "sem", "jitter_scan"):
        monkeypatch.setattr(study, name, lambda name=name: calls.append(name) or {"study": name})
    monkeypatch.setattr(study, "share", lambda out, samples, replicas: calls.append("share") or {"samples": samples})
    monkeypatch.setattr(study, "figures", lambda out, results: None)
    monkeypatch.setattr(study, "tables", lambda results: f"share of {results['share']['samples']} samples")
    run = lambda *flags: (monkeypatch.setattr("sys.argv", ["chaos_study.py", "--out", str(tmp_path), *flags]),
                          study.main())[1]
    assert run("--samples", "3") in (0, None) and calls == ["nudge", "share", "sem", "jitter_scan"]
    assert capsys.readouterr().out.strip() == "share of 3 samples"
    calls.clear()
    assert run("--samples", "5") == 2 and calls == []
    error = capsys.readouterr().err.strip()
    assert error.startswith("error: ") and "other settings" in error and "\n" not in error
    for path in tmp_path.glob("*.json"):
        strict(path.read_text())


SHORT = ["--set", "steps=1000", "--set", "record_start=500"]  # a short record: sizes, not calibration
NSGA2 = ["--population", "2", "--generations", "1", "--runs", "1", "--confirm", "2", *SHORT]
RANDOM = ["--samples", "2", "--chunk", "2", "--replicas", "2", "--confirm", "2"]
ONE_FREQUENCY = ("evoapps2022_mass", "evoapps2022_stiffness")


def _main(script: str, flags: list, out: pathlib.Path, monkeypatch) -> int:
    monkeypatch.setattr("sys.argv", [f"{script}.py", *flags, "--out", str(out)])
    return experiment_scripts.load(script).main()


@pytest.mark.parametrize("script, flags", [("run_nsga2", NSGA2), ("run_random_search", RANDOM)])
@pytest.mark.parametrize("preset", ONE_FREQUENCY)
def test_the_searches_refuse_a_one_frequency_preset_in_one_line_before_any_work(tmp_path, monkeypatch, capsys,
                                                                               script, flags, preset):
    assert _main(script, [*flags, "--preset", preset], tmp_path / "out", monkeypatch) == 2
    error = capsys.readouterr().err.strip()
    assert error.startswith("error: ") and "\n" not in error and "frequenc" in error
    assert not (tmp_path / "out").exists()  # refused before the folder was made


@pytest.mark.parametrize("script, flags, preset", [
    pytest.param("run_nsga2", NSGA2, "fast", marks=pytest.mark.slow),
    pytest.param("run_nsga2", NSGA2, "physical", marks=pytest.mark.slow),
    pytest.param("run_nsga2", NSGA2, "gecco2022", marks=pytest.mark.slow),
    pytest.param("run_nsga2", NSGA2, "gecco2023", marks=pytest.mark.slow),
    pytest.param("run_nsga2", [*NSGA2, "--functions", "AND"], "evoapps2022_mass", marks=pytest.mark.slow),
    pytest.param("run_nsga2", [*NSGA2, "--functions", "XOR"], "evoapps2022_stiffness", marks=pytest.mark.slow),
    pytest.param("run_random_search", RANDOM, "fast", marks=pytest.mark.slow),
    pytest.param("run_random_search", RANDOM, "physical", marks=pytest.mark.slow),
    pytest.param("run_random_search", RANDOM, "gecco2022", marks=pytest.mark.slow),
    pytest.param("run_random_search", RANDOM, "gecco2023", marks=pytest.mark.slow),
])
def test_the_searches_run_on_every_preset(tmp_path, monkeypatch, capsys, script, flags, preset):
    """run_nsga2.py and run_random_search.py at tiny sizes on each preset they apply to: they finish, and
    every JSON they write is strict."""
    assert _main(script, [*flags, "--preset", preset], tmp_path, monkeypatch) == 0, capsys.readouterr().err[-2000:]
    summary = strict((tmp_path / "summary.json").read_text())
    assert summary == strict(capsys.readouterr().out.split("\nresults in ")[0])
    for path in tmp_path.rglob("*.json"):
        strict(path.read_text())


def test_settings_that_are_not_strict_json_are_refused_before_the_folder_is_made(tmp_path):
    with pytest.raises(ValueError, match="strict JSON"):
        with run_folder.hold(tmp_path / "out", {"penalty": float("nan")}):
            pass
    assert not (tmp_path / "out").exists()
