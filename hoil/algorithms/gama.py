"""GAMA adapted to HOIL (Kim et al. 2020, domain adaptive imitation learning).

GAMA learns a map between domains and reuses the expert-domain machinery
through it. Here:

- ``phi`` is the expert view's representation: the standardised observation
  itself for flat views (so the map's output *is* an O_E vector), or the
  features of a CNN for Atari frames (mapping 128 RAM bytes to 4 x 84 x 84
  pixels is beyond a CPU budget; the map targets the frame features instead).
- ``D_w1(phi, a)``: the expert-view discriminator, trained as GAIL in the
  expert view: expert demonstrations (positives) against pi_1's expert views
  and the learner's *mapped* samples (negatives).
- the map ``M: O_L -> phi-space``, fitted (i) to paired samples,
  ``||M(o_L) - phi(o_E)||^2`` on pi_1's evolving pairs and the queried pairs, and
  (ii) adversarially, weight ``adversarial_weight``, so that mapped learner
  observations look like the demonstrations' observations to a map
  discriminator ``A`` (demonstration features real, mapped samples fake).
- pi_2's reward: ``-log(1 - D_w1(M(o_L), a))`` scaled into [0, 1].
- queries (TPIL's rule): a sample is a candidate while ``A`` is not confused
  about it (it finds the mapped sample fake with probability > 0.5); the
  least expert-like by ``D_w1(M(o_L), a)`` go first; the revealed pairs refine
  the map.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch
from torch import nn

from hoil.algorithms.core import LearnerContext
from hoil.algorithms.nets import (
    FrameEncoder,
    ObsActDiscriminator,
    batched_logits,
    is_image,
    mlp,
    view_encoder,
)
from hoil.algorithms.options import check_option_ranges
from hoil.algorithms.paired import PairedViewConfig, PairedViewMethod
from hoil.algorithms.training import descend

bce = nn.functional.binary_cross_entropy_with_logits


@dataclass(frozen=True)
class GAMAConfig(PairedViewConfig):
    map_hidden: tuple[int, ...] = (100, 100)
    discriminator_hidden: tuple[int, ...] = (100, 100)
    """D_w1's and A's hidden layers."""
    image_features: int = 128
    """Width of phi for frames."""
    adversarial_weight: float = 0.1
    """Weight of the map's adversarial loss beside its paired loss (1)."""
    learning_rate: float = 3e-4

    def __post_init__(self) -> None:
        super().__post_init__()
        check_option_ranges(
            self,
            counts=("image_features",),
            non_negative=("adversarial_weight",),
            layers=("map_hidden", "discriminator_hidden"),
        )


class GAMANets(nn.Module):
    """phi, D_w1 on (phi, a), the map M and the map discriminator A."""

    def __init__(self, expert_shape: tuple[int, ...], learner_dim: int, action_space: Any,
                 config: GAMAConfig) -> None:  # fmt: skip
        super().__init__()
        if is_image(expert_shape):
            self.phi: nn.Module = FrameEncoder(expert_shape, config.image_features)
            width = config.image_features
        else:
            self.phi = nn.Flatten()
            width = int(torch.tensor(expert_shape).prod())
        self.d1 = ObsActDiscriminator(width, action_space, config.discriminator_hidden)
        self.map = view_encoder((learner_dim,), width, config.map_hidden)
        self.map_critic = mlp([width, *config.discriminator_hidden, 1])

    def forward(self, obs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """Learner samples -> ``(B, 2)``: D_w1's logit and A's logit on ``M(o_L)``."""
        mapped = self.map(obs)
        return torch.stack([self.d1(mapped, actions), self.map_critic(mapped).squeeze(-1)], 1)


class GAMA(PairedViewMethod):
    """A learned O_L -> O_E map and the expert-view discriminator through it."""

    name = "gama"
    config_class = GAMAConfig
    config: GAMAConfig

    def __init__(self, config: GAMAConfig | None = None) -> None:
        super().__init__(config or GAMAConfig())

    def build(self, context: LearnerContext) -> None:
        shape = tuple(context.demonstrations.observations.shape[1:])
        self.nets = GAMANets(shape, context.learner_obs_dim, context.action_space, self.config)
        lr = self.config.learning_rate
        n = self.nets
        self.d1_optimizer = torch.optim.Adam([*n.phi.parameters(), *n.d1.parameters()], lr=lr)
        self.map_optimizer = torch.optim.Adam(n.map.parameters(), lr=lr)
        self.critic_optimizer = torch.optim.Adam(n.map_critic.parameters(), lr=lr)

    def train_step(self, learner_obs: torch.Tensor, learner_actions: torch.Tensor) -> dict:
        nets = self.nets
        nets.train()
        demo = self.randint(len(self.demo_views))
        pi1 = self.randint(len(self.pi1_views))
        own = self.randint(len(learner_obs))

        # D_w1 (and phi): GAIL in the expert view, the learner seen through the map
        mapped = nets.map(learner_obs[own]).detach()
        phi_demo = nets.phi(self.demo_views[demo])
        positives = nets.d1(phi_demo, self.demo_actions[demo])
        phi_pi1 = nets.phi(self.pi1_views[pi1])
        negatives = torch.cat([nets.d1(mapped, learner_actions[own]),
                               nets.d1(phi_pi1, self.pi1_actions[pi1])])  # fmt: skip
        d1_loss = (bce(positives, torch.ones_like(positives))
                   + bce(negatives, torch.zeros_like(negatives))) / 2  # fmt: skip
        descend(self.d1_optimizer, d1_loss)

        # A: the demonstrations' features are real, mapped learner samples fake
        real = nets.map_critic(phi_demo.detach()).squeeze(-1)
        fake = nets.map_critic(mapped).squeeze(-1)
        critic_loss = (bce(real, torch.ones_like(real)) + bce(fake, torch.zeros_like(fake))) / 2
        descend(self.critic_optimizer, critic_loss)

        # M: paired regression plus fooling A
        views, paired_obs = self.paired_batch()
        with torch.no_grad():
            target = nets.phi(views)
        paired = (nets.map(paired_obs) - target).pow(2).sum(1).mean()
        fooled = nets.map_critic(nets.map(learner_obs[own])).squeeze(-1)
        adversarial = bce(fooled, torch.ones_like(fooled))
        map_loss = paired + self.config.adversarial_weight * adversarial
        descend(self.map_optimizer, map_loss)
        nets.eval()
        return {
            "disc/loss": float(d1_loss.detach()),
            "map/paired_loss": float(paired.detach()),
            "map/adversarial_loss": float(adversarial.detach()),
            "map/critic_loss": float(critic_loss.detach()),
        }

    def scores(self, obs: torch.Tensor, actions: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        out = batched_logits(self.nets, obs, actions)
        return out[:, 0], 1.0 - torch.sigmoid(out[:, 1])  # domain: P(A finds it mapped)

    def nets_state(self) -> dict[str, Any]:
        return {
            "nets": self.nets.state_dict(),
            "d1_optimizer": self.d1_optimizer.state_dict(),
            "map_optimizer": self.map_optimizer.state_dict(),
            "critic_optimizer": self.critic_optimizer.state_dict(),
        }

    def load_nets_state(self, state: dict[str, Any]) -> None:
        self.nets.load_state_dict(state["nets"])
        for name in ("d1_optimizer", "map_optimizer", "critic_optimizer"):
            getattr(self, name).load_state_dict(state[name])
