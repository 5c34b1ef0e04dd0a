"""docs/gradients.md's summary: the verdict on a problem against hand-worked rank statistics."""

import json

import pytest

from jaxgran.search.runs import gradients_page


def problem(better="higher", grad=(3.0, 4.0, 5.0), box=(0.0, 1.0, 2.0)):
    return {"name": "toy", "parameters": 3, "budget_s": 10.0, "better": better,
            "methods": {"adam": {"kind": "gradient", "confirmed": list(grad), "wall_s": [10.0] * len(grad)},
                        "cmaes": {"kind": "black-box", "confirmed": list(box), "wall_s": [9.0] * len(box)}}}


def test_separated_seeds_give_the_exact_smallest_p():
    # every gradient seed above every black-box seed: U = 9 of 9, exact one-sided p = 1 / C(6, 3) = 0.05
    c = gradients_page.comparison(problem())
    assert c["best_gradient"] == "adam" and c["best_black_box"] == "cmaes"
    assert c["p_gradient_better"] == pytest.approx(1 / 20)
    assert c["methods"]["adam"]["median"] == 4.0 and c["methods"]["adam"]["quartiles"] == [3.5, 4.5]


def test_lower_is_better_flips_the_verdict():
    c = gradients_page.comparison(problem("lower"))
    assert c["p_gradient_better"] == pytest.approx(1.0)  # every gradient seed is worse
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


@pytest.mark.parametrize("change, message", [
    ({"better": "up"}, "better must be one of"),
    ({"methods": {"a": {"kind": "gradient", "confirmed": [1.0], "wall_s": []}}}, "one confirmed value"),
    ({"methods": {"a": {"kind": "oracle", "confirmed": [1.0], "wall_s": [1.0]}}}, "kind must be one of"),
])
def test_a_malformed_problem_file_is_refused_in_one_line(change, message):
    with pytest.raises(ValueError, match=message):
        gradients_page.check({**problem(), **change})
