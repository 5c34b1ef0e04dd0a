"""The search scripts' shared command line (`jaxgran.search.runs.options`): each script's options read as
they did before they shared it (names, defaults, choices and help, recorded from the scripts of
81805c9), and parsed options give the settings the scripts gave then."""

import argparse
import json
import pathlib

import numpy as np
import pytest

import jaxgran
from jaxgran.search.runs import experiment, gradient_run, options, random_search

import experiment_scripts

SCRIPTS = ("run_nsga2", "run_random_search", "run_relax")  # experiments/paper/ and experiments/studies/
PRESETS = sorted(jaxgran.PRESETS)
FLOATS = ["float64", "float32"]
DTYPE = "float type (default: the preset's, float32 in fast and float64 otherwise)"
SET = "change a Scene field, as in `python -m jaxgran evaluate`"
ADAPTIVE = ("all --confirm replicas only for the designs that need them, the others 2, decided by 2 replicas' "
            "spread or by one tangent run per case (default: every design all)")
# option: (type, default, choices, nargs, metavar, help), or ("flag", help) for an option without a value
RECORDED = {
    "run_nsga2": {
        "--population": ("int", 50, None, None, None, None), "--generations": ("int", 250, None, None, None, None),
        "--runs": ("int", 5, None, None, None, None), "--seed": ("int", 0, None, None, None, None),
        "--preset": (None, "physical", PRESETS, None, None, None), "--dtype": (None, None, FLOATS, None, None, DTYPE),
        "--crossover": ("float", 0.2, None, None, None, None), "--bit-flip": ("float", 0.05, None, None, None, None),
        "--distinct": ("flag", "eliminate duplicate offspring, as pymoo does (off: the paper's loop)"),
        "--set": (None, [], None, None, "FIELD=VALUE", SET),
        "--functions": (None, ["AND", "XOR"], None, "+", "GATE",
                        "one gate per drive frequency (default: AND XOR, the paper's)"),
        "--measure": (None, "gain", ["gain", "contrast"], None, None, None),
        "--replicas": ("int", 1, None, None, None, "replicas of a new material (default 1)"),
        "--max-replicas": ("int", None, None, None, None,
                           "replicas a guarded entrant may accumulate (default: --replicas, no guard)"),
        "--objective": (None, "mean", ["mean", "lcb"], None, None, None),
        "--lcb-level": ("float", 0.975, None, None, None, None),
        "--budget": ("int", None, None, None, None, "stop after this many replica-runs"),
        "--wall-budget": ("float", None, None, None, None,
                          "stop before a generation that would end past this many seconds"),  # new
        "--confirm": ("int", 16, None, None, None, "fresh replicas that re-measure the final fronts (default 16)"),
        "--confirm-seed": ("int", None, None, None, None, "their seed (default: --seed + 10000)"),
        "--confirm-adaptive": (None, None, ["spread", "tangent"], None, None, ADAPTIVE),
        "--out": ("Path", None, None, None, None, None)},
    "run_random_search": {
        "--samples": ("int", 5000, None, None, None, None), "--seed": ("int", 0, None, None, None, None),
        "--preset": (None, "physical", PRESETS, None, None, None), "--dtype": (None, None, FLOATS, None, None, DTYPE),
        "--chunk": ("int", 250, None, None, None, None),
        "--replicas": ("int", None, None, None, None,
                       "runs per driven case (default 4; 1 in gecco2022, the paper's protocol)"),
        "--confirm": ("int", 16, None, None, None,
                      "fresh replicas that re-measure the front and the extremes (default 16)"),
        "--confirm-adaptive": (None, None, ["spread", "tangent"], None, None, ADAPTIVE),  # new, run_nsga2.py's
        "--out": ("Path", None, None, None, None, None)},
    "run_relax": {
        "--designs": ("int", 8, None, None, None, None), "--steps": ("int", 60, None, None, None, None),
        "--learning-rate": ("float", 0.1, None, None, None, None), "--clip": ("float", 1.0, None, None, None, None),
        "--penalty": ("float", 1.0, None, None, None, None), "--polish": ("int", 2, None, None, None, None),
        "--seed": ("int", 0, None, None, None, None), "--dtype": (None, "float64", FLOATS, None, None, None),
        "--no-log": ("flag", "scalarise the objectives, not their logarithms"),
        "--remat": ("int", 100, None, None, None, None),
        "--binarize": (None, "penalty", ["penalty", "straight_through"], None, None, None),
        "--set": (None, [], None, None, "FIELD=VALUE", SET),  # had no help: it has the shared one now
        "--out": ("Path", None, None, None, None, None)},
}


