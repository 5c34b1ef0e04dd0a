"""docs/gradients.md's summary: the verdict on a problem against hand-worked rank statistics."""

import json
import pathlib

import pytest

from jaxgran.search.runs import gradients_page

ROOT = pathlib.Path(__file__).resolve().parents[1]


def problem(better="higher", grad=(3.0, 4.0, 5.0), box=(0.0, 1.0, 2.0)):
    return {"name": "toy", "parameters": 3, "budget_s": 10.0, "better": better,
            "methods": {"adam": {"kind": "gradient", "confirmed": list(grad), "wall_s": [10.0] * len(grad)},
                        "cmaes": {"kind": "black-box", "confirmed": list(box), "wall_s": [9.0] * len(box)}}}


def test_separated_seeds_give_the_exact_smallest_p():
    # every gradient seed above every black-box seed: U = 9 of 9, exact one-sided p = 1 / C(6, 3) = 0.05
    c = gradients_page.comparison(problem())
    assert c["best_gradient"] == "adam" and c["best_black_box"] == "cmaes"
    assert c["p_gradient_better"] == pytest.approx(1 / 20) and c["p_gradient_worse"] == pytest.approx(1.0)
    assert c["methods"]["adam"]["median"] == 4.0 and c["methods"]["adam"]["quartiles"] == [3.5, 4.5]


def test_lower_is_better_flips_the_verdict():
    c = gradients_page.comparison(problem("lower"))
    assert c["p_gradient_better"] == pytest.approx(1.0)  # every gradient seed is worse
    assert c["p_gradient_worse"] == pytest.approx(1 / 20)
    assert c["methods"]["cmaes"]["median"] == 1.0


def test_an_invalid_best_ranks_below_every_valid_one():
    # lower is better, yet an invalid (null) gradient seed is the worst of all: p as if it were +inf
    c = gradients_page.comparison(problem("lower", grad=(None, -5.0, -4.0), box=(0.0, 1.0, 2.0)))
    # ranks (better first): -5, -4 beat all three black-box seeds, null loses to all: U = 6 of 9
    assert c["p_gradient_better"] == pytest.approx(0.35)  # exact: P(U >= 6) = 7/20
    assert c["methods"]["adam"]["median"] == -4.0 and c["methods"]["adam"]["quartiles"] == [None, -4.5]


def test_the_page_and_summary_are_written_from_problem_files(tmp_path):
    (tmp_path / "toy.json").write_text(json.dumps({**problem(), "pilot": True}))
    problems = gradients_page.collect(tmp_path)
    text = gradients_page.page(problems, "python experiments/studies/gradients.py")
    assert "## toy (3 parameters, 10 s per seed, higher is better) — pilot" in text
    assert "| adam | gradient | 3 | 4 | 3.5 .. 4.5 | 10 |" in text
    assert "**adam** does not beat (at p < 0.05)" in text  # p = 0.05 exactly is not below 0.05
    json.dumps(gradients_page.summary(problems), allow_nan=False)


def test_the_page_shows_the_gains_chaotic_cases_and_loss_curve_a_problem_records(tmp_path):
    """Medians over seeds of the confirmed gains (an invalid seed's nulls left out), chaotic cases summed
    over seeds, and the loss at six epochs (median, min .. max over seeds), worked by hand."""
    toy = problem()
    toy["methods"]["adam"].update(gains=[{"01": 1.0, "11": 4.0}, {"01": 3.0, "11": 8.0}, {"01": None, "11": None}],
                                  chaotic=[0, 2, 1])
    toy.update(loss_per_epoch={"0": [6.0, 5.0, 4.0, 3.0, 2.0, 1.0], "1": [8.0, 7.0, 6.0, 5.0, 4.0, 3.0]},
               loss_of="adam")
    (tmp_path / "toy.json").write_text(json.dumps(toy))
    text = gradients_page.page(gradients_page.collect(tmp_path), "gradients.py")
    assert "| method | gain 01 | gain 11 | chaotic cases |" in text
    gains_table = text.split("chaotic cases |")[1].split("own loss")[0]
    assert "| adam | 2 | 6 | 3 of 6 |" in gains_table and "cmaes" not in gains_table  # cmaes recorded none
    assert "adam's own loss over its epochs (median over 2 seeds, min .. max)" in text
    assert "| epoch | 0 | 1 | 2 | 3 | 4 | 5 |" in text and "| loss | 7 (6 .. 8) | 6 (5 .. 7) |" in text
    bad = {**toy, "methods": {**toy["methods"], "adam": {**toy["methods"]["adam"], "chaotic": [0]}}}
    with pytest.raises(ValueError, match=r"methods\['adam'\].chaotic needs one entry per seed"):
        gradients_page.check(bad)


@pytest.mark.parametrize("change, message", [
    ({"better": "up"}, "better must be one of"),
    ({"methods": {"a": {"kind": "gradient", "confirmed": [1.0], "wall_s": []}}}, "one confirmed value"),
    ({"methods": {"a": {"kind": "oracle", "confirmed": [1.0], "wall_s": [1.0]}}}, "kind must be one of"),
])
def test_a_malformed_problem_file_is_refused_in_one_line(change, message):
    with pytest.raises(ValueError, match=message):
        gradients_page.check({**problem(), **change})


def test_the_committed_page_and_summary_are_those_of_the_committed_problem_files():
    """docs/gradients.md and docs/gradients/summary.json are what `gradients.py --page-only` writes from
    the problem files beside them: regenerated whenever a result lands."""
    folder = ROOT / "docs" / "gradients"
    text, summary = gradients_page.of_folder(folder)
    assert text == (ROOT / "docs" / "gradients.md").read_text(), f"run {gradients_page.COMMAND} --page-only"
    assert json.loads((folder / gradients_page.SUMMARY).read_text()) == json.loads(json.dumps(summary))
