"""TPIL in the HOIL setting (Stadie, Abbeel and Sutskever 2017, third-person imitation).

Networks (one Adam over all of them, lr 1e-3 as in the original code):

- one encoder per view into a shared feature space of ``features`` dims,
  ``E_E: O_E -> R^F`` and ``E_L: O_L -> R^F`` (the views differ in size and kind;
  a CNN for Atari frames);
- the expert-vs-learner head ``D(f, a)``, whose output on ``(E_L(o_L), a)`` gives
  pi_2 its reward;
- the domain classifier ``C(f)`` (is ``f`` from the learner's view?), behind a
  gradient-reversal layer of weight ``domain_weight`` (0.2, the original's), so
  that the encoders learn features ``C`` cannot tell apart.

The loss of one minibatch:

- head: the expert demonstrations through ``E_E`` are positives; the learner's
  samples through ``E_L`` and pi_1's expert views through ``E_E`` are negatives.
  pi_1 under O_E plays the original's "failure data in the expert's domain":
  without it "expert" and "expert view" would be the same label.
- domain: ``C`` on ``E_E`` features (demonstrations, pi_1) against ``E_L`` features
  (the learner, pi_1 under O_L), gradient reversed into the encoders.
- alignment, ``alignment_weight * ||E_E(o_E) - E_L(o_L)||^2`` on paired samples:
  our reading of TPIL for HOIL, where the views of a state come in pairs (pi_1's
  evolving data; in training, also the queried pairs). It is what "the queried
  pairs update the encoders" means here.

Pretraining runs these losses on the evolving data, with pi_1's learner views
standing in for the learner's samples. Queries (see :mod:`hoil.algorithms.paired`):
a learner sample is a candidate when ``C`` is not confused about it
(``C(E_L(o_L)) > 0.5``); the least expert-like go first.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch
from torch import nn

from hoil.algorithms.core import LearnerContext
from hoil.algorithms.nets import (
    ObsActDiscriminator,
    batched_logits,
    mlp,
    reverse_gradient,
    view_encoder,
)
from hoil.algorithms.options import check_option_ranges
from hoil.algorithms.paired import PairedViewConfig, PairedViewMethod
from hoil.algorithms.training import descend

bce = nn.functional.binary_cross_entropy_with_logits


@dataclass(frozen=True)
class TPILConfig(PairedViewConfig):
    features: int = 64
    """Width of the shared feature space."""
    encoder_hidden: tuple[int, ...] = (100,)
    """Hidden layers of the flat-view encoders (frames: :class:`FrameEncoder`)."""
    head_hidden: tuple[int, ...] = (100,)
    domain_hidden: tuple[int, ...] = (100,)
    domain_weight: float = 0.2
    """Weight of the reversed domain gradient in the encoders."""
    alignment_weight: float = 1.0

    def __post_init__(self) -> None:
        super().__post_init__()
        check_option_ranges(
            self,
            counts=("features",),
            non_negative=("domain_weight", "alignment_weight"),
            layers=("encoder_hidden", "head_hidden", "domain_hidden"),
        )


class TPILNets(nn.Module):
    """The encoders, the head and the domain classifier."""

    def __init__(self, expert_shape: tuple[int, ...], learner_dim: int, action_space: Any,
                 config: TPILConfig) -> None:  # fmt: skip
        super().__init__()
        f = config.features
        self.expert_encoder = view_encoder(expert_shape, f, config.encoder_hidden)
        self.learner_encoder = view_encoder((learner_dim,), f, config.encoder_hidden)
        self.head = ObsActDiscriminator(f, action_space, config.head_hidden)
        self.domain = mlp([f, *config.domain_hidden, 1])

    def forward(self, obs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """Learner samples -> ``(B, 2)``: the head's logit and the domain logit."""
        features = self.learner_encoder(obs)
        return torch.stack([self.head(features, actions), self.domain(features).squeeze(-1)], 1)


class TPIL(PairedViewMethod):
    """Domain-confusion encoders with an expert-vs-learner head."""

    name = "tpil"
    config_class = TPILConfig
    config: TPILConfig

    def __init__(self, config: TPILConfig | None = None) -> None:
        super().__init__(config or TPILConfig())

    def build(self, context: LearnerContext) -> None:
        shape = tuple(context.demonstrations.observations.shape[1:])
        self.nets = TPILNets(shape, context.learner_obs_dim, context.action_space, self.config)
        self.optimizer = torch.optim.Adam(self.nets.parameters(), lr=self.config.learning_rate)

    def train_step(self, learner_obs: torch.Tensor, learner_actions: torch.Tensor) -> dict:
        nets, c = self.nets, self.config
        nets.train()
        demo = self.randint(len(self.demo_views))
        pi1 = self.randint(len(self.pi1_views))
        own = self.randint(len(learner_obs))
        f_demo = nets.expert_encoder(self.demo_views[demo])
        f_pi1_expert = nets.expert_encoder(self.pi1_views[pi1])
        f_own = nets.learner_encoder(learner_obs[own])
        positives = nets.head(f_demo, self.demo_actions[demo])
        negatives = torch.cat([nets.head(f_own, learner_actions[own]),
                               nets.head(f_pi1_expert, self.pi1_actions[pi1])])  # fmt: skip
        head_loss = (bce(positives, torch.ones_like(positives))
                     + bce(negatives, torch.zeros_like(negatives))) / 2  # fmt: skip

        views, paired_obs = self.paired_batch()
        f_pair_expert = nets.expert_encoder(views)
        f_pair_learner = nets.learner_encoder(paired_obs)
        expert_side = torch.cat([f_demo, f_pi1_expert, f_pair_expert])
        learner_side = torch.cat([f_own, f_pair_learner])
        domain_logits = nets.domain(
            reverse_gradient(torch.cat([expert_side, learner_side]), c.domain_weight)
        ).squeeze(-1)
        domain_labels = torch.cat([torch.zeros(len(expert_side)), torch.ones(len(learner_side))])
        domain_loss = bce(domain_logits, domain_labels)
        alignment = (f_pair_expert - f_pair_learner).pow(2).sum(1).mean()

        loss = head_loss + domain_loss + c.alignment_weight * alignment
        descend(self.optimizer, loss)
        nets.eval()
        domain_accuracy = ((domain_logits > 0).float() == domain_labels).float().mean()
        return {
            "disc/loss": float(head_loss.detach()),
            "domain/loss": float(domain_loss.detach()),
            "domain/accuracy": float(domain_accuracy),
            "align/loss": float(alignment.detach()),
        }

    def scores(self, obs: torch.Tensor, actions: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        out = batched_logits(self.nets, obs, actions)
        return out[:, 0], torch.sigmoid(out[:, 1])

    def nets_state(self) -> dict[str, Any]:
        return {"nets": self.nets.state_dict(), "optimizer": self.optimizer.state_dict()}

    def load_nets_state(self, state: dict[str, Any]) -> None:
        self.nets.load_state_dict(state["nets"])
        self.optimizer.load_state_dict(state["optimizer"])
