"""D_w1 and g1 kept learning from the expert views the oracle revealed (an option).

The paper trains D_w1 once, on the demonstrations against pi_1's expert views
(Eq. 5), and labels every revealed learner sample with it. Its verdict on the
learner's samples is then extrapolation: on Swimmer it calls 98% of a no-op's
samples expert (``benchmarks/results/labeller-calibration-Swimmer-v5.md``), so
an H label does not mean expert-like. GAMA's expert-view discriminator, the only
imitation learner past pi_1 there, keeps the learner's own (mapped) samples among
its negatives all through training. ``AdversarialConfig.d1_online`` does the same
for D_w1 with the views the learner paid for: each time ``capacity`` new revealed
samples have arrived, D_w1 takes one update on the demonstrations against the
held revealed views and as many of its own negatives (pi_1's, and the reference
data's), half and half; g1 is refitted against the new D_w1 on the same data;
and every held revealed sample is labelled again, so that D_w2's queried
positives and g2's buffer follow the current D_w1.

alpha stays as it was computed at setup: it weighs pi_1's samples by
``rho_E / rho_pi1``, which the updated D_w1 no longer estimates. What the updated
D_w1 estimates instead, ``rho_E`` against the learner's revealed samples (and
pi_1's), is the importance weight of those samples themselves
(:meth:`OnlineExpertView.weighted`, ``AdversarialConfig.queried_weights =
"importance"``): every revealed sample then joins D_w2's positives with the weight
``exp(logit D_w1)``, normalised and clipped as alpha is, instead of the H samples
alone with weight 1.

Measured on Swimmer (``benchmarks/results/ablation-swimmer-1M-d1-online/``), the
updated D_w1 called 0-1.5% of the revealed views expert, so H emptied, and
neither option raised IWRE: both stay off by default.

Every view held here came through :meth:`hoil.oracle.QueryOracle.reveal`; the
learner's policy never reads them.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from hoil.algorithms.buffers import FifoBuffer
from hoil.algorithms.discriminator import Samples
from hoil.algorithms.rejection import Labeller, RejectionModel
from hoil.algorithms.weighting import (
    ExpertViewDiscriminator,
    fit_g1,
    importance_weights,
    joined,
    subset,
)


class OnlineExpertView:
    """The revealed samples and the updates of D_w1 and g1 they drive.

    Args:
        labeller: D_w1 and g1 (g1 may be ``None``); updated in place.
        capacity: revealed samples held (the latest), and how many new ones start
            an update (``AdversarialConfig.buffer_size``).
        g1_epochs: passes of g1 over its data per refit (``rejection_epochs``).
        generator: the run's generator (minibatches, the negatives' subsample).
    """

    def __init__(
        self, labeller: Labeller, capacity: int, g1_epochs: int, generator: torch.Generator
    ) -> None:
        self.labeller = labeller
        self.d1: ExpertViewDiscriminator = labeller.d1
        self.g1: RejectionModel | None = labeller.g1
        self.revealed = FifoBuffer(capacity, ("obs", "actions", "views"))
        self.new = 0
        self.updates = 0
        self.g1_epochs = g1_epochs
        self.generator = generator

    def add(self, raw_obs: np.ndarray, actions: np.ndarray, views: np.ndarray) -> bool:
        """Hold ``k`` revealed samples: raw learner views ``(k, *O_L)``, actions
        ``(k, *A)``, expert views ``(k, *O_E)``. Returns whether an update is due
        (``capacity`` new samples since the last one)."""
        self.revealed.add(obs=raw_obs, actions=actions, views=views)
        self.new += len(views)
        return self.new >= self.revealed.capacity

    def update(self) -> dict[str, float]:
        """One D_w1 update and one g1 refit on the held revealed views; returns their
        ``d1_online/`` and ``g1_online/`` numbers."""
        held = self.revealed.arrays()
        views = self.d1.prepare(held["views"])
        own = self.d1.negatives()
        pick = torch.randperm(len(own), generator=self.generator)[: len(views)]
        revealed = Samples(views.to(own.obs.dtype), torch.as_tensor(held["actions"]),
                           torch.ones(len(views)))  # fmt: skip
        negatives = joined(revealed, subset(own, pick))
        stats = {f"d1_online/{k}": v for k, v in self.d1.trainer.fit(
            self.d1.demonstrations, negatives).items()}  # fmt: skip
        stats["d1_online/revealed_above_half"] = float(
            (torch.sigmoid(self.d1.logits(revealed.obs, revealed.actions)) > 0.5).float().mean()
        )
        if self.g1 is not None:
            steps = self.g1_epochs * -(-(len(self.d1.demonstrations) + len(negatives))
                                       // self.g1.batch_size)  # fmt: skip
            fitted = fit_g1(self.g1, self.d1, negatives, steps)
            stats.update({f"g1_online/{k}": v for k, v in fitted.items()})
        self.new = 0
        self.updates += 1
        stats["d1_online/updates"] = float(self.updates)
        return stats

    def relabelled(self) -> dict[str, np.ndarray]:
        """Every held sample, oldest first, labelled by the current D_w1 and g1:
        raw ``obs``, ``actions``, three-way ``labels`` and ``targets`` (D_w1 > 0.5)."""
        held = self.revealed.arrays()
        labels, d1 = self.labeller(held["views"], torch.as_tensor(held["actions"]))
        return {
            "obs": held["obs"],
            "actions": held["actions"],
            "labels": labels.numpy(),
            "targets": (d1.numpy() > 0.5).astype(np.float32),
        }

    def weighted(self, clip: float, rule: str) -> tuple[dict[str, np.ndarray], torch.Tensor, float]:
        """Every held sample (raw ``obs``, ``actions``, oldest first) with its importance
        weight ``(n,)``: ``exp(logit D_w1)`` of its expert view, normalised to mean 1
        and clipped by ``rule`` at ``clip`` (as alpha,
        :func:`~hoil.algorithms.weighting.importance_weights`), and the weights'
        effective sample size as a fraction of ``n``."""
        held = self.revealed.arrays()
        actions = torch.as_tensor(held["actions"])
        logits = self.d1.logits(self.d1.prepare(held["views"]), actions)
        weights, ess = importance_weights(logits, clip, rule)
        return {"obs": held["obs"], "actions": held["actions"]}, weights, ess

    def state_dict(self) -> dict[str, Any]:
        """What changed since setup: D_w1 and g1 with their optimisers, the held samples."""
        state: dict[str, Any] = {
            "d1": self.d1.trainer.net.state_dict(),
            "d1_optimizer": self.d1.trainer.optimizer.state_dict(),
            "revealed": self.revealed.state(),
            "new": self.new,
            "updates": self.updates,
        }
        if self.g1 is not None:
            state["g1"] = self.g1.state_dict()
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.d1.trainer.net.load_state_dict(state["d1"])
        self.d1.trainer.optimizer.load_state_dict(state["d1_optimizer"])
        self.revealed.load(state["revealed"])
        self.new, self.updates = state["new"], state["updates"]
        if self.g1 is not None:
            self.g1.load_state_dict(state["g1"])
