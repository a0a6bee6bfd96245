"""Networks of the discriminators: an MLP on (observation, action) that outputs one logit.

Sign convention (method.md): ``D(x) = sigmoid(logit(x))`` is the probability that
``x`` comes from the EXPERT side, for every discriminator in hoil.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import torch
from gymnasium import spaces
from torch import nn


def mlp(sizes: Sequence[int], activation: type[nn.Module] = nn.Tanh) -> nn.Sequential:
    """Linear layers ``sizes[0] -> ... -> sizes[-1]`` with ``activation`` between them."""
    layers: list[nn.Module] = []
    for i, (n_in, n_out) in enumerate(itertools.pairwise(sizes)):
        layers.append(nn.Linear(n_in, n_out))
        if i < len(sizes) - 2:
            layers.append(activation())
    return nn.Sequential(*layers)


def action_features(action_space: spaces.Space) -> int:
    """Width of the action input: the action's size, or the number of discrete actions."""
    if isinstance(action_space, spaces.Discrete):
        return int(action_space.n)
    assert isinstance(action_space, spaces.Box), action_space
    return int(torch.tensor(action_space.shape).prod())


class ObsActDiscriminator(nn.Module):
    """``logit(o, a)`` for flat observations ``(B, obs_dim)`` and actions ``(B, *A)``.

    Discrete actions are one-hot encoded; continuous ones are clipped to the
    action space first, because PPO's raw Gaussian samples leave ``[low, high]``
    while demonstrations never do, and a discriminator would tell them apart by
    that alone.
    """

    def __init__(
        self, obs_dim: int, action_space: spaces.Space, hidden: Sequence[int] = (100, 100)
    ) -> None:
        super().__init__()
        self.discrete = isinstance(action_space, spaces.Discrete)
        self.n_action = action_features(action_space)
        if not self.discrete:
            assert isinstance(action_space, spaces.Box)
            self.register_buffer("low", torch.as_tensor(action_space.low, dtype=torch.float32))
            self.register_buffer("high", torch.as_tensor(action_space.high, dtype=torch.float32))
        self.net = mlp([obs_dim + self.n_action, *hidden, 1])

    def encode_actions(self, actions: torch.Tensor) -> torch.Tensor:
        if self.discrete:
            return nn.functional.one_hot(actions.reshape(-1).long(), self.n_action).float()
        flat = actions.reshape(len(actions), -1).float()
        return torch.maximum(torch.minimum(flat, self.high), self.low)

    def forward(self, obs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """Logits, shape ``(B,)``."""
        x = torch.cat([obs.reshape(len(obs), -1).float(), self.encode_actions(actions)], dim=1)
        return self.net(x).squeeze(-1)
