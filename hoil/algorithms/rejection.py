"""Learning with rejection (Eq. 17-19): the selective loss and the three-way labels.

A rejection model ``g`` (g1 on O_E, g2 on O_L) outputs an acceptance probability.
It learns to reject the overlap region O of expert and pi_1 supports, where the
discriminator is unsure and importance weighting is the right tool, and to
accept H (expert-only support: latent demonstrations) and N (non-expert).

For a batch of m samples, with ``D = sigmoid(logit)`` and binary targets y::

    coverage  phi(g) = mean_i g(x_i)
    risk      r(D, g) = mean_i [ bce(D(x_i), y_i) * g(x_i) ] / phi(g)
    loss      L = r(D, g) + lambda * max(0, c - phi(g))**2        (c = 0.8, lambda = 1)

Our reading for samples whose three-way label is known (method.md): a label O
(0) adds a binary cross-entropy term pushing g towards 0, a label H (+1) or N
(-1) one pushing g towards 1. That term is added with weight ``label_weight``
(1 by default) and only over the samples that carry a known label.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import torch
from torch import nn

from hoil.algorithms.nets import ObsActDiscriminator, batched_logits
from hoil.algorithms.training import fit_minibatches

H, O, N = 1, 0, -1  # noqa: E741 - the paper's names for the three regions
"""Three-way labels: latent demonstration, overlap (rejected), non-expert."""


class RejectionLoss(NamedTuple):
    total: torch.Tensor
    risk: torch.Tensor
    coverage: torch.Tensor
    coverage_penalty: torch.Tensor
    label_term: torch.Tensor


def three_way_labels(d: torch.Tensor, g: torch.Tensor) -> torch.Tensor:
    """``y3 = sign(D - 0.5) * [g > 0.5]``: +1 H, 0 O, -1 N (int64, shape of ``d``).

    ``D = 0.5`` exactly has no side; it is labelled O like a rejected sample.
    """
    return (torch.sign(d - 0.5) * (g > 0.5)).long()


def selective_loss(
    d_logits: torch.Tensor,
    g: torch.Tensor,
    targets: torch.Tensor,
    known_labels: torch.Tensor | None = None,
    coverage_target: float = 0.8,
    penalty: float = 1.0,
    label_weight: float = 1.0,
) -> RejectionLoss:
    """Eq. 17-19 on a batch.

    Args:
        d_logits: ``(m,)`` the discriminator's logits.
        g: ``(m,)`` acceptance probabilities in [0, 1].
        targets: ``(m,)`` binary targets of D (1 = expert side).
        known_labels: ``(m,)`` three-way labels (+1/0/-1) where known, any other
            value (e.g. 2) where not; ``None``: none known.
        coverage_target: c.
        penalty: lambda.
        label_weight: weight of the known-label term on g.
    """
    bce = nn.functional.binary_cross_entropy_with_logits(
        d_logits, targets.float(), reduction="none"
    )
    coverage = g.mean()
    risk = (bce * g).mean() / coverage.clamp_min(1e-8)
    coverage_penalty = penalty * torch.clamp(coverage_target - coverage, min=0.0) ** 2
    label_term = torch.zeros((), dtype=g.dtype)
    if known_labels is not None:
        known = (known_labels == H) | (known_labels == O) | (known_labels == N)
        if known.any():
            accept = (known_labels[known] != O).to(g.dtype)  # H, N -> 1; O -> 0
            label_term = label_weight * nn.functional.binary_cross_entropy(
                g[known].clamp(1e-6, 1 - 1e-6), accept
            )
    total = risk + coverage_penalty + label_term
    return RejectionLoss(total, risk, coverage, coverage_penalty, label_term)


class RejectionModel:
    """A rejection model g (g1 on O_E, g2 on O_L): a network, its optimiser, and how it
    trains (Eq. 17 with coverage ``c`` and penalty ``lambda``, minibatches from the
    run's generator).

    ``accept`` is ``g(o, a)`` in [0, 1]; ``fit`` trains it against a fixed
    discriminator's logits.
    """

    def __init__(
        self,
        shape: tuple[int, ...],
        action_space: Any,
        hidden: tuple[int, ...],
        learning_rate: float,
        batch_size: int,
        coverage: float,
        penalty: float,
        generator: torch.Generator,
    ) -> None:
        self.net = ObsActDiscriminator(shape, action_space, hidden)
        self.optimizer = torch.optim.Adam(self.net.parameters(), lr=learning_rate)
        self.batch_size, self.coverage, self.penalty = batch_size, coverage, penalty
        self.generator = generator

    def accept(self, obs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """``(n,)`` acceptance probabilities of ``(obs (n, *O), actions (n, *A))``."""
        return torch.sigmoid(batched_logits(self.net, obs, actions))

    def fit(
        self,
        d_logits: torch.Tensor,
        obs: torch.Tensor,
        actions: torch.Tensor,
        targets: torch.Tensor,
        labels: torch.Tensor | None,
        steps: int,
    ) -> dict[str, float]:
        """``steps`` minibatches of Eq. 17 on ``(obs (n, *O), actions (n, *A))`` with D's
        ``targets (n,)`` and known three-way ``labels (n,)`` (or ``None``); ``d_logits
        (n,)``: the fixed discriminator on the same samples. Returns the last ``loss``
        and ``coverage`` (empty if no step)."""

        def loss_of(idx: torch.Tensor) -> RejectionLoss:
            accept = torch.sigmoid(self.net(obs[idx], actions[idx]))
            known = None if labels is None else labels[idx]
            return selective_loss(
                d_logits[idx], accept, targets[idx], known, self.coverage, self.penalty
            )

        self.net.train()
        loss = fit_minibatches(
            self.optimizer, loss_of, len(obs), self.batch_size, steps, self.generator
        )
        self.net.eval()
        if loss is None:
            return {}
        return {"loss": float(loss.total.detach()), "coverage": float(loss.coverage.detach())}

    def state_dict(self) -> dict[str, Any]:
        return {"net": self.net.state_dict(), "optimizer": self.optimizer.state_dict()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.net.load_state_dict(state["net"])
        self.optimizer.load_state_dict(state["optimizer"])


class Labeller:
    """D_w1 and g1 together: the three-way label (H/O/N) of expert-view samples.

    Used for pi_1's samples (g2's warm start), for the samples the oracle revealed
    (D_w2's positives, g2's buffer) and by the diagnostics. Without g1 every sample
    is accepted, so the labels are H (``D_w1 > 0.5``) or N.

    Args:
        d1: the expert-view discriminator
            (:class:`~hoil.algorithms.weighting.ExpertViewDiscriminator`).
        g1: its rejection model, or ``None``.
    """

    def __init__(self, d1: Any, g1: RejectionModel | None = None) -> None:
        self.d1, self.g1 = d1, g1

    def prepared(
        self, views: torch.Tensor, actions: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """``(labels (n,) int64, D_w1 (n,))`` of views already in D_w1's input scale."""
        d = torch.sigmoid(self.d1.logits(views, actions))
        g = torch.ones_like(d) if self.g1 is None else self.g1.accept(views, actions)
        return three_way_labels(d, g), d

    def __call__(self, views: Any, actions: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(labels (n,), D_w1 (n,))`` of raw expert views ``(n, *O_E)`` and actions."""
        return self.prepared(self.d1.prepare(views), actions)
