"""Training a discriminator by weighted binary cross-entropy (the paper's Eq. 5 and Eq. 9).

Positives (label 1, the expert side) carry weights (1 for GAIL, alpha for IW);
negatives (label 0) weigh 1. Every minibatch holds as many positives as
negatives, drawn uniformly, so that the two sides count alike whatever their
sizes; the weights enter the loss, normalised to mean 1 within each minibatch's
positives.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import torch
from torch import nn

from hoil.algorithms.nets import ObsActDiscriminator, batched_logits
from hoil.algorithms.options import check_option_ranges
from hoil.algorithms.training import descend
from hoil.errors import OptionError


class Samples(NamedTuple):
    """A set of (observation, action) samples with per-sample weights.

    ``obs``: ``(n, obs_dim)`` float; ``actions``: ``(n, *A)``; ``weights``: ``(n,)``.
    """

    obs: torch.Tensor
    actions: torch.Tensor
    weights: torch.Tensor

    def __len__(self) -> int:
        return len(self.obs)


@dataclass(frozen=True)
class DiscriminatorConfig:
    """Settings of a discriminator (defaults: the paper's appendix)."""

    hidden: tuple[int, ...] = (100, 100)
    learning_rate: float = 3e-4
    batch_size: int = 256
    """Samples per side in a minibatch."""
    epochs: int = 5
    """Passes over the negatives per update (one pass over a rollout is too few:
    GAIL on the point-target test task stalls with 1 and learns with 10)."""
    steps_per_update: int | None = None
    """Minibatches per update instead of ``epochs`` passes (OpenAI baselines' GAIL,
    the paper's reference, takes one step per 3 policy iterations); ``None``:
    ``epochs`` passes over the negatives."""
    learning_rate_decay: float = 1.0
    """The learning rate is multiplied by this after every update (1: constant; the
    paper decays it, by a schedule it does not give)."""
    gradient_penalty: float = 0.0
    """Weight of a gradient penalty on the logit, ``E[(||grad l(x)|| - 1)^2]`` at
    points between a positive and a negative (WGAN-GP, as DAC uses; 0: none). A
    smoother discriminator stays nearer 0.5 away from both sides' data."""
    input_noise: float = 0.0
    """Standard deviation of Gaussian noise added to both sides' observations in
    every training minibatch (instance noise, Sonderby et al. 2017): in units of
    the network's input, so of their std for the normalised MuJoCo views and for
    ``standardize_inputs``, of bytes / 255 for RAM without it, of raw pixel values
    (0-255) for frames. Two sides that a network could tell apart perfectly (RAM
    bytes that only one side ever sets) then overlap, and D keeps a signal instead
    of saturating at 0 and 1. 0: none."""
    standardize_inputs: bool = False
    """Standardise each observation feature by the mean and standard deviation of
    the first update's positives (for D_w2: pi_1's samples, in its warm start), then
    clip to +-10, so that the gradient penalty and the input noise act in units of
    pi_1's spread. The MuJoCo learner views already come so (VecNormalize seeded
    from pi_1); RAM comes as bytes / 255, where a penalty of 10 holds D_w2's logit
    gap between pi_1 and a random policy to 0.76 (3.93 standardised:
    ``benchmarks/results/ram-discriminator-ChopperCommand-v5.md``). Flat views only."""

    def __post_init__(self) -> None:
        check_option_ranges(
            self,
            counts=("batch_size", "epochs"),
            positive=("learning_rate",),
            fractions=("learning_rate_decay",),
            non_negative=("gradient_penalty", "input_noise"),
            layers=("hidden",),
        )
        steps = self.steps_per_update
        if steps is not None and (
            isinstance(steps, bool) or not isinstance(steps, int) or steps < 1
        ):
            raise OptionError(f"steps_per_update must be an integer >= 1 or none, got {steps!r}")


class DiscriminatorTrainer:
    """A discriminator, its optimiser, and batched prediction."""

    def __init__(
        self, net: ObsActDiscriminator, config: DiscriminatorConfig, generator: torch.Generator
    ) -> None:
        self.net = net
        self.config = config
        if config.standardize_inputs:
            net.add_input_standardization()  # before the optimiser: buffers, not parameters
        self.optimizer = torch.optim.Adam(net.parameters(), lr=config.learning_rate)
        self.generator = generator

    def logits(self, obs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """The logits of ``D(o, a)``, shape ``(n,)``, in a few large batches."""
        return batched_logits(self.net, obs, actions)

    def prob(self, obs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """``D(o, a)``, shape ``(n,)``, in a few large batches."""
        return torch.sigmoid(self.logits(obs, actions))

    def _negative_batches(self, n: int, steps: int | None) -> list[torch.Tensor]:
        """``epochs`` shuffled passes over ``n`` negatives, or ``steps`` minibatches."""
        size = self.config.batch_size
        batches: list[torch.Tensor] = []
        while True:
            order = torch.randperm(n, generator=self.generator)
            for start in range(0, n, size):
                batches.append(order[start : start + size])
                if steps is not None and len(batches) == steps:
                    return batches
            if steps is None and len(batches) >= self.config.epochs * -(-n // size):
                return batches

    def _noisy(self, obs: torch.Tensor) -> torch.Tensor:
        """``obs`` with the config's instance noise (as it is without any)."""
        if self.config.input_noise == 0:
            return obs
        noise = torch.randn(obs.shape, generator=self.generator)
        return obs.float() + self.config.input_noise * noise

    def _penalty(
        self, obs_a: torch.Tensor, act_a: torch.Tensor, obs_b: torch.Tensor, act_b: torch.Tensor
    ) -> torch.Tensor:
        """``E[(||grad_x l(x)|| - 1)^2]`` at random points between paired samples, in
        the network's input space (standardised observations, where it standardises,
        and encoded actions)."""
        n = min(len(obs_a), len(obs_b))
        mix = torch.rand((n, 1), generator=self.generator)
        mix_obs = mix.reshape(n, *([1] * (obs_a.dim() - 1)))
        obs = (mix_obs * obs_a[:n].float() + (1 - mix_obs) * obs_b[:n].float()).requires_grad_(True)
        acts_a, acts_b = self.net.encode_actions(act_a[:n]), self.net.encode_actions(act_b[:n])
        acts = (mix * acts_a + (1 - mix) * acts_b).requires_grad_(True)
        logits = self.net.forward_encoded(obs, acts)
        grads = torch.autograd.grad(logits.sum(), (obs, acts), create_graph=True)
        norm = torch.cat([g.reshape(n, -1) for g in grads], 1).norm(dim=1)
        return ((norm - 1) ** 2).mean()

    def fit(
        self, positives: Samples, negatives: Samples, steps: int | None = None
    ) -> dict[str, float]:
        """One update: ``epochs`` passes over the negatives, or exactly ``steps``
        minibatches (pretraining, whose cost must not grow with the data; the
        config's ``steps_per_update`` where ``steps`` is not given);
        returns the mean loss and both sides' accuracies."""
        self.net.train()
        losses = []
        steps = self.config.steps_per_update if steps is None else steps
        net = self.net
        if net.standardizes and not bool(net.statistics_set):
            net.set_input_statistics(positives.obs)
        for neg in self._negative_batches(len(negatives), steps):
            pos = torch.randint(len(positives), (len(neg),), generator=self.generator)
            obs_pos = self._noisy(net.standardize(positives.obs[pos]))
            obs_neg = self._noisy(net.standardize(negatives.obs[neg]))
            logits_pos = net.forward_encoded(obs_pos, net.encode_actions(positives.actions[pos]))
            logits_neg = net.forward_encoded(obs_neg, net.encode_actions(negatives.actions[neg]))
            w_pos = positives.weights[pos] / positives.weights[pos].mean().clamp_min(1e-8)
            loss = (
                nn.functional.binary_cross_entropy_with_logits(
                    logits_pos, torch.ones_like(logits_pos), weight=w_pos
                )
                + nn.functional.binary_cross_entropy_with_logits(
                    logits_neg, torch.zeros_like(logits_neg), weight=negatives.weights[neg]
                )
            ) / 2
            losses.append(loss.detach())  # the cross-entropy alone, penalty or not
            if self.config.gradient_penalty > 0:
                loss = loss + self.config.gradient_penalty * self._penalty(
                    obs_pos, positives.actions[pos], obs_neg, negatives.actions[neg]
                )
            descend(self.optimizer, loss)
        if self.config.learning_rate_decay < 1.0:
            for group in self.optimizer.param_groups:
                group["lr"] *= self.config.learning_rate_decay
        acc_pos = (self.prob(positives.obs, positives.actions) > 0.5).float().mean()
        acc_neg = (self.prob(negatives.obs, negatives.actions) <= 0.5).float().mean()
        return {
            "loss": float(torch.stack(losses).mean()),
            "accuracy_expert_side": float(acc_pos),
            "accuracy_learner_side": float(acc_neg),
        }
