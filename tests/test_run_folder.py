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
    paths = sorted((pathlib.Path(__file__).resolve().parents[1] / "docs").rglob("*.json"))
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


@pytest.mark.parametrize("preset", ["evoapps2022_mass", "evoapps2022_stiffness"])
def test_a_random_search_on_one_frequency_is_refused_before_any_work(tmp_path, preset):
    from jaxgran.search.runs import random_search

    with pytest.raises(ValueError, match="two drive frequencies"):
        random_search.default_config(preset=preset)
