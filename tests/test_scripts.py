"""Every script in benchmarks/ and experiments/ runs, so that none rots unseen (the slow tier).

Each one (in the folders' subfolders too) runs at a tiny size in a subprocess, in a temporary folder,
and must exit 0. A script that needs what a test machine lacks (numba, several processes, the authors'
code) runs `--help` instead, which still imports it and builds its command line; `NOT_SCRIPTS` names
the files that are modules.
"""

import json
import pathlib
import subprocess
import sys

import pytest

import experiment_scripts

ROOT = pathlib.Path(__file__).resolve().parents[1]
SHORT = ["--set", "steps=1000", "--set", "record_start=500"]  # a 1000-step record, window 500
GENOME = "110100001011110111010000001000"
TINY = {
    "benchmarks/adaptive_confirm.py": ["--fronts", str(ROOT / "docs/paper/physical/nsga2/front.json"), "--members", "1",
                                       "--results", "{tmp}/adaptive_confirm.json"],
    "benchmarks/bench_evaluate.py": ["--help"],  # numba
    "benchmarks/bench_replicas.py": ["--genomes", "2", "--repeats", "1"],
    "benchmarks/contact_models.py": ["--genomes", "2", "--repeats", "1"],
    "benchmarks/dynamic_ports.py": ["--genomes", "2", "--repeats", "1"],
    "benchmarks/gpu_check.py": ["--help"],  # a GPU; its --quick CPU dry run takes minutes
    "benchmarks/gradient_cost.py": ["--materials", "2", "--genomes", "2", "--steps", "1000", "--repeats", "1"],
    "benchmarks/gradient_check.py": ["--points", "2", "--steps", "2000"],
    "benchmarks/phases.py": ["--genomes", "2", "--repeats", "1"],
    "benchmarks/profile_drive.py": ["--sizes", "2x3", "--runs", "2", "--steps", "2000", "--repeats", "1"],
    "benchmarks/retry_tiers.py": ["--genomes", "2", "--history", "none", "--repeats", "1",
                                  "--settings", "start:16,2,1", "resume:8,2,1", "--steps", "1000"],
    "benchmarks/roofline.py": ["--help"],  # numba
    "benchmarks/scaling.py": ["--sizes", "3x2", "--batches", "1", "--repeats", "1", "--out", "{tmp}/scaling"],
    "benchmarks/sheet_sizes.py": ["--sizes", "3x2", "4x3", "--genomes", "1"],
    "benchmarks/shortcuts.py": ["--genomes", "2"],
    "benchmarks/speed_accuracy.py": ["--samples", "4", "--replicas", "2", "--only", "dt x2", "--cost-genomes", "2",
                                     "--cost-rounds", "1", "--out", "{tmp}/sa"],
    "experiments/paper/animate.py": ["--genome", GENOME, "--frames", "3", "--out", "{tmp}/a.gif", *SHORT],
    "experiments/studies/cgm2024_comparison.py": ["--help"],  # the crystal's protocol: tests/test_cgm2024_protocol.py
    "experiments/studies/large_sheet_comparison.py": ["--help"],  # a tiny comparison: tests/test_large_sheet.py
    "experiments/studies/chaos_study.py": ["--samples", "3", "--replicas", "2", "--out", "{tmp}/chaos"],
    "experiments/studies/compare_contact_models.py": ["--samples", "3", "--out", "{tmp}/contacts"],
    "experiments/studies/compare_continuous.py": ["--help"],  # a gradient of the whole gecco2023 run: minutes
    "experiments/studies/compare_search.py": ["--help"],  # the same; tests/test_search_health.py runs its parts
    "experiments/studies/contrast_robustness.py": [GENOME],
    "experiments/studies/evaluate_cluster.py": ["--help"],  # several processes
    "experiments/companions/extract_gecco2023_bests.py": ["--help"],  # the authors' repository
    "experiments/studies/gradient_informativeness.py": ["--pilot", "--out", "{tmp}/inf", "--results", "{tmp}/inf.json"],
    "experiments/studies/gradients.py": ["--page-only", "--docs", "{tmp}/docs"],
    "experiments/studies/half_adder_arms.py": ["--runs", "1", "--population", "4", "--generations", "1", "--confirm", "2",
                                       "--out", "{tmp}/arms", *SHORT],
    "experiments/paper/plot_design.py": ["--genome", GENOME, "--replicas", "2", "--adder-replicas", "2", "--out",
                                   "{tmp}/figures", *SHORT],
    "experiments/paper/reproduce_paper.py": ["--help"],  # tests/test_paper.py runs it, at its tiny size, in process
    "experiments/companions/run_evoapps2022.py": ["--runs", "2", "--population", "4", "--generations", "2", "--confirm", "2",
                                      "--out", "{tmp}/evoapps"],
    "experiments/paper/run_nsga2.py": ["--population", "4", "--generations", "1", "--runs", "1", "--confirm", "2",
                                 "--out", "{tmp}/nsga2", *SHORT],
    "experiments/companions/run_polycomputing.py": ["--runs", "1", "--population", "4", "--generations", "1", "--confirm", "2",
                                         "--out", "{tmp}/poly", *SHORT],
    "experiments/paper/run_random_search.py": ["--samples", "4", "--confirm", "2", "--out", "{tmp}/random"],
    "experiments/studies/linear_response.py": ["--materials", "1", "--replicas", "2", "--amplitudes", "1e-4",
                                               "--out", "{tmp}/linear", "--figure", "{tmp}/linear.png"],
    "experiments/studies/run_relax.py": ["--designs", "1", "--steps", "2", "--no-log", "--out", "{tmp}/relax", *SHORT],
    "experiments/studies/straight_through.py": ["--help"],  # equal wall time: tests/test_straight_through.py
    "experiments/studies/tangent_vs_replicas.py": ["--materials", "1", "--replicas", "2", "--chunk", "1", "--out",
                                                   "{tmp}/tangent", "--results", "{tmp}/tangent.json"],
    "experiments/studies/screen_full_adder.py": ["--samples", "2", "--out", "{tmp}/screen.json", *SHORT],
    "experiments/studies/winners_curse.py": ["--runs", "1", "--population", "4", "--generations", "1", "--confirm", "2",
                                     "--out", "{tmp}/curse", *SHORT],
}
NOT_SCRIPTS = {"benchmarks/numba_reference.py": "the numba port, a module (tests/test_numba_reference.py)",
               "experiments/paper/authors_code.py": "the two judges by the authors' code (--authors), a module"}


