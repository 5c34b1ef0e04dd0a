"""notebooks/quickstart.ipynb runs top to bottom (QUICK sizes) without an error, and what it prints and
draws is right: its AND-ness is `evaluate`'s, its hypervolumes never drop, its contrasts are its outputs'
ratios, its figures are there."""

import ast
import base64
import io
import os
import pathlib
import re
import sys

import matplotlib.image
import nbformat
import numpy as np
import pytest
from nbclient import NotebookClient

import jaxgran

ROOT = pathlib.Path(__file__).resolve().parents[1]
# what the notebook evaluates (its cell "Evaluate a material", QUICK = True): a fixed genome, 2000 steps
GENOME = "111000000111111111110110011011"
QUICK_SCENE = dict(steps=2000, record_start=1000)


def cell_text(cell) -> str:
    return "".join(o.get("text", "") for o in cell.outputs if o.get("output_type") == "stream" and o.get("name") == "stdout")


@pytest.fixture(scope="module")
def executed(tmp_path_factory):
    """The notebook, executed in a kernel running this interpreter, in a scratch folder."""
    folder = tmp_path_factory.mktemp("notebook")
    path = os.path.dirname(sys.executable) + os.pathsep + os.environ.get("PATH", "")
    old, os.environ["PATH"] = os.environ.get("PATH", ""), path  # the kernel spec starts "python"
    try:
        nb = nbformat.read(ROOT / "notebooks" / "quickstart.ipynb", as_version=4)
        NotebookClient(nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(folder)}}).execute()
    finally:
        os.environ["PATH"] = old
    return nb, folder


@pytest.mark.slow
def test_quickstart_runs_without_errors(executed):
    nb, _ = executed
    code = [c for c in nb.cells if c.cell_type == "code"]
    for cell in code:
        for out in cell.outputs:
            assert out.get("output_type") != "error", (cell.source[:80], out.get("ename"), out.get("evalue"))
            if out.get("output_type") == "stream" and out.get("name") == "stderr":
                assert "Traceback" not in out.get("text", ""), out["text"]
    assert "QUICK = True" in code[0].source and GENOME in code[1].source  # what the checks below assume


@pytest.mark.slow
def test_quickstart_andness_is_evaluate(executed):
    """The printed AND-ness, XOR-ness and band gap of the notebook's genome are `evaluate`'s, recomputed
    here (the same program: equal to rounding; bound 1e-12 relative)."""
    nb, _ = executed
    text = cell_text([c for c in nb.cells if c.cell_type == "code"][1])
    found = re.search(r"AND-ness (\S+)\s+XOR-ness (\S+)\s+valid (\S+)\s+band gap (\S+) -> (\S+)", text)
    assert found, text
    andness, xorness, start, end = (float(found.group(i)) for i in (1, 2, 4, 5))
    e = jaxgran.evaluate(GENOME, jaxgran.physical(**QUICK_SCENE))
    assert found.group(3) == str(bool(e.valid[0])) == "True"
    np.testing.assert_allclose([andness, xorness], [e.andness[0], e.xorness[0]], rtol=1e-12)
    np.testing.assert_allclose([start, end], [e.band_gap.start[0], e.band_gap.end[0]], rtol=1e-12)


@pytest.mark.slow
def test_quickstart_search_and_half_adder_outputs(executed):
    nb, folder = executed
    code = [c for c in nb.cells if c.cell_type == "code"]
    # NSGA-II keeps the best of parents and offspring: its hypervolume never drops (QUICK: 3 generations)
    hv = [float(v) for v in re.findall(r"generation \d+ hypervolume (\S+)", cell_text(code[3]))]
    assert len(hv) == 3 and hv[0] > 0 and all(b >= a for a, b in zip(hv, hv[1:])), hv
    # each printed contrast is min(1-outputs)/max(0-outputs) of the printed outputs (3 digits: 1e-2)
    text = cell_text(code[4])
    tables = {"carry": {"00": 0, "01": 0, "10": 0, "11": 1}, "sum": {"00": 0, "01": 1, "10": 1, "11": 0}}
    for name, table in tables.items():
        found = re.search(rf"^{name} (\{{.*\}}) contrast (\S+)$", text, re.M)
        assert found, text
        outputs = {c: float(v) for c, v in ast.literal_eval(found.group(1)).items()}
        assert outputs["00"] == 0 and all(v > 0 for c, v in outputs.items() if c != "00"), outputs
        high = min(v for c, v in outputs.items() if table[c]) / max(v for c, v in outputs.items() if not table[c])
        np.testing.assert_allclose(float(found.group(2)), high, rtol=1e-2, atol=5e-3)
    # figures, all inline: response/spectrum, the search, and Fig. 6; nothing written where it runs
    inline = [o for c in code for o in c.outputs if "image/png" in o.get("data", {})]
    assert len(inline) >= 3, [o.get("output_type") for c in code for o in c.outputs]
    half_adder = next(o for o in code[[i for i, c in enumerate(code) if "plot.adder" in c.source][0]].outputs
                      if "image/png" in o.get("data", {}))
    image = matplotlib.image.imread(io.BytesIO(base64.b64decode(half_adder["data"]["image/png"])))
    assert image.ndim == 3 and min(image.shape[:2]) > 200 and image.std() > 0.01, image.shape
    assert not list(folder.glob("*.png")), sorted(p.name for p in folder.iterdir())
