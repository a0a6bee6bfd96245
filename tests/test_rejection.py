"""Learning with rejection: the loss against hand-computed values, and the labels."""

from __future__ import annotations

import math

import pytest
import torch

from hoil.algorithms.rejection import H, N, O, selective_loss, three_way_labels


def test_three_way_labels() -> None:
    d = torch.tensor([0.9, 0.9, 0.2, 0.2, 0.5])
    g = torch.tensor([0.7, 0.3, 0.6, 0.1, 0.9])
    assert three_way_labels(d, g).tolist() == [H, O, N, O, O]


def test_selective_loss_hand_computed_with_coverage_penalty() -> None:
    # D = 0.5 for both: bce = ln 2 each; g = [1, 0]: coverage 0.5
    loss = selective_loss(torch.zeros(2), torch.tensor([1.0, 0.0]), torch.tensor([1, 0]))
    assert loss.coverage.item() == pytest.approx(0.5)
    assert loss.risk.item() == pytest.approx(math.log(2))  # (ln2 * 1 + ln2 * 0) / 2 / 0.5
    assert loss.coverage_penalty.item() == pytest.approx(0.09)  # (0.8 - 0.5) ** 2
    assert loss.total.item() == pytest.approx(math.log(2) + 0.09)


def test_selective_loss_hand_computed_with_a_known_overlap_label() -> None:
    logits = torch.tensor([math.log(3), -math.log(3)])  # D = 0.75, 0.25; both targets 1
    g = torch.tensor([0.9, 0.9])  # coverage 0.9 >= 0.8: no penalty
    loss = selective_loss(logits, g, torch.tensor([1, 1]), known_labels=torch.tensor([O, 2]))
    risk = (-math.log(0.75) - math.log(0.25)) / 2
    assert loss.risk.item() == pytest.approx(risk, rel=1e-6)
    assert loss.coverage_penalty.item() == 0
    assert loss.label_term.item() == pytest.approx(-math.log(0.1), rel=1e-5)  # g -> 0 for O
    assert loss.total.item() == pytest.approx(risk - math.log(0.1), rel=1e-5)
    # H and N push g towards 1: with g = 0.9 the term is -ln 0.9
    both = selective_loss(logits, g, torch.tensor([1, 1]), known_labels=torch.tensor([H, N]))
    assert both.label_term.item() == pytest.approx(-math.log(0.9), rel=1e-5)


def test_gradients_reject_where_the_discriminator_errs() -> None:
    """Minimising the risk lowers g where the loss is high (that is what rejection is)."""
    g_logit = torch.zeros(2, requires_grad=True)
    logits = torch.tensor([3.0, -3.0])  # confident: right on sample 0, wrong on sample 1
    loss = selective_loss(logits, torch.sigmoid(g_logit), torch.tensor([1, 1]), penalty=0.0)
    loss.total.backward()
    assert g_logit.grad[1] > 0 > g_logit.grad[0]  # descent: reject 1, accept 0
