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

from hoil.errors import OptionError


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


def is_image(shape: Sequence[int]) -> bool:
    """Stacked frames ``(C, H, W)`` (Atari's O_E) rather than a flat vector."""
    return len(shape) == 3


class FrameEncoder(nn.Module):
    """A small CNN for ``(C, 84, 84)`` uint8 frames -> ``(B, features)``, sized for CPUs.

    Two strided convolutions (8 and 16 channels: half the DQN paper's first Atari
    network, as in CPU-sized GAIL ports to Atari) and one linear layer; frames are
    scaled to [0, 1]. The cost of a training step is dominated by the first
    convolution's weight gradient and the uint8 -> float conversion
    (``benchmarks/atari_pretrain.py`` measures it).
    """

    def __init__(self, shape: Sequence[int], features: int = 128) -> None:
        super().__init__()
        channels = shape[0]
        self.conv = nn.Sequential(
            nn.Conv2d(channels, 8, 8, stride=4),
            nn.ReLU(),
            nn.Conv2d(8, 16, 4, stride=2),
            nn.ReLU(),
            nn.Flatten(),
        )
        with torch.no_grad():
            n_flat = self.conv(torch.zeros(1, *shape)).shape[1]
        self.head = nn.Sequential(nn.Linear(n_flat, features), nn.ReLU())
        self.features = features

    def forward(self, frames: torch.Tensor) -> torch.Tensor:
        scaled = frames.to(torch.float32)
        # in place only on the fresh copy that .to() made of uint8 frames
        scaled = scaled.mul_(1.0 / 255.0) if scaled is not frames else scaled / 255.0
        return self.head(self.conv(scaled))