def _script(name: str):
    return experiment_scripts.load(name)


def _signature(action) -> tuple:
    if action.nargs == 0:
        return "flag", action.help
    choices = None if action.choices is None else list(action.choices)
    return getattr(action.type, "__name__", None), action.default, choices, action.nargs, action.metavar, action.help


@pytest.mark.parametrize("name", sorted(SCRIPTS))
def test_each_script_has_the_options_it_had(name):
    parser = _script(name).parser()
    got = {a.option_strings[0]: _signature(a) for a in parser._actions if a.option_strings[0] != "-h"}
    assert got == RECORDED[name]
    assert parser.description == _script(name).__doc__  # its docstring, shown as written
    assert parser.formatter_class is argparse.RawDescriptionHelpFormatter


CASES = [  # script, arguments, the settings the script's own code gave them (81805c9)
    ("run_nsga2", [], experiment.default_config()),
    ("run_nsga2", ["--population", "4", "--generations", "3", "--runs", "2", "--seed", "7", "--preset", "gecco2022",
                   "--dtype", "float32", "--crossover", "0.5", "--bit-flip", "0.1", "--distinct", "--set", "steps=1000",
                   "--set", "record_start=500", "--functions", "AND", "AND", "--measure", "gain", "--replicas", "2",
                   "--max-replicas", "8", "--objective", "lcb", "--lcb-level", "0.9", "--budget", "100", "--wall-budget",
                   "60", "--confirm", "3", "--confirm-seed", "5", "--confirm-adaptive", "spread"],
     experiment.default_config(population=4, generations=3, runs=2, seed=7, preset="gecco2022", dtype="float32",
                               crossover=0.5, bit_flip=0.1, distinct=True, functions=["AND", "AND"], measure="gain",
                               replicas=2, max_replicas=8, objective="lcb", lcb_level=0.9, budget=100,
                               wall_budget=60.0, confirm=3, confirm_seed=5, confirm_adaptive="spread",
                               scene={"steps": 1000, "record_start": 500})),
    ("run_random_search", [], random_search.default_config()),
    ("run_random_search", ["--samples", "9", "--seed", "2", "--preset", "fast", "--dtype", "float64", "--chunk", "3",
                           "--replicas", "5", "--confirm", "4", "--confirm-adaptive", "tangent"],
     random_search.default_config(samples=9, seed=2, preset="fast", dtype="float64", chunk=3, replicas=5, confirm=4,
                                  confirm_adaptive="tangent")),
    ("run_relax", [], gradient_run.default_config()),
    ("run_relax", ["--designs", "2", "--steps", "3", "--learning-rate", "0.2", "--clip", "0.5", "--penalty", "2",
                   "--polish", "0", "--seed", "4", "--dtype", "float32", "--no-log", "--remat", "10", "--binarize",
                   "straight_through", "--set", "dt=none"],
     gradient_run.default_config(designs=2, steps=3, learning_rate=0.2, clip=0.5, penalty=2.0, polish=0, seed=4,
                                 dtype="float32", log=False, remat=10, binarize="straight_through",
                                 scene={"dt": None})),
]
DEFAULT_CONFIGS = {"run_nsga2": experiment.default_config, "run_random_search": random_search.default_config,
                   "run_relax": gradient_run.default_config}


