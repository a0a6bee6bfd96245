"""The learned reward of a transition, from a discriminator's logit: two forms.

- ``absorbing-logit`` (the default; DAC, Kostrikov et al. 2019): the reward is
  the discriminator's logit ``log D - log(1 - D)``, clipped to ``[-clip, clip]``
  and divided by ``clip`` (so it lies in [-1, 1], the scale PPO's value function
  saw before), and an episode that *terminates* (a fall, not a time limit) moves
  into an absorbing state whose reward, the same map of the discriminator's
  learned absorbing logit, is paid for ever after: ``gamma / (1 - gamma)`` times
  it on the terminal transition, the discounted sum of the absorbing tail that
  PPO's value of 0 after a terminal step would otherwise cut off. An
  uninformative discriminator (``D = 0.5`` everywhere) pays 0 for every step and
  for the absorbing state, so the learned return of an episode does not grow with
  its length; surviving pays only what the discriminator says surviving is worth.
- ``paper``: ``-log(1 - D)`` scaled into [0, 1] by a fixed cap, and no absorbing
  state (method.md's default, the paper's setting). Every step pays something
  positive, so surviving longer always pays: on Hopper, standing still.

Both are fixed maps of each transition's logit, so a transition's reward does
not depend on the others in its rollout.

The absorbing state is one point, the same for both sides; a discriminator
trained by balanced cross-entropy converges there to ``D = f_pos / (f_pos +
f_neg)``, ``f`` each side's absorbing transitions per sample. :class:`AbsorbingState`
holds that optimum in closed form instead of a network input: no method's
network changes, and every method (the adversarial loop, TPIL, GAMA) shares it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from hoil.algorithms.options import check_option_ranges
from hoil.errors import OptionError

REWARD_FORMS = ("absorbing-logit", "paper")
PAPER_REWARD_CAP = float(-np.log(1e-2))
"""``-log(1 - D)`` is capped at this (D = 0.99) and divided by it: [0, 1]."""


@dataclass(frozen=True)
class RewardConfig:
    """The learned reward's settings, one group for every method that learns a reward
    (``--option reward.form=paper``)."""

    form: str = "absorbing-logit"
    """``absorbing-logit`` (DAC: the logit, absorbing states; survival earns nothing by
    itself) or ``paper`` (``-log(1 - D)`` in [0, 1], no absorbing state)."""
    clip: float = 10.0
    """``absorbing-logit``: the logit's clip (the reward is logit / clip, in [-1, 1])."""
    termination_memory: float = 0.0
    """``absorbing-logit``: how much of the earlier rollouts the learner's termination
    rate keeps, per rollout (terminations and samples are pooled with this decay; 0:
    the rollout's own, 0.9: about the last 10 rollouts'). Where a rollout holds a few
    terminations (Atari: 0-7 game overs in 2,048 samples) the rollout's own rate swings
    the absorbing logit's sign from one rollout to the next, and the terminal
    transition's reward, ``gamma / (1 - gamma)`` times it, outweighs all the others."""

    def __post_init__(self) -> None:
        check_option_ranges(self, positive=("clip",))
        if self.form not in REWARD_FORMS:
            raise OptionError(f"form must be one of {', '.join(REWARD_FORMS)}, got {self.form!r}")
        memory = self.termination_memory
        if not isinstance(memory, int | float) or isinstance(memory, bool) or not 0 <= memory < 1:
            raise OptionError(f"termination_memory must be a number in [0, 1), got {memory!r}")


def learned_reward(
    logits: torch.Tensor,
    terminated: torch.Tensor | None = None,
    absorbing_logit: torch.Tensor | float = 0.0,
    form: str = "absorbing-logit",
    gamma: float = 0.99,
    clip: float = 10.0,
) -> torch.Tensor:
    """Rewards ``(n,)`` of ``n`` transitions from their discriminator logits ``(n,)``.

    Args:
        logits: ``logit D(o, a)`` of each transition.
        terminated: ``(n,)`` bool, transitions that ended their episode by termination
            (``absorbing-logit`` adds the absorbing tail's value to them).
        absorbing_logit: the discriminator's logit of the absorbing state.
        form: one of :data:`REWARD_FORMS`.
        gamma: the learner's discount (the absorbing tail's value).
        clip: ``absorbing-logit``'s clip of the logit.
    """
    if form == "paper":
        d = torch.sigmoid(logits)
        return (-torch.log1p(-d.clamp(0.0, 1.0 - 1e-6))).clamp(max=PAPER_REWARD_CAP) / (
            PAPER_REWARD_CAP
        )
    if form != "absorbing-logit":
        raise ValueError(f"reward form must be one of {', '.join(REWARD_FORMS)}, got {form!r}")
    rewards = logits.clamp(-clip, clip) / clip
    if terminated is not None and bool(terminated.any()):
        tail = torch.as_tensor(absorbing_logit, dtype=rewards.dtype).clamp(-clip, clip) / clip
        rewards = rewards + terminated.to(rewards.dtype) * tail * gamma / (1.0 - gamma)
    return rewards


def terminal_weight(episode_starts: np.ndarray, terminated: np.ndarray | None,
                    weights: np.ndarray) -> float:  # fmt: skip
    """The weight of a data set's absorbing transitions: one per episode that ended by
    termination, weighing what its last transition weighs (``weights``: ``(n,)``)."""
    if terminated is None or not terminated.any():
        return 0.0
    last = np.asarray(episode_starts[1:]) - 1
    return float(np.asarray(weights, dtype=np.float64)[last[np.asarray(terminated)]].sum())


class AbsorbingState:
    """DAC's absorbing state for a discriminator: its logit from both sides' rates.

    Args:
        positive_terminal_weight: the positives' absorbing weight (:func:`terminal_weight`).
        positive_weight: the positives' total weight (their absorbing rate's denominator).
        smoothing: added to both rates (no side ever terminated: logit 0).
        memory: the decay per rollout with which the learner's terminations and samples
            are pooled (:attr:`RewardConfig.termination_memory`; 0: the last rollout's).
    """

    def __init__(
        self,
        positive_terminal_weight: float,
        positive_weight: float,
        smoothing: float = 1e-4,
        memory: float = 0.0,
    ) -> None:
        self.positive_rate = positive_terminal_weight / max(positive_weight, 1e-12)
        self.smoothing = smoothing
        self.memory = memory
        self.terminations = 0.0
        self.samples = 0.0

    def observe(self, terminated: np.ndarray | None) -> None:
        """The negatives' rate: the learner's terminations per sample, of the rollout
        ``terminated`` ``(n,)`` bool, pooled with the earlier ones' by :attr:`memory`."""
        if terminated is not None and len(terminated):
            self.terminations = self.memory * self.terminations + float(np.sum(terminated))
            self.samples = self.memory * self.samples + float(len(terminated))

    @property
    def negative_rate(self) -> float:
        return self.terminations / self.samples if self.samples else 0.0

    @property
    def logit(self) -> float:
        eps = self.smoothing
        return float(np.log((self.positive_rate + eps) / (self.negative_rate + eps)))

    def state_dict(self) -> dict[str, float]:
        return {"terminations": self.terminations, "samples": self.samples}

    def load_state_dict(self, state: dict[str, float]) -> None:
        if "samples" in state:
            self.terminations, self.samples = float(state["terminations"]), float(state["samples"])
        else:  # a checkpoint of before the pooling: the last rollout's rate alone
            self.terminations, self.samples = float(state["negative_rate"]), 1.0
