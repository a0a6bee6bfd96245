"""Query strategies: the rule, the budget, the order, revealed samples skipped."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from hoil.algorithms.queries import STRATEGIES, Candidates, get_strategy
from hoil.errors import HoilError

G = torch.Generator().manual_seed(0)


def _candidates(revealed: list[int] | None = None) -> Candidates:
    d2 = np.array([0.9, 0.6, 0.4, 0.8, 0.55, 0.95])
    g2 = np.array([0.9, 0.9, 0.9, 0.4, 0.8, 0.6])
    mask = np.zeros(6, dtype=bool)
    mask[revealed or []] = True
    domain = np.array([0.9, 0.2, 0.7, 0.6, 0.5, 0.8])
    return Candidates(np.arange(100, 106), mask, d2, g2, domain)


def test_rejection_guided_takes_predicted_latent_demonstrations_best_first() -> None:
    rule = get_strategy("rejection-guided")
    # eligible: d2 > .5 and g2 > .5 -> 0 (.81), 1 (.54), 4 (.44), 5 (.57); 3 has g2 .4, 2 d2 .4
    assert rule(_candidates(), 10, G).tolist() == [0, 5, 1, 4]
    assert rule(_candidates(), 2.9, G).tolist() == [0, 5]  # within floor(budget)
    assert rule(_candidates(revealed=[0]), 2, G).tolist() == [5, 1]  # revealed skipped
    assert rule(_candidates(), 0, G).tolist() == []
    with pytest.raises(HoilError, match="need D_w2 and a rejection model"):
        rule(_candidates()._replace(g2=None), 1, G)


def test_rejection_guided_fill_spends_the_rest_of_the_budget_best_first() -> None:
    rule = get_strategy("rejection-guided-fill")
    # the paper's rule first: 0, 5, 1, 4; then the others by d2 * g2: 2 (.36), 3 (.32)
    assert rule(_candidates(), 10, G).tolist() == [0, 5, 1, 4, 2, 3]
    assert rule(_candidates(), 5, G).tolist() == [0, 5, 1, 4, 2]  # the budget binds
    assert rule(_candidates(), 2, G).tolist() == [0, 5]  # the paper's picks come first
    assert rule(_candidates(revealed=[0, 2]), 10, G).tolist() == [5, 1, 4, 3]
    with pytest.raises(HoilError, match="need D_w2 and a rejection model"):
        rule(_candidates()._replace(g2=None), 1, G)


def test_lowest_margin_prefers_the_uncertain() -> None:
    rule = get_strategy("lowest-margin")
    # |d2 - .5| = .05, .1, .1 (a tie: the earlier sample first)
    assert rule(_candidates(), 3, G).tolist() == [4, 1, 2]


def test_domain_confident_takes_recognised_samples_least_expert_like_first() -> None:
    rule = get_strategy("domain-confident")
    # eligible: domain > .5 -> 0 (d2 .9), 2 (.4), 3 (.8), 5 (.95); 4 sits at .5
    assert rule(_candidates(), 10, G).tolist() == [2, 3, 0, 5]
    assert rule(_candidates(revealed=[2]), 2, G).tolist() == [3, 0]
    with pytest.raises(HoilError, match="domain classifier"):
        rule(_candidates()._replace(domain=None), 1, G)


def test_every_strategy_respects_the_budget_and_the_revealed() -> None:
    for name, rule in STRATEGIES.items():
        for budget in (0, 1, 2.5, float("inf")):
            picks = rule(_candidates(revealed=[1]), budget, G)
            assert len(picks) <= (6 if np.isinf(budget) else int(budget)), name
            assert 1 not in picks.tolist() and len(set(picks.tolist())) == len(picks)
    assert get_strategy("none")(_candidates(), 5, G).tolist() == []
    with pytest.raises(HoilError, match="unknown query strategy 'best'"):
        get_strategy("best")


def test_every_takes_all_unrevealed_in_rollout_order_within_the_budget() -> None:
    rule = get_strategy("every")
    assert rule(_candidates(revealed=[1]), float("inf"), G).tolist() == [0, 2, 3, 4, 5]
    assert rule(_candidates(), 2.5, G).tolist() == [0, 1]
    assert rule(_candidates()._replace(d2=None), 3, G).tolist() == [0, 1, 2]  # needs no scores


@pytest.mark.parametrize(
    "name", ["rejection-guided", "rejection-guided-fill", "lowest-margin", "domain-confident"]
)
def test_a_scoring_strategy_without_d2_is_a_one_line_error(name: str) -> None:
    with pytest.raises(HoilError, match="D_w2"):
        get_strategy(name)(_candidates()._replace(d2=None), 1, G)
