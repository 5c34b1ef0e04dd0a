"""The search scripts' shared command line (`jaxgran.search.runs.options`): each script's options read as
they did before they shared it (names, defaults, choices and help, recorded from the scripts of
81805c9), and parsed options give the settings the scripts gave then."""

import argparse
import importlib.util
import pathlib

import pytest

import jaxgran
from jaxgran.search.runs import experiment, gradient_run, options, random_search

ROOT = pathlib.Path(__file__).resolve().parents[1]
SCRIPTS = {"run_nsga2": "experiments/paper/run_nsga2.py", "run_random_search": "experiments/paper/run_random_search.py",
           "run_relax": "experiments/studies/run_relax.py"}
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
        "--functions": (None, ["AND", "XOR"], None, "+", "GATE", "one gate per drive frequency (default: AND XOR, the paper's)"),
        "--measure": (None, "gain", ["gain", "contrast"], None, None, None),
        "--replicas": ("int", 1, None, None, None, "replicas of a new material (default 1)"),
        "--max-replicas": ("int", None, None, None, None,
                           "replicas a guarded entrant may accumulate (default: --replicas, no guard)"),
        "--objective": (None, "mean", ["mean", "lcb"], None, None, None),
        "--lcb-level": ("float", 0.975, None, None, None, None),
        "--budget": ("int", None, None, None, None, "stop after this many replica-runs"),
        "--confirm": ("int", 16, None, None, None, "fresh replicas that re-measure the final fronts (default 16)"),
        "--confirm-seed": ("int", None, None, None, None, "their seed (default: --seed + 10000)"),
        "--confirm-adaptive": (None, None, ["spread", "tangent"], None, None, ADAPTIVE),
        "--out": ("Path", None, None, None, None, None)},
    "run_random_search": {
        "--samples": ("int", 5000, None, None, None, None), "--seed": ("int", 0, None, None, None, None),
        "--preset": (None, "physical", PRESETS, None, None, None), "--dtype": (None, None, FLOATS, None, None, DTYPE),
        "--chunk": ("int", 250, None, None, None, None),
        "--replicas": ("int", None, None, None, None, "runs per driven case (default 4; 1 in gecco2022, the paper's protocol)"),
        "--confirm": ("int", 16, None, None, None,
                      "fresh replicas that re-measure the front and the extremes (default 16)"),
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
    spec = importlib.util.spec_from_file_location(name, ROOT / SCRIPTS[name])
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _signature(action) -> tuple:
    if action.nargs == 0:
        return "flag", action.help
    return (getattr(action.type, "__name__", None), action.default, None if action.choices is None else list(action.choices),
            action.nargs, action.metavar, action.help)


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
                   "--max-replicas", "8", "--objective", "lcb", "--lcb-level", "0.9", "--budget", "100", "--confirm",
                   "3", "--confirm-seed", "5", "--confirm-adaptive", "spread"],
     experiment.default_config(population=4, generations=3, runs=2, seed=7, preset="gecco2022", dtype="float32",
                               crossover=0.5, bit_flip=0.1, distinct=True, functions=["AND", "AND"], measure="gain",
                               replicas=2, max_replicas=8, objective="lcb", lcb_level=0.9, budget=100, confirm=3,
                               confirm_seed=5, confirm_adaptive="spread",
                               scene={"steps": 1000, "record_start": 500})),
    ("run_random_search", [], random_search.default_config()),
    ("run_random_search", ["--samples", "9", "--seed", "2", "--preset", "fast", "--dtype", "float64", "--chunk", "3",
                           "--replicas", "5", "--confirm", "4"],
     random_search.default_config(samples=9, seed=2, preset="fast", dtype="float64", chunk=3, replicas=5, confirm=4)),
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
