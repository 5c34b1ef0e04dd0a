"""The judges by the authors' own code, as `--authors PATH` of the commands whose results they judge
(`reproduce_paper.py`, `run_evoapps2022.py`; `experiments/paper/authors_code.py`).

Their code is not here (CI has no copy): a stub `MD_functions` stands in for it, whose every driven run
gives the spectra in1 = in2 = 1, out = 2 at every bin, so their gain out / (in1 + in2) is 1 by hand; ours
is a stub `jaxgran.evaluate` whose every replica gain is 1 and no case chaotic. So every case is regular
and agrees, and the verdict counts them: 4 materials x 2 frequencies x 3 cases = 24 for the front, 2
materials x 3 cases = 6 for the mass model. The parts the judge follows are stubbed too (they are tested
elsewhere): what is checked is the order (the parts, then the judge, then the page), where
`authors.json` lands (where the page reads it), that a second run reads it back without running their
code, and that a path that is not their code is refused in one line before any work.
"""

import contextlib
import pathlib
import sys
import types

import numpy as np
import pytest

from jaxgran.search.runs import evoapps2022, paper, paper_page, run_folder

import experiment_scripts

ROOT = pathlib.Path(__file__).resolve().parents[1]
PAPER = ROOT / "docs" / "paper" / "gecco2022"


def _script(monkeypatch, path: str):
    monkeypatch.syspath_prepend(str(ROOT / "experiments" / "paper"))  # authors_code.py
    return experiment_scripts.load(pathlib.Path(path).stem)


def _their_code(monkeypatch, tmp_path, folder: str) -> tuple[pathlib.Path, list]:
    """A checkout of 'their code' (the file the command looks for) and the stub module it imports; the
    list records each of their runs."""
    checkout = tmp_path / "authors"
    (checkout / folder).mkdir(parents=True)
    (checkout / folder / "MD_functions.py").write_text("")
    calls = []
    freq, ones = np.array([6.0, 8.0, 9.0, 11.0]), np.ones(4)

    def relax(*args):
        calls.append("relax")
        return np.array(args[2]), np.array(args[3]), None  # x0, y0 as given

    def drive(*args):
        calls.append("drive")
        return freq, ones, ones, 2 * ones

    stub = types.SimpleNamespace(FIRE_YFixed_ConstV_DiffK=relax, MD_YFixed_ConstV_SP_SD_2=relax,
                                 MD_VibrSP_ConstV_Yfixed_DiffK=drive, MD_VibrSP_ConstV_Yfixed_FixSpr2=drive)
    monkeypatch.setitem(sys.modules, "MD_functions", stub)
    monkeypatch.setattr(sys, "path", list(sys.path))  # the judge puts their folder on it
    return checkout, calls


def _ours(genomes, scene, replicas, jitter, seed):
    m = len(genomes)
    zeros = np.zeros(m)
    return types.SimpleNamespace(replica_gains=np.ones((m, replicas, len(scene.frequencies), 3)),
                                 chaotic=np.zeros((m, len(scene.frequencies), 3), bool), andness=zeros + 1,
                                 andness_sem=zeros, xorness=zeros + 1, xorness_sem=zeros, valid=zeros == 0)


def _in_process(monkeypatch, module):
    monkeypatch.setattr(module.authors_code, "_pool", lambda code, workers: contextlib.nullcontext(
        types.SimpleNamespace(imap=map)))
    import jaxgran

    monkeypatch.setattr(jaxgran, "evaluate", _ours)


