"""The expert-view discriminator D_w1 and the importance weights alpha it gives (Eq. 5, Eq. 8).

D_w1 on (o_E, a) tells the expert demonstrations (label 1) from pi_1's evolving
data under O_E (label 0). At its optimum ``D_w1 = rho_E / (rho_E + rho_pi1)``, so
the importance weight of a pi_1 sample is

    alpha(x) = rho_E / rho_pi1 = D_w1 / (1 - D_w1) = exp(logit_w1(x_E)).

The weights are normalised to mean 1 over the pi_1 data, clipped at
``clip`` (default 10: a few samples must not carry the whole update) and
normalised again; their effective sample size ``(sum w)^2 / sum w^2`` is
reported as a fraction of the samples.

D_w1 also labels the learner samples revealed by the oracle (GAIL-Rand, IW-Rand,
IWRE); :class:`ExpertViewDiscriminator` keeps the normalisation of O_E it was
trained with so that revealed views are scored the same way.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch
from gymnasium import spaces

from hoil.algorithms.discriminator import DiscriminatorConfig, DiscriminatorTrainer, Samples
from hoil.algorithms.nets import ObsActDiscriminator, batched_logits, is_image
from hoil.algorithms.options import check_option_ranges
from hoil.data.containers import Demonstrations, EvolvingData
from hoil.errors import OptionError


@dataclass(frozen=True)
class WeightingConfig:
    discriminator: DiscriminatorConfig = field(default_factory=DiscriminatorConfig)
    pretrain_steps: int = 2_000
    """Minibatches of D_w1's pretraining (a fixed count: its cost does not grow
    with the data; 2,000 x 256 is ~25 passes over 20 MuJoCo trajectories)."""
    image_pretrain_steps: int = 500
    """The same for pixel expert views (Atari): a CNN step costs ~100 MLP steps on a
    CPU, and 500 x 256 is still ~8 passes over 20 Qbert trajectories
    (``benchmarks/atari_pretrain.py`` measures the time)."""
    clip: float = 10.0

    def __post_init__(self) -> None:
        check_option_ranges(self, counts=("pretrain_steps", "image_pretrain_steps"))
        if not (isinstance(self.clip, int | float) and self.clip > 0):  # inf: no clipping
            raise OptionError(f"clip must be a number > 0, got {self.clip!r}")


class ExpertViewScaler:
    """Raw expert views -> network input: flat views standardised with the pooled
    statistics of the demonstrations and pi_1's expert views; frames kept uint8
    (the CNN scales them). Revealed views go through the same map."""

    def __init__(self, demonstrations: Demonstrations, evolving: EvolvingData) -> None:
        self.image = is_image(demonstrations.observations.shape[1:])
        if not self.image:
            pooled = np.concatenate([demonstrations.observations, evolving.expert_observations])
            self.mean = torch.as_tensor(pooled.mean(0), dtype=torch.float32)
            self.std = torch.as_tensor(pooled.std(0) + 1e-8, dtype=torch.float32)

    def __call__(self, views: np.ndarray) -> torch.Tensor:
        """``(n, *O_E)`` raw -> ``(n, *O_E)`` tensor."""
        if self.image:
            return torch.as_tensor(views)
        return (torch.as_tensor(views, dtype=torch.float32) - self.mean) / self.std


class ExpertViewDiscriminator:
    """D_w1 with the O_E normalisation it was trained with."""

    def __init__(
        self,
        demonstrations: Demonstrations,
        evolving: EvolvingData,
        action_space: spaces.Space,
        config: DiscriminatorConfig,
        generator: torch.Generator,
    ) -> None:
        shape = demonstrations.observations.shape[1:]
        self.scaler = ExpertViewScaler(demonstrations, evolving)
        self.image = self.scaler.image
        net = ObsActDiscriminator(shape, action_space, config.hidden)
        self.trainer = DiscriminatorTrainer(net, config, generator)
        self.demonstrations = Samples(
            self.prepare(demonstrations.observations),
            torch.as_tensor(demonstrations.actions),
            torch.ones(len(demonstrations)),
        )
        self.pi1 = Samples(
            self.prepare(evolving.expert_observations),
            torch.as_tensor(evolving.actions),
            torch.ones(len(evolving)),
        )

    def prepare(self, views: np.ndarray) -> torch.Tensor:
        """Raw O_E views -> the network's input (see :class:`ExpertViewScaler`)."""
        return self.scaler(views)

    def pretrain(self, steps: int) -> dict[str, float]:
        """Eq. 5: expert demonstrations (1) against pi_1 under O_E (0)."""
        return self.trainer.fit(self.demonstrations, self.pi1, steps=steps)

    def logits(self, views: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        return batched_logits(self.trainer.net, views, actions)

    def prob(self, views: np.ndarray, actions: np.ndarray | torch.Tensor) -> torch.Tensor:
        """``D_w1`` of raw views ``(n, *O_E)`` and actions."""
        return torch.sigmoid(self.logits(self.prepare(views), torch.as_tensor(actions)))


def importance_weights(logits: torch.Tensor, clip: float) -> tuple[torch.Tensor, float]:
    """alpha = exp(logit) normalised to mean 1, clipped at ``clip``, renormalised.

    Returns ``(weights (n,), effective sample size / n)``.
    """
    log_w = logits - logits.max()  # exp without overflow; the scale cancels below
    w = torch.exp(log_w)
    w = w / w.mean()
    w = torch.clamp(w, max=clip)
    w = w / w.mean()
    ess = float(w.sum() ** 2 / (w**2).sum()) / len(w)
    return w, ess


def pretrained_d1(
    demonstrations: Demonstrations,
    evolving: EvolvingData,
    action_space: spaces.Space,
    config: WeightingConfig,
    generator: torch.Generator,
) -> tuple[ExpertViewDiscriminator, dict[str, float]]:
    """D_w1 pretrained by Eq. 5 (``pretrain_steps``, or ``image_pretrain_steps`` on
    pixels), with its last ``d1/`` losses and accuracies."""
    d1 = ExpertViewDiscriminator(demonstrations, evolving, action_space, config.discriminator,
                                 generator)  # fmt: skip
    steps = config.image_pretrain_steps if d1.image else config.pretrain_steps
    return d1, {f"d1/{k}": v for k, v in d1.pretrain(steps).items()}


def pi1_alpha(d1: ExpertViewDiscriminator, clip: float) -> tuple[torch.Tensor, dict[str, float]]:
    """alpha ``(n,)`` of pi_1's samples from D_w1 on their expert views, and its
    ``alpha/`` numbers (effective sample size, largest weight)."""
    weights, ess = importance_weights(d1.logits(d1.pi1.obs, d1.pi1.actions), clip)
    return weights, {"alpha/effective_sample_size": ess, "alpha/max": float(weights.max())}
