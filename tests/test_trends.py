"""hoil.experiments.results.trends: whether a method's final score rises along an axis."""

from __future__ import annotations

import pytest

from hoil.errors import HoilError
from hoil.experiments.results.trends import axis_trends, trends_markdown, trends_section

REPS = 200


def _cells(by_budget: dict[float, dict[str, list[float]]], demos: int = 20) -> dict:
    return {("Hopper-v5", budget, demos): methods for budget, methods in by_budget.items()}


def test_a_rising_a_falling_and_a_flat_method_along_the_budget() -> None:
    cells = _cells({
        0.0: {"iwre": [0.1, 0.2, 0.3], "gail-rand": [0.5, 0.6, 0.7], "flat": [0.2, 0.2]},
        0.5: {"iwre": [0.4, 0.5, 0.6], "gail-rand": [0.1, 0.2, 0.3], "flat": [0.2, 0.2]},
    })  # fmt: skip
    rows = {r["method"]: r for r in axis_trends(cells, "budget", REPS)}
    assert rows["iwre"]["p_rises"] == 1.0 and rows["gail-rand"]["p_rises"] == 0.0
    assert rows["flat"]["p_rises"] == 0.5  # ties count a half
    assert (rows["iwre"]["low"], rows["iwre"]["high"]) == (0.0, 0.5)
    assert (rows["iwre"]["runs_low"], rows["iwre"]["runs_high"]) == (3, 3)
    assert rows["iwre"]["iqm_low"] == pytest.approx(0.2) and rows["iwre"]["demos"] == 20
    assert rows["iwre"]["p_ci_low"] <= rows["iwre"]["p_rises"] <= rows["iwre"]["p_ci_high"]


def test_three_values_give_both_neighbour_steps_and_the_whole_span() -> None:
    cells = _cells({0.0: {"iwre": [0.1, 0.3]}, 0.1: {"iwre": [0.2, 0.4]},
                    0.5: {"iwre": [0.0, 0.05]}})  # fmt: skip
    rows = axis_trends(cells, "budget", REPS)
    steps = [(r["low"], r["high"]) for r in rows]
    assert steps == [(0.0, 0.1), (0.1, 0.5), (0.0, 0.5)]
    by_step = {(r["low"], r["high"]): r["p_rises"] for r in rows}
    assert by_step[(0.0, 0.1)] == 0.75  # 3 of the 4 pairs rise
    assert by_step[(0.1, 0.5)] == 0.0 and by_step[(0.0, 0.5)] == 0.0
    table = trends_markdown(rows, ["iwre"])
    assert table.splitlines()[0] == "| method | 0 -> 0.1 | 0.1 -> 0.5 | 0 -> 0.5 |"
    assert "| iwre | 0.75 [" in table and "(2 and 2 runs)" in table


def test_a_method_at_one_value_has_no_trend_and_the_axis_can_be_demonstrations() -> None:
    cells = {("Hopper-v5", 0.25, 4): {"iwre": [0.1, 0.2], "gail": [0.3]},
             ("Hopper-v5", 0.25, 20): {"iwre": [0.3, 0.4]}}  # fmt: skip
    assert axis_trends(cells, "budget", REPS) == []
    rows = axis_trends(cells, "demos", REPS)
    assert [(r["method"], r["low"], r["high"], r["budget"]) for r in rows] == [
        ("iwre", 4, 20, 0.25)
    ]
    assert rows[0]["p_rises"] == 1.0
    section = trends_section(rows, "demos")
    assert section[0] == "## Along the demonstrations"
    assert "**Hopper-v5**, budget 0.25" in section
    assert trends_section([], "budget") == []


def test_the_same_scores_give_the_same_intervals() -> None:
    cells = _cells({0.0: {"iwre": [0.1, 0.5, 0.3]}, 0.5: {"iwre": [0.2, 0.4, 0.6]}})
    assert axis_trends(cells, "budget", REPS) == axis_trends(cells, "budget", REPS)


def test_an_unknown_axis_is_a_one_line_error() -> None:
    with pytest.raises(HoilError, match="unknown trend axis 'seed'"):
        axis_trends({}, "seed")
