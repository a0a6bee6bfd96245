"""How an imitation method plugs into SB3's PPO without forking it.

Two small pieces, composed around an unmodified ``stable_baselines3.PPO``:

- :class:`HiddenRewardVecEnv` sits on the learner's env and hands PPO a reward of
  0 for every step (the true reward only goes to the logs, through the Monitor
  inside the sub-envs). It also remembers the oracle keys of the observations
  the actions were taken on, which the learner's env has already replaced by
  the time PPO stores a transition.
- :class:`RelabelingRolloutBuffer` is PPO's rollout buffer with one extra step:
  when a rollout is complete, and before GAE, it passes the whole rollout to
  the method's ``on_rollout`` hook, which may update discriminators and query
  the oracle, and returns the learned reward of every transition in one batch.

Why zero rewards and addition rather than overwriting: SB3 bootstraps truncated
episodes by adding ``gamma * V(terminal)`` to that step's reward in the buffer.
With an env reward of 0 the buffer holds exactly the bootstrap terms, and the
learned rewards are added to them.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvStepReturn


class RolloutBatch(NamedTuple):
    """One rollout of the learner, flat over ``n = n_steps * n_envs`` transitions.

    Attributes:
        obs: ``(n, *O_L shape)`` float32, normalised as the policy saw them.
        actions: ``(n, *A)`` as the env received them: clipped into the action
            space for Box spaces (PPO's Gaussian samples are not, and the expert's
            recorded actions are, so unclipped ones would tell the discriminator
            who is who by their range alone); ``(n,)`` float for Discrete ones.
        keys: ``(n,)`` int64 oracle keys of the observations (the only way to
            ask for their expert view).
        step_major_index: ``(n_steps, n_envs)`` positions in the flat arrays, for
            hooks that need the time order.
        terminated: ``(n,)`` bool, transitions that ended their episode by the env's
            termination (a fall), not by a time limit (absorbing states, see
            :mod:`hoil.algorithms.rewards`).
        raw_obs: ``(n, *O_L shape)`` float64, the observations before normalisation
            (``obs`` were normalised with the statistics of their own step; a method
            that compares them with its data normalises both alike: :func:`current_obs`).
    """

    obs: torch.Tensor
    actions: torch.Tensor
    keys: np.ndarray
    step_major_index: np.ndarray
    terminated: np.ndarray | None = None
    raw_obs: np.ndarray | None = None


def current_obs(batch: RolloutBatch, normalize: Callable[[np.ndarray], np.ndarray]) -> torch.Tensor:
    """``(n, *O_L)`` float32: the rollout's observations normalised with the policy's
    *current* statistics, as the method's data (pi_1's, the queried samples) are;
    ``batch.obs`` where the raw ones were not recorded."""
    if batch.raw_obs is None:
        return batch.obs
    return torch.as_tensor(np.asarray(normalize(batch.raw_obs)), dtype=torch.float32)


RolloutHook = Callable[[RolloutBatch], torch.Tensor]
"""``batch -> rewards (n,)`` float32: the learned reward of each transition."""


class HiddenRewardVecEnv(VecEnvWrapper):
    """Rewards of 0 to PPO; the keys and the raw (unnormalised: this wrapper sits
    under VecNormalize) observations that actions were taken on, and which sub-envs'
    last step ended by termination (not by a time limit)."""

    def __init__(self, venv: VecEnv) -> None:
        super().__init__(venv)
        self.acted_keys = np.full(self.num_envs, -1, dtype=np.int64)
        self.terminated = np.zeros(self.num_envs, dtype=bool)
        self.acted_raw_obs: np.ndarray | None = None
        self._raw_obs: np.ndarray | None = None

    def reset(self) -> Any:
        obs = self.venv.reset()
        self.acted_keys = self.venv.obs_keys.copy()  # type: ignore[attr-defined]
        self._raw_obs = np.array(obs, dtype=np.float64)
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self.acted_keys = self.venv.obs_keys.copy()  # type: ignore[attr-defined]
        self.acted_raw_obs = self._raw_obs
        self.venv.step_async(actions)

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, dones, infos = self.venv.step_wait()
        self._raw_obs = np.array(obs, dtype=np.float64)  # the next action's (after a reset)
        truncated = np.array([bool(info.get("TimeLimit.truncated", False)) for info in infos])
        self.terminated = np.asarray(dones, dtype=bool) & ~truncated
        return obs, np.zeros_like(rewards), dones, infos


class RelabelingRolloutBuffer(RolloutBuffer):
    """PPO's rollout buffer, with the method's hook run on each complete rollout.

    Extra constructor arguments (through PPO's ``rollout_buffer_kwargs``):
        hook: the method's :data:`RolloutHook`.
        keys_source: the :class:`HiddenRewardVecEnv` to read the keys from.
    """

    def __init__(
        self, *args: Any, hook: RolloutHook, keys_source: HiddenRewardVecEnv, **kwargs: Any
    ) -> None:
        self.hook = hook
        self.keys_source = keys_source
        super().__init__(*args, **kwargs)

    def reset(self) -> None:
        super().reset()
        self.keys = np.full((self.buffer_size, self.n_envs), -1, dtype=np.int64)
        self.terminated = np.zeros((self.buffer_size, self.n_envs), dtype=bool)
        self.raw_obs = np.zeros((self.buffer_size, self.n_envs, *self.obs_shape))
        self._raw_recorded = True

    def add(self, *args: Any, **kwargs: Any) -> None:
        # PPO adds a transition after its env step: the step's keys, raw obs and ending
        self.keys[self.pos] = self.keys_source.acted_keys
        self.terminated[self.pos] = self.keys_source.terminated
        raw = getattr(self.keys_source, "acted_raw_obs", None)
        if raw is None:
            self._raw_recorded = False
        else:
            self.raw_obs[self.pos] = raw.reshape(self.n_envs, *self.obs_shape)
        super().add(*args, **kwargs)

    def compute_returns_and_advantage(self, last_values: torch.Tensor, dones: np.ndarray) -> None:
        n = self.buffer_size * self.n_envs
        # (n, *action shape): (n,) for Discrete, like the datasets' actions
        actions = self.actions.reshape(n, *self.action_space.shape)
        if isinstance(self.action_space, spaces.Box):
            actions = np.clip(actions, self.action_space.low, self.action_space.high)
        batch = RolloutBatch(
            obs=torch.as_tensor(self.observations.reshape(n, *self.obs_shape), dtype=torch.float32),
            actions=torch.as_tensor(actions),
            keys=self.keys.reshape(n),
            step_major_index=np.arange(n).reshape(self.buffer_size, self.n_envs),
            terminated=self.terminated.reshape(n),
            raw_obs=self.raw_obs.reshape(n, *self.obs_shape) if self._raw_recorded else None,
        )
        rewards = self.hook(batch)
        self.rewards += rewards.detach().cpu().numpy().reshape(self.buffer_size, self.n_envs)
        super().compute_returns_and_advantage(last_values, dones)
