"""IW: GAIL whose pi_1 positives are importance-weighted by alpha from D_w1 (Eq. 8-9).

Pretraining fits D_w1 on (o_E, a), expert demonstrations against pi_1's expert
views; each pi_1 sample's weight as a D_w2 positive is then
``alpha = exp(logit_w1)``, normalised, clipped and renormalised
(:mod:`hoil.algorithms.weighting`). The learner-view discriminator thus sees
pi_1's data reweighted towards the expert's distribution, without ever seeing
an expert view itself.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import torch

from hoil.algorithms.core import LearnerContext
from hoil.algorithms.gail import GAIL, GAILConfig
from hoil.algorithms.weighting import ExpertViewDiscriminator, WeightingConfig, importance_weights


@dataclass(frozen=True)
class IWConfig(GAILConfig):
    weighting: WeightingConfig = field(default_factory=WeightingConfig)


class IW(GAIL):
    """D_w2 with alpha-weighted pi_1 positives."""

    name = "iw"
    config_class = IWConfig
    config: IWConfig
    uses_alpha = True
    """GAIL-Rand turns this off: its pi_1 positives weigh 1."""

    def __init__(self, config: IWConfig | None = None) -> None:
        super().__init__(config or IWConfig())

    def pretrain(self, context: LearnerContext) -> None:
        self.d1 = ExpertViewDiscriminator(
            context.demonstrations,
            context.evolving,
            context.action_space,
            self.config.weighting.discriminator,
            context.generator,
        )
        weighting = self.config.weighting
        steps = weighting.image_pretrain_steps if self.d1.image else weighting.pretrain_steps
        stats = self.d1.pretrain(steps)
        self._metrics.update({f"d1/{k}": v for k, v in stats.items()})

    def positive_weights(self, context: LearnerContext) -> torch.Tensor:
        if not self.uses_alpha:
            return super().positive_weights(context)
        logits = self.d1.logits(self.d1.pi1.obs, self.d1.pi1.actions)
        weights, ess = importance_weights(logits, self.config.weighting.clip)
        self._metrics["alpha/effective_sample_size"] = ess
        self._metrics["alpha/max"] = float(weights.max())
        return weights