def test_every_script_has_a_tiny_command():
    scripts = {str(p.relative_to(ROOT)) for d in ("benchmarks", "experiments") for p in (ROOT / d).rglob("*.py")}
    assert scripts == set(TINY) | set(NOT_SCRIPTS), scripts ^ (set(TINY) | set(NOT_SCRIPTS))


@pytest.mark.slow
@pytest.mark.parametrize("script", sorted(TINY))
def test_script_runs_at_a_tiny_size(script, tmp_path):
    args = [a.format(tmp=tmp_path) for a in TINY[script]]
    out = subprocess.run([sys.executable, str(ROOT / script), *args], capture_output=True, text=True, timeout=900,
                         cwd=tmp_path)
    assert out.returncode == 0, f"{script} {' '.join(args)}\n{out.stdout[-2000:]}\n{out.stderr[-4000:]}"


def test_plot_design_chooses_from_a_confirmed_front():
    """`--front` reads today's front.json: the confirmed values decide, a null one comes last."""
    module = experiment_scripts.load("plot_design")
    member = lambda genome, searched, confirmed: {
        "run": 0, "genome": genome, "and_contrast": searched[0], "xor_contrast": searched[1],
        "and_contrast_sem": None, "xor_contrast_sem": None, "replicas": 1,
        "confirmed": {"and_contrast": confirmed[0], "xor_contrast": confirmed[1], "valid": True, "replicas": 32}}
    front = [member("a", (9.0, 9.0), (1.0, 8.0)), member("b", (3.0, 4.0), (3.0, 2.5)),
             member("c", (5.0, 5.0), (None, 9.0))]
    assert module.chosen(front, "min")["genome"] == "b"  # the search's values would pick a
    assert module.chosen(front, "product")["genome"] == "a"


def test_plot_design_leaves_out_a_member_invalid_in_the_search(tmp_path):
    """A member whose search value is null (invalid in the search) is not chosen, whatever its confirmed
    values; a front of nothing else is refused in one line. A random search's front is read in the
    objectives its summary names."""
    module = experiment_scripts.load("plot_design")
    member = lambda genome, searched, confirmed: {
        "run": 0, "genome": genome, "andness": searched, "xorness": searched, "andness_sem": None,
        "xorness_sem": None, "replicas": 1,
        "confirmed": {"andness": confirmed, "xorness": confirmed, "valid": True, "replicas": 4}}
    front = [member("a", None, 9.0), member("b", 1.0, 2.0)]
    assert module.chosen(front, "product")["genome"] == "b"  # a's confirmed 81 took it
    with pytest.raises(ValueError, match="no member of the front is valid in the search"):
        module.chosen(front[:1], "min")
    random = [{"sample": 3, "genome": "c", "andness": 1.0, "xorness": 1.0, "xorness_w1": 9.0,
               "confirmed": {"andness": 2.0, "xorness": 3.0, "xorness_w1": 50.0, "valid": True}},
              {"sample": 4, "genome": "d", "andness": 1.0, "xorness": 1.0, "xorness_w1": 1.0,
               "confirmed": {"andness": 2.0, "xorness": 2.0, "xorness_w1": 1.0, "valid": True}}]
    (tmp_path / "front.json").write_text(json.dumps(random))
    (tmp_path / "summary.json").write_text(json.dumps({"objectives": ["andness", "xorness_w1"]}))
    assert module.chosen(random, "product", module.front_objectives(tmp_path / "front.json"))["genome"] == "c"
    (tmp_path / "summary.json").write_text(json.dumps({}))  # a summary of before it named them: the paper's two
    assert module.front_objectives(tmp_path / "front.json") is None
    assert module.chosen(random, "product")["genome"] == "c"  # 6 against 4
    random[1]["confirmed"]["xorness"] = 4.0
    assert module.chosen(random, "product")["genome"] == "d"  # 8 against 6
