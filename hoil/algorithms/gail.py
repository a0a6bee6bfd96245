"""GAIL in the HOIL setting (supplement Table 2).

The learner-view discriminator D_w2 on (o_L, a) tells pi_1's learner-view
evolving data (positives, weight 1) from the learner's own samples (negatives);
the learner's reward is ``-log(1 - D_w2)`` scaled into [0, 1]. The expert
demonstrations, being in O_E only, cannot reach D_w2: GAIL here imitates pi_1,
which is why it is the floor the heterogeneous methods must beat.

Every ``update_every``-th rollout (the paper's learner : discriminator = 3 : 1)
D_w2 is updated on that rollout before it is rewarded.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from hoil.algorithms.core import LearnerContext, Method, learned_reward
from hoil.algorithms.discriminator import DiscriminatorConfig, DiscriminatorTrainer, Samples
from hoil.algorithms.nets import ObsActDiscriminator
from hoil.algorithms.options import check_option_ranges
from hoil.algorithms.rollout import RolloutBatch
from hoil.errors import HoilError


@dataclass(frozen=True)
class GAILConfig:
    discriminator: DiscriminatorConfig = field(default_factory=DiscriminatorConfig)
    update_every: int = 3
    """Rollouts per D_w2 update (3 = the paper's 3 : 1)."""

    def __post_init__(self) -> None:
        check_option_ranges(self, counts=("update_every",))


class GAIL(Method):
    """D_w2 with pi_1's O_L data as positives."""

    name = "gail"
    config_class = GAILConfig

    def __init__(self, config: GAILConfig | None = None) -> None:
        self.config = config or GAILConfig()
        self.rollouts = 0
        self._metrics: dict[str, float] = {}

    def pretrain(self, context: LearnerContext) -> None:
        """Before training: nothing for GAIL (IW and the -Rand variants train D_w1)."""

    def positive_source(self, context: LearnerContext) -> tuple[np.ndarray, np.ndarray]:
        """D_w2's positives, raw ``(o_L, a)``: pi_1's evolving data (homogeneous GAIL:
        the demonstrations themselves)."""
        return context.evolving.learner_observations, context.evolving.actions

    def positive_weights(self, context: LearnerContext) -> torch.Tensor:
        """Weights of pi_1's samples as D_w2's positives: 1 each (IW: alpha)."""
        return torch.ones(len(context.evolving))

    def extra_positives(self) -> Samples | None:
        """Further positives of D_w2 (the -Rand variants: queried samples labelled expert)."""
        return None

    def before_update(self, batch: RolloutBatch) -> None:
        """Each rollout, before D_w2's update (the -Rand variants query here)."""

    def setup(self, context: LearnerContext) -> None:
        super().setup(context)
        self.pretrain(context)
        net = ObsActDiscriminator(
            context.learner_obs_dim, context.action_space, self.config.discriminator.hidden
        )
        self.d2 = DiscriminatorTrainer(net, self.config.discriminator, context.generator)
        self._pi1_obs_raw, actions = self.positive_source(context)
        self._pi1_actions = torch.as_tensor(actions)
        self._pi1_weights = self.positive_weights(context)

    def positives(self) -> Samples:
        """pi_1's learner-view samples (and any extra ones), normalised with the
        policy's current statistics."""
        obs = self.context.normalize_learner_obs(self._pi1_obs_raw)
        own = Samples(torch.as_tensor(obs, dtype=torch.float32), self._pi1_actions,
                      self._pi1_weights)  # fmt: skip
        extra = self.extra_positives()
        if extra is None or len(extra) == 0:
            return own
        return Samples(*(torch.cat([a, b.to(a.dtype)]) for a, b in zip(own, extra, strict=True)))

    def update_discriminator(self, batch: RolloutBatch) -> None:
        negatives = Samples(batch.obs, batch.actions, torch.ones(len(batch.obs)))
        stats = self.d2.fit(self.positives(), negatives)
        self._metrics.update({f"disc/{k}": v for k, v in stats.items()})

    def on_rollout(self, batch: RolloutBatch) -> torch.Tensor:
        self.before_update(batch)
        if self.rollouts % self.config.update_every == 0:
            self.update_discriminator(batch)
        self.rollouts += 1
        d = self.d2.prob(batch.obs, batch.actions)
        self._metrics["disc/d_learner_mean"] = float(d.mean())
        return learned_reward(d)

    def metrics(self) -> dict[str, float]:
        return dict(self._metrics)

    def state_dict(self) -> dict[str, Any]:
        return {
            "rollouts": self.rollouts,
            "metrics": dict(self._metrics),
            "d2": self.d2.net.state_dict(),
            "d2_optimizer": self.d2.optimizer.state_dict(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.rollouts = state["rollouts"]
        self._metrics = dict(state["metrics"])
        self.d2.net.load_state_dict(state["d2"])
        self.d2.optimizer.load_state_dict(state["d2_optimizer"])


class HomogeneousGAIL(GAIL):
    """Ordinary GAIL, for a homogeneous split (``Hopper.full``: both views are the full
    observation): D_w2's positives are the expert demonstrations themselves. A sanity
    check of the core against the literature, not a HOIL method."""

    name = "gail-homogeneous"

    def positive_source(self, context: LearnerContext) -> tuple[np.ndarray, np.ndarray]:
        split = context.split
        if getattr(split, "expert_indices", None) != getattr(split, "learner_indices", ()):
            raise HoilError(
                f"gail-homogeneous needs a homogeneous split (e.g. {split.family}.full), "
                f"not {split.name}"
            )
        return context.demonstrations.observations, context.demonstrations.actions

    def positive_weights(self, context: LearnerContext) -> torch.Tensor:
        return torch.ones(len(context.demonstrations))
