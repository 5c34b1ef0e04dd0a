"""The command line, `python -m jaxgran evaluate | half-adder`, and its `--set FIELD=VALUE` reading
(`jaxgran.cli`): every preset works or is refused in one line before any work starts."""

import json

import numpy as np
import pytest

import jaxgran
import jaxgran.__main__ as main
from jaxgran import evaluation
from jaxgran.cli import parse_assignments
from jaxgran.scene import PRESETS, preset, sheet_fields

TINY = ["--set", "steps=1000", "--set", "record_start=500"]  # window 500: w = 7 to 20 lie inside [4.8, 590]


def no_work(monkeypatch):
    """Make any simulation fail the test: what is refused must be refused before it."""
    def refuse(*args, **kwargs):
        raise AssertionError("the command simulated before refusing")

    monkeypatch.setattr(evaluation, "evaluate", refuse)
    monkeypatch.setattr(evaluation, "relax", refuse)


def refused(capsys, argv, *words):
    """`argv` exits with status 2, nothing on stdout and one line on stderr that holds `words`."""
    assert main.main(argv) == 2
    out, err = capsys.readouterr()
    assert out == "" and len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    for word in words:
        assert word in err, (word, err)
    return err


def test_a_gate_of_another_arity_is_refused_before_any_work(monkeypatch, capsys):
    """A 3-input gate on gecco2023's 2-input scene used to run the whole evaluation, then die in
    `gate_errors` with a traceback (defect 5)."""
    no_work(monkeypatch)
    k = ",".join(["5"] * 30)
    refused(capsys, ["evaluate", "--preset", "gecco2023", "--gate", "XOR3", "--stiffness", k, *TINY],
            "--gate", "XOR3", "3 inputs", "2")
    refused(capsys, ["evaluate", "--preset", "gecco2023", "--gate", "NOPE", "--stiffness", k], "NOPE")
    # gate errors need every case measured, as source disks do: a gate on a scene without them is refused
    refused(capsys, ["evaluate", "0" * 30, "--gate", "NAND"], "--gate", "source")


@pytest.mark.parametrize("argv,words", [
    (["evaluate", "0" * 30, "--seed", "-1", "--replicas", "2"], ["seed", ">= 0"]),  # numpy refused it after FIRE
    (["evaluate", "0" * 30, "--set", "steps=none"], ["steps", "an integer"]),
    (["evaluate", "0" * 30, "--set", "frequencies=7,10,x"], ["frequencies", "numbers"]),
    (["evaluate", "--stiffness", ",".join(["11"] * 30)], ["stiffness", "[1, 10]"]),
    (["evaluate", "--stiffness", ",".join(["5"] * 30), "--inputs", "2,27"], ["inputs", "[0, 29]"]),
    (["half-adder", "0" * 30, "--set", "frequencies=7,10,13"], ["two frequencies"]),
])
def test_bad_input_is_refused_in_one_line_before_any_work(monkeypatch, capsys, argv, words):
    no_work(monkeypatch)
    refused(capsys, argv, *words)


@pytest.mark.slow
def test_stiffness_on_a_three_input_scene(capsys):
    """`--stiffness` with `--inputs` of three disks on a 3-input scene (it was refused: "--inputs 2
    disks", defect 6). The record holds the 7 driven cases, and its AND-ness is AND3's, worked by hand
    from its gains: g111 over the mean of the other six."""
    k = [1.0, 2.5, 10.0, 4.0, 7.0, 1.0]
    flags = ["--sheet", "2x3", "--set", "input_disks=0,1,2", *TINY, "--replicas", "2", "--json"]
    assert main.main(["evaluate", "--stiffness", ",".join(map(str, k)), "--inputs", "0,2,5", *flags]) == 0
    (record,) = json.loads(capsys.readouterr().out)
    assert record["inputs"] == [0, 2, 5] and record["stiffness"] == k
    assert list(record["gains"]["7"]) == ["001", "010", "011", "100", "101", "110", "111"]
    g = record["gains"]["7"]
    assert record["andness"] == pytest.approx(g["111"] / np.mean([g[c] for c in g if c != "111"]), rel=1e-12)
    g = record["gains"]["10"]
    odd = [c for c in g if c.count("1") % 2]
    assert record["xorness"] == pytest.approx(np.mean([g[c] for c in odd]) / np.mean([g[c] for c in g if c not in odd]),
                                              rel=1e-12)
    assert main.main(["evaluate", "--stiffness", ",".join(map(str, k)), "--inputs", "0,2,5", *flags[:-1]]) == 0
    table = capsys.readouterr().out
    assert "AND3@7" in table and "XOR3@10" in table
    # the scene's three ports by default; two disks where the scene has three are refused in one line
    assert main.main(["evaluate", "--stiffness", ",".join(map(str, k)), *flags]) == 0
    assert json.loads(capsys.readouterr().out)[0]["inputs"] == [0, 1, 2]
    refused(capsys, ["evaluate", "--stiffness", ",".join(map(str, k)), "--inputs", "0,2", *flags], "--inputs", "3")
    refused(capsys, ["evaluate", "--stiffness", "1,2", *flags], "--stiffness", "6")


