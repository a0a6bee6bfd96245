"""PPO-L: PPO with the env's true reward on the learner view (the paper's PPO-RAM).

No imitation at all: the RL ceiling under O_L, run through the same env stack
and PPO settings as the imitation methods so that their curves compare.
"""

from __future__ import annotations

import torch

from hoil.algorithms.core import Method
from hoil.algorithms.rollout import RolloutBatch


class PPOL(Method):
    """PPO on the learner view with the env's true reward (a reference, not imitation)."""

    name = "ppo-l"
    uses_true_reward = True

    def on_rollout(self, batch: RolloutBatch) -> torch.Tensor:  # never called
        raise AssertionError("PPO-L learns from the true reward; no rollout hook runs")