@pytest.mark.parametrize("name, argv, expected", CASES)
def test_parsed_options_give_the_settings_the_scripts_gave(name, argv, expected):
    args = _script(name).parser().parse_args(argv)
    assert options.settings(args, DEFAULT_CONFIGS[name]) == expected


def test_relax_logs_by_default():
    parse = lambda *argv: options.settings(_script("run_relax").parser().parse_args(argv), gradient_run.default_config)
    assert parse()["log"] is True and parse("--no-log")["log"] is False


def test_main_names_the_folder_by_its_options_and_refuses_a_bad_setting_before_any_work(tmp_path, monkeypatch, capsys):
    """`--out` by default `runs/<name>-<date>-<time>`, the name formatted with the options; a refused
    setting (here a `--set` on a field the preset refuses) is one line, exit status 2, and nothing run."""
    monkeypatch.chdir(tmp_path)
    runs = []
    run = lambda out, config: runs.append((out, config)) or {"done": 1}
    monkeypatch.setattr("sys.argv", ["run_nsga2.py", "--preset", "fast", "--population", "6"])
    assert options.main(_script("run_nsga2").parser(), experiment.default_config, run, "nsga2-{preset}") == 0
    (out, config), = runs
    assert out.parent == pathlib.Path("runs") and out.name.startswith("nsga2-fast-")
    assert config == experiment.default_config(preset="fast", population=6, replicas=1)
    capsys.readouterr()
    monkeypatch.setattr("sys.argv", ["run_nsga2.py", "--set", "steps=-3", "--out", str(tmp_path / "x")])
    assert options.main(_script("run_nsga2").parser(), experiment.default_config, run, "nsga2-{preset}") == 2
    error = capsys.readouterr().err.strip()
    assert error.startswith("error: ") and "steps" in error and "\n" not in error
    assert len(runs) == 1 and not (tmp_path / "x").exists()


# ---- the random search's adaptive confirmation (--confirm-adaptive) ---------------------------------
def _gains(genomes, scene, replicas, first_replica=0, seed=0):
    """Made-up gains `[G, R, F, 3]` (01, 10, 11) of replicas `first_replica, ...`, each a function of the
    genome, the replica index, the seed and the drive frequency alone: a material whose first disk is
    stiff spreads by 30 % over its replicas (chaotic), the others by 1e-9 (regular: under the chaos rule's
    1e-7 of float64)."""
    g = np.asarray(genomes, np.int64).reshape(-1, scene.n_disks)
    weight = (g @ np.arange(1, scene.n_disks + 1))[:, None, None, None]
    r = (first_replica + np.arange(replicas))[None, :, None, None]
    w = np.asarray(scene.frequencies)[None, None, :, None]
    case = np.array([1.0, 1.7, 2.3])
    base = 1 + (weight % 7 + w * case) / 10
    spread = np.where(g[:, 0] == 1, 0.3, 1e-9)[:, None, None, None]
    return base * (1 + spread * np.sin(seed + 3.1 * r + weight + w * case)), np.ones(len(g), bool)


def _by_hand(genome: str, scene, replicas: int, seed: int) -> dict:
    """AND-ness at w1, XOR-ness at w2 and at w1 of the made-up gains' replica means (replicas 1 ...)."""
    m = _gains(np.array([[int(b) for b in genome]]), scene, replicas, 1, seed)[0][0].mean(0)  # [F, 3]
    xor = lambda g: (g[0] + g[1]) / 2 / g[2]
    return {"andness": 1 / xor(m[0]), "xorness": xor(m[1]), "xorness_w1": xor(m[0])}