@pytest.mark.slow
def test_gate_errors_of_a_three_input_gate_with_source_disks(capsys):
    """gecco2023 with three inputs, on a 2x3 sheet (source disk 3, output 4), measures all 8 cases, and
    `--gate XOR3` reports its errors: the gains rounded to 2 decimals against XOR3's truth table, written
    out here by hand (one replica: the replica mean is the one run's). Also the fast representative of the
    loop over presets below: a binary genome and the half adder (here the full adder) work there too."""
    xor3 = {"000": 0, "001": 1, "010": 1, "011": 0, "100": 1, "101": 0, "110": 0, "111": 1}
    flags = ["--preset", "gecco2023", "--sheet", "2x3", "--set", "input_disks=0,1,2", *TINY, "--replicas", "1"]
    assert main.main(["evaluate", "--gate", "XOR3", "--stiffness", "1,2,3,4,5,6", *flags, "--json"]) == 0
    (record,) = json.loads(capsys.readouterr().out)
    assert record["gate"] == "XOR3"
    for w in ("10", "20"):
        gains = record["gains"][w]
        assert list(gains) == list(xor3)
        errors = [abs(np.round(gains[c], 2) - xor3[c]) for c in xor3]
        assert record["mean_error"][w] == pytest.approx(np.mean(errors), abs=1e-15)
        assert record["worst_error"][w] == pytest.approx(max(errors), abs=1e-15)
    # the default gate, NAND, has two inputs: on three no gate errors are reported, the gains are
    assert main.main(["evaluate", "--stiffness", "1,2,3,4,5,6", *flags, "--json"]) == 0
    (record,) = json.loads(capsys.readouterr().out)
    assert "gate" not in record and len(record["gains"]["10"]) == 8
    for command in (["evaluate", "010110"], ["half-adder", "010110"]):
        assert not works_or_refuses(capsys, [*command, *flags])


def test_set_reads_each_field_as_its_declared_type():
    """`--set` reads a value as the field's declared type, not as its current value's (defect 19): an
    Optional[int] field that is None today (candidate_shells) reads `2` as the integer 2, where it used to
    read the float 2.0, which `Scene` then refused. `none` gives None on an Optional field and a clear
    error on any other."""
    exact = jaxgran.physical(candidate_shells=None)
    changes = parse_assignments(exact, ["candidate_shells=2"])
    assert changes == {"candidate_shells": 2} and type(changes["candidate_shells"]) is int
    assert exact.replace(**changes).candidate_shells == 2
    assert parse_assignments(jaxgran.physical(), ["candidate_shells=none", "dt=None", "k_mixed=none"]) == \
        {"candidate_shells": None, "dt": None, "k_mixed": None}
    assert parse_assignments(jaxgran.physical(), ["k_mixed=0.5", "tone_amplitudes=0.01,0.02"]) == \
        {"k_mixed": 0.5, "tone_amplitudes": (0.01, 0.02)}
    assert parse_assignments(jaxgran.physical(), ["frequencies=7", "input_disks=1,2,4", "contact_model=gecco2022"]) \
        == {"frequencies": (7.0,), "input_disks": (1, 2, 4), "contact_model": "gecco2022"}
    for assignment, words in (("steps=none", "steps"), ("frequencies=none", "frequencies"),
                              ("steps=1e4", "steps"), ("nosuch=1", "nosuch"), ("steps", "FIELD=VALUE"),
                              ("k_stiff=1e5", "dt")):  # a value the scene refuses is refused here, at once
        with pytest.raises(ValueError, match=words) as error:
            parse_assignments(jaxgran.physical(), [assignment])
        assert len(str(error.value).splitlines()) == 1


def presets_and_commands():
    """Every preset, with a binary genome (on its sheet and on a 3x4 one), with --stiffness (one value
    mid-range) and as a half adder."""
    for name in sorted(PRESETS):
        s = preset(name)
        k = ",".join([format((s.k_soft + s.k_stiff) / 2, "g")] * s.n_disks)
        bits = lambda n: ("01" * n)[:n]
        small = s.replace(**sheet_fields(3, 4, s.lattice)).n_disks  # 12, or 11 on a boxed lattice
        for label, command in (("genome", ["evaluate", bits(s.n_disks)]),
                               ("sheet", ["evaluate", bits(small), "--sheet", "3x4"]),
                               ("stiffness", ["evaluate", "--stiffness", k]), ("half-adder", ["half-adder", "0" * s.n_disks])):
            yield pytest.param(name, command, id=f"{name}-{label}")


def works_or_refuses(capsys, argv) -> str:
    """Runs `argv` with --json, then as a table: either both print (valid strict JSON, one record per
    material) or the first is refused in one line (returned)."""
    code = main.main([*argv, "--json"])
    out, err = capsys.readouterr()
    if code == 2:
        assert out == "" and len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
        return err
    assert code == 0, err
    records = json.loads(out, parse_constant=lambda c: pytest.fail(f"non-JSON constant {c}"))
    assert len(records) == 1
    assert main.main(argv) == 0
    assert capsys.readouterr().out.strip()
    return ""


@pytest.mark.slow  # 24 commands on 6 presets: about 5 minutes on 2 cores
@pytest.mark.parametrize("name,command", list(presets_and_commands()))
def test_every_preset_works_or_refuses_in_one_line(capsys, name, command):
    err = works_or_refuses(capsys, [*command, "--preset", name, *TINY, "--replicas", "2"])
    one_frequency = len(preset(name).frequencies) == 1
    assert bool(err) == (command[0] == "half-adder" and one_frequency), err  # only that is refused
    if err:
        assert "two frequencies" in err


def test_the_half_adder_of_a_one_frequency_preset_is_refused_before_any_work(monkeypatch, capsys):
    no_work(monkeypatch)
    from jaxgran import multifunction

    monkeypatch.setattr(multifunction, "respond", lambda *a, **k: pytest.fail("the half adder simulated"))
    refused(capsys, ["half-adder", "0" * 30, "--preset", "evoapps2022_stiffness"], "two frequencies")