class ObsActDiscriminator(nn.Module):
    """``logit(o, a)`` for observations ``(B, *obs_shape)`` and actions ``(B, *A)``.

    Flat observations go straight into the MLP; frames go through a
    :class:`FrameEncoder` first. Discrete actions are one-hot encoded;
    continuous ones are clipped to the action space first, because PPO's raw
    Gaussian samples leave ``[low, high]`` while demonstrations never do, and a
    discriminator would tell them apart by that alone.
    """

    def __init__(
        self,
        obs_shape: Sequence[int] | int,
        action_space: spaces.Space,
        hidden: Sequence[int] = (100, 100),
    ) -> None:
        super().__init__()
        shape = (obs_shape,) if isinstance(obs_shape, int) else tuple(obs_shape)
        self.obs_shape = shape
        self.discrete = isinstance(action_space, spaces.Discrete)
        self.n_action = action_features(action_space)
        if not self.discrete:
            assert isinstance(action_space, spaces.Box)
            self.register_buffer("low", torch.as_tensor(action_space.low, dtype=torch.float32))
            self.register_buffer("high", torch.as_tensor(action_space.high, dtype=torch.float32))
        self.encoder: nn.Module = FrameEncoder(shape) if is_image(shape) else nn.Flatten()
        n_obs = self.encoder.features if is_image(shape) else int(torch.tensor(shape).prod())
        self.net = mlp([n_obs + self.n_action, *hidden, 1])

    STANDARDIZED_CLIP = 10.0
    """Standardised inputs are clipped to this many standard deviations (as
    VecNormalize clips the policy's)."""

    def add_input_standardization(self) -> None:
        """Make room for per-feature input statistics (flat observations only):
        :meth:`standardize` is the identity until :meth:`set_input_statistics`. They are
        buffers, so the net's ``state_dict`` (a checkpoint) keeps them."""
        if is_image(self.obs_shape):
            raise OptionError("standardize_inputs applies to flat views, not to frames")
        n = int(torch.tensor(self.obs_shape).prod())
        self.register_buffer("obs_mean", torch.zeros(n))
        self.register_buffer("obs_std", torch.ones(n))
        self.register_buffer("statistics_set", torch.zeros((), dtype=torch.bool))

    def set_input_statistics(self, obs: torch.Tensor) -> None:
        """Per-feature mean and standard deviation of ``obs`` ``(n, *obs_shape)``, from
        now on subtracted and divided by (``sqrt(var + 1e-8)``, as VecNormalize's)."""
        flat = obs.reshape(len(obs), -1).double()
        self.obs_mean.copy_(flat.mean(0).float())
        self.obs_std.copy_(torch.sqrt(flat.var(0, correction=0) + 1e-8).float())
        self.statistics_set.fill_(True)

    @property
    def standardizes(self) -> bool:
        """Whether inputs are standardised (statistics made room for, not yet set or set)."""
        return hasattr(self, "obs_mean")

    def standardize(self, obs: torch.Tensor) -> torch.Tensor:
        """``obs`` in the network's input space: ``clip((obs - mean) / std, +-10)`` per
        feature, flattened to ``(B, obs_dim)``, where statistics are set; else ``obs``."""
        if not self.standardizes or not bool(self.statistics_set):
            return obs
        z = (obs.reshape(len(obs), -1).float() - self.obs_mean) / self.obs_std
        return z.clamp(-self.STANDARDIZED_CLIP, self.STANDARDIZED_CLIP)

    def encode_actions(self, actions: torch.Tensor) -> torch.Tensor:
        if self.discrete:
            return nn.functional.one_hot(actions.reshape(-1).long(), self.n_action).float()
        flat = actions.reshape(len(actions), -1).float()
        return torch.maximum(torch.minimum(flat, self.high), self.low)

    def forward(self, obs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """Logits, shape ``(B,)``."""
        return self.forward_encoded(self.standardize(obs), self.encode_actions(actions))

    def forward_encoded(self, obs: torch.Tensor, encoded_actions: torch.Tensor) -> torch.Tensor:
        """Logits of observations in the input space (:meth:`standardize`d, where the
        net standardises) and already encoded actions (one-hot or clipped), shape
        ``(B,)``: the gradient penalty differentiates through both."""
        x = torch.cat([self.encoder(obs).float(), encoded_actions], dim=1)
        return self.net(x).squeeze(-1)


INFERENCE_ELEMENTS = 2**23
"""Input elements per chunk of :func:`batched_logits` (32 MB of float32): a few
hundred Atari frame stacks, or the largest chunk for flat views."""


@torch.no_grad()
def batched_logits(net: nn.Module, obs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
    """``net(obs, actions)`` in eval mode and without gradients, in chunks sized by
    the observation (so that 10,000 frame stacks never become one 1 GB float
    tensor); shape ``(n,)``."""
    net.eval()
    per_sample = max(1, int(torch.tensor(obs.shape[1:]).prod()))
    chunk = max(1, min(65_536, INFERENCE_ELEMENTS // per_sample))
    out = [net(obs[i : i + chunk], actions[i : i + chunk]) for i in range(0, len(obs), chunk)]
    return torch.cat(out) if out else torch.zeros(0)


def view_encoder(shape: Sequence[int], features: int, hidden: Sequence[int] = (100,)) -> nn.Module:
    """``(B, *shape) -> (B, features)``: a :class:`FrameEncoder` for frames, an MLP
    (tanh, ``hidden`` layers) for flat views. TPIL's per-view encoders into a
    shared feature space, and GAMA's map from O_L into the expert view's space."""
    shape = tuple(shape)
    if is_image(shape):
        return FrameEncoder(shape, features)
    return nn.Sequential(nn.Flatten(), mlp([int(torch.tensor(shape).prod()), *hidden, features]))


class _ReverseGradient(torch.autograd.Function):
    @staticmethod
    def forward(
        ctx: torch.autograd.function.FunctionCtx, x: torch.Tensor, weight: float
    ) -> torch.Tensor:  # type: ignore[override]
        ctx.weight = weight  # type: ignore[attr-defined]
        return x.view_as(x)

    @staticmethod
    def backward(
        ctx: torch.autograd.function.FunctionCtx, grad: torch.Tensor
    ) -> tuple[torch.Tensor, None]:  # type: ignore[override]
        return -ctx.weight * grad, None  # type: ignore[attr-defined]


def reverse_gradient(x: torch.Tensor, weight: float = 1.0) -> torch.Tensor:
    """Identity forward; the gradient multiplied by ``-weight`` backward (Ganin and
    Lempitsky's gradient-reversal layer: what lowers a domain classifier's loss
    raises it for the encoder behind it)."""
    return _ReverseGradient.apply(x, weight)
