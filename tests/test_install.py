"""The installed console script `jaxgran` (pyproject's [project.scripts]) is there, beside the interpreter
running the tests, and is the command line of `python -m jaxgran`.

Provenance of the sizes: a 2 x 3 sheet on a 1000-step record (window 500), one replica: small and
arbitrary (a 100-sample window is too short for w = 7, the scene validation says), it runs the whole
path (relax, drive, measure, JSON) in about 40 s on 2 cores, most of it compilation.
"""

import json
import math
import os
import pathlib
import shutil
import subprocess
import sys
import zipfile

import pytest

SCRIPT = pathlib.Path(sys.executable).parent / "jaxgran"


def run_script(*args):
    assert SCRIPT.is_file(), f"the console script {SCRIPT} is missing: reinstall jaxgran (pip install -e .)"
    return subprocess.run([str(SCRIPT), *args], capture_output=True, text=True, timeout=600)


def test_script_help():
    out = run_script("evaluate", "--help")
    assert out.returncode == 0, out.stderr
    assert "GENOME" in out.stdout and "--json" in out.stdout
    assert out.stdout.startswith("usage: jaxgran evaluate"), out.stdout[:80]  # its own name, not python -m's
    module = subprocess.run([sys.executable, "-m", "jaxgran", "evaluate", "--help"], capture_output=True, text=True,
                            timeout=600)
    assert module.returncode == 0 and module.stdout.startswith("usage: python -m jaxgran evaluate"), module.stdout[:80]


@pytest.mark.slow  # a subprocess that compiles an evaluation (~40 s on 2 cores)
def test_script_evaluates_a_tiny_sheet():
    out = run_script("evaluate", "101101", "--sheet", "2x3", "--set", "steps=1000", "--set", "record_start=500",
                     "--replicas", "1", "--json")
    assert out.returncode == 0, out.stderr
    (record,) = json.loads(out.stdout)
    assert record["genome"] == "101101" and record["replicas"] == 1
    assert math.isfinite(record["andness"]) and math.isfinite(record["xorness"])


@pytest.mark.slow  # builds a wheel and installs it (~90 s on 2 cores)
def test_the_wheel_carries_the_data_a_polycomputing_run_reads(tmp_path):
    """A wheel built from this checkout holds `jaxgran/data/gecco2023_bests.json`, and jaxgran installed
    from it (not editable, no checkout beside it) reads the authors' bests there, as a polycomputing run
    does when it ends."""
    root, source = pathlib.Path(__file__).resolve().parents[1], tmp_path / "source"  # built in a copy: no build/ here
    anywhere = shutil.ignore_patterns(".*", "*.egg-info", "__pycache__")
    at_root = {"runs", "build", "docs", "notebooks"}  # run folders and what a wheel leaves out (not jaxgran/search/runs)
    shutil.copytree(root, source, ignore=lambda folder, names: anywhere(folder, names)
                    | (at_root & set(names) if pathlib.Path(folder) == root else set()))
    built = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(tmp_path), str(source)],
                           capture_output=True, text=True, timeout=600)
    assert built.returncode == 0, built.stderr
    (wheel,) = tmp_path.glob("jaxgran-*.whl")
    assert "jaxgran/data/gecco2023_bests.json" in zipfile.ZipFile(wheel).namelist()
    target = tmp_path / "site"
    installed = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(target),
                                str(wheel)], capture_output=True, text=True, timeout=600)
    assert installed.returncode == 0, installed.stderr
    read = ("from jaxgran.search.runs import polycomputing as p; m, fitness, _ = p.authors_bests(p.AUTHORS_BESTS); "
            "print(p.AUTHORS_BESTS, fitness.shape)")
    out = subprocess.run([sys.executable, "-c", read], capture_output=True, text=True, timeout=600, cwd=tmp_path,
                         env={**os.environ, "PYTHONPATH": str(target)})
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith(str(target)) and out.stdout.strip().endswith("(5, 2)"), out.stdout