@pytest.fixture
def made_up(monkeypatch):
    """The random search measures `_gains`; the tangent flags the materials whose first disk is stiff."""
    from jaxgran import tangent
    from jaxgran.search.objectives import Objective

    monkeypatch.setattr(Objective, "sample", lambda self, genomes, scene, replicas=None, first_replica=0, seed=0:
                        _gains(genomes, scene, replicas, first_replica, seed))
    monkeypatch.setattr(tangent, "flags", lambda genomes, scene, seed: tangent.TangentResult(
        **{**dict.fromkeys(tangent.TangentResult._fields),
           "sound": np.ones(len(genomes), bool),
           "chaotic": np.broadcast_to((np.asarray(genomes)[:, 0] == 1)[:, None, None], (len(genomes), 2, 3))}))


def _points(out: pathlib.Path, summary: dict) -> dict:
    front = json.loads((out / "front.json").read_text())
    return {p["sample"]: p for p in front + list(summary["marked"].values())}


def test_the_random_searchs_default_confirmation_is_every_material_all_replicas(tmp_path, made_up):
    """Default (None): every record 4 replicas, each value the numpy one of the made-up gains' means over
    replicas 1-4 (seed + 10000); a folder written before the setting existed is read back, not refused."""
    config = random_search.default_config(samples=8, chunk=4, replicas=2, confirm=4)
    assert config["confirm_adaptive"] is None
    summary = random_search.run(tmp_path, config)
    points, scene = _points(tmp_path, summary), jaxgran.physical()
    assert points and summary["confirmation"]["replica_runs"] == 2 * 4 * summary["confirmation"]["materials"]
    for p in points.values():
        assert p["confirmed"]["replicas"] == 4
        for name, value in _by_hand(p["genome"], scene, 4, 10_000).items():
            assert p["confirmed"][name] == pytest.approx(value, rel=1e-13)
    before = json.loads((tmp_path / "config.json").read_text())
    del before["confirm_adaptive"]
    (tmp_path / "config.json").write_text(json.dumps(before))
    assert random_search.run(tmp_path, config) == summary


@pytest.mark.parametrize("adaptive", ["spread", "tangent"])
def test_the_random_searchs_adaptive_confirmation_agrees_with_all_replicas_within_its_error(tmp_path, made_up,
                                                                                           adaptive):
    """Adaptive: a regular material gets 2 replicas (1-2), a chaotic one all 4; each value, the authors'
    XOR-ness at w1 too, is the numpy one over the record's own replicas, within 3 standard errors of the
    default's (a chaotic material's equal to it), and the summary counts each record's own replicas."""
    fixed = random_search.run(tmp_path / "fixed", random_search.default_config(samples=8, chunk=4, replicas=2,
                                                                               confirm=4))
    config = random_search.default_config(samples=8, chunk=4, replicas=2, confirm=4, confirm_adaptive=adaptive)
    summary = random_search.run(tmp_path / adaptive, config)
    every, points, scene = _points(tmp_path / "fixed", fixed), _points(tmp_path / adaptive, summary), jaxgran.physical()
    assert points.keys() == every.keys()
    chaotic = {i for i, p in points.items() if p["genome"][0] == "1"}
    assert 0 < len(chaotic) < len(points)  # both kinds confirmed
    assert summary["confirmation"]["replica_runs"] == 2 * sum(2 + 2 * (i in chaotic) for i in points)
    for i, p in points.items():
        c, f = p["confirmed"], every[i]["confirmed"]
        assert c["replicas"] == (4 if i in chaotic else 2)
        for name, value in _by_hand(p["genome"], scene, c["replicas"], 10_000).items():
            assert c[name] == pytest.approx(value, rel=1e-13)
            assert abs(c[name] - f[name]) <= 3 * np.hypot(c[f"{name}_sem"], f[f"{name}_sem"])
            if i in chaotic:
                assert c[name] == pytest.approx(f[name], rel=1e-13)
            else:
                assert c[name] != f[name]  # 2 replicas, not 4: a difference, within the error


def test_the_random_search_refuses_a_bad_adaptive_setting_before_any_work():
    with pytest.raises(ValueError, match="confirm adaptive must be one of"):
        random_search.default_config(confirm_adaptive="sometimes")
