"""The installed console script `jaxgran` (pyproject's [project.scripts]) is there, beside the interpreter
running the tests, and is the command line of `python -m jaxgran`.

Provenance of the sizes: a 2 x 3 sheet on a 1000-step record (window 500), one replica: small and
arbitrary (a 100-sample window is too short for w = 7, the scene validation says), it runs the whole
path (relax, drive, measure, JSON) in about 40 s on 2 cores, most of it compilation.
"""

import json
import math
import pathlib
import subprocess
import sys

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