def test_reproduce_paper_with_authors_judges_after_the_parts_and_the_page_reads_it(tmp_path, monkeypatch, capsys):
    module = _script(monkeypatch, "experiments/paper/reproduce_paper.py")
    checkout, calls = _their_code(monkeypatch, tmp_path, "AND-XOR")
    _in_process(monkeypatch, module)
    out, docs = tmp_path / "runs", tmp_path / "docs" / "paper"

    def parts(out_, presets, docs_, tiny):  # the finished parts the judge reads: the committed front
        calls.append(("parts", docs_))
        for part, name in (("nsga2", "front.json"), ("design", "summary.json")):
            (out_ / "gecco2022" / part).mkdir(parents=True, exist_ok=True)
            (out_ / "gecco2022" / part / name).write_bytes((PAPER / part / name).read_bytes())
        run_folder.write_json(out_ / paper.TIMING, {})
        return {}

    monkeypatch.setattr(module.paper, "run", parts)
    monkeypatch.setattr(module.paper, "write_page", lambda d: calls.append(("page", paper_page._authors(d / "gecco2022"))))
    argv = ["reproduce_paper.py", "--preset", "gecco2022", "--out", str(out), "--docs", str(docs), "--authors",
            str(checkout), "--judge-draws", "2", "--judge-replicas", "2", "--judge-workers", "1"]
    monkeypatch.setattr(sys, "argv", argv)
    assert module.main() == 0
    # the parts (the page not yet written), their FIRE on 4 materials, 2 draws x 6 runs each, then the page
    assert calls[0] == ("parts", None)
    assert calls[1:-1] == ["relax"] * 4 + ["drive"] * 4 * 2 * 6
    page = calls[-1][1]
    assert page[-1] == "Verdict: every regular case (24) agrees to 1e-06 in every draw."
    record = run_folder.read_json(out / "gecco2022" / "authors" / "authors.json")
    assert [m["genome"] for m in record["materials"]] == [m["genome"] for m in run_folder.read_json(
        PAPER / "authors" / "authors.json")["materials"]]  # the committed judgement's four
    assert (docs / "gecco2022" / "authors" / "authors.json").read_bytes() == \
        (out / "gecco2022" / "authors" / "authors.json").read_bytes()
    del calls[:]
    capsys.readouterr()
    assert module.main() == 0  # the same settings: read back, their code not run again
    assert calls[0] == ("parts", None) and calls[1][0] == "page" and len(calls) == 2
    assert "finished, read back" in capsys.readouterr().out
    monkeypatch.setattr(sys, "argv", argv[:-4] + ["--judge-draws", "3"])
    assert module.main() == 2  # other settings: refused before the parts run again
    assert len(calls) == 2
    assert "holds a judgement with other settings: draws 2 (not 3)" in capsys.readouterr().err


def test_run_evoapps2022_with_authors_judges_the_mass_model_after_the_arms(tmp_path, monkeypatch, capsys):
    module = _script(monkeypatch, "experiments/companions/run_evoapps2022.py")
    checkout, calls = _their_code(monkeypatch, tmp_path, "AND-ness")
    _in_process(monkeypatch, module)
    monkeypatch.setattr(evoapps2022, "run", lambda folder, config: calls.append(("arm", folder.name)))
    monkeypatch.setattr(module, "compare", lambda out, summaries: {})
    monkeypatch.setattr(module, "plot", lambda out, arms: None)
    monkeypatch.setattr(sys, "argv", ["run_evoapps2022.py", "--out", str(tmp_path / "runs"), "--gates", "AND",
                                      "--authors", str(checkout), "--judge-materials", "2", "--judge-draws", "2",
                                      "--judge-replicas", "2", "--judge-workers", "1"])
    assert module.main() == 0
    # both arms, their steepest descent once (their cache), then 2 genomes x 2 draws x 3 cases
    assert calls == [("arm", "mass_AND"), ("arm", "stiffness_AND"), "relax"] + ["drive"] * 12
    record = run_folder.read_json(tmp_path / "runs" / "authors" / "authors.json")
    assert record["verdict"] == "every regular case (6) agrees to 1e-06 in every draw"
    assert [m["genome"] for m in record["materials"]] == ["0" * 30, "1" * 30]
    assert [m["their_andness"] for m in record["materials"]] == [1.0, 1.0]  # 2 g11 / (g10 + g01), all gains 1


@pytest.mark.parametrize("script, folder", [("experiments/paper/reproduce_paper.py", "AND-XOR"),
                                            ("experiments/companions/run_evoapps2022.py", "AND-ness")])
def test_authors_that_is_not_their_code_is_refused_in_one_line_before_any_work(script, folder, tmp_path,
                                                                               monkeypatch, capsys):
    module = _script(monkeypatch, script)
    work = lambda *a, **k: pytest.fail("work started")
    monkeypatch.setattr(paper, "run", work)
    monkeypatch.setattr(evoapps2022, "run", work)
    (tmp_path / "elsewhere").mkdir()
    monkeypatch.setattr(sys, "argv", [script, "--out", str(tmp_path / "runs"), "--authors", str(tmp_path / "elsewhere")])
    assert module.main() == 2
    err = capsys.readouterr().err
    assert err == f"error: --authors: {tmp_path / 'elsewhere' / folder / 'MD_functions.py'} does not exist " \
                  "(not a checkout of their code)\n"
    assert not (tmp_path / "runs").exists()
