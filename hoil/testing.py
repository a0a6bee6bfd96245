"""Envs for testing that the expert view never leaks to the learner.

They live in the package (not in ``tests/``) so that ``SubprocVecEnv`` workers
can import them: ``gymnasium.make("hoil.testing:hoil-testing/SentinelHopper-v5")``
imports this module in the worker, which registers the ids.

- ``hoil-testing/SentinelHopper-v5``: Hopper-v5 whose expert-view indices (of the
  Hopper-v5 split) always hold :data:`SENTINEL`, and which also reports the
  expert view in its info dict, as a careless env might. A learner-side object
  that contains :data:`SENTINEL` is a leak.
- ``hoil-testing/Counter-v0``: a cheap env whose observation encodes the step:
  ``obs = [t, 1000 + t, 2000 + t, 3000 + t]``; episodes last ``length`` steps.

:func:`random_zoo_policy` makes an untrained zoo policy for any split in
milliseconds, so that data tests need neither training nor the shipped zoo.
"""

from __future__ import annotations

import csv
import tempfile
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from hoil.splits import IndexSplit, load_split

SENTINEL = -987654.25  # exactly representable in float32 and float64


class SentinelExpertView(gym.Wrapper):
    """Overwrite the expert indices with :data:`SENTINEL`, in the obs and in the info."""

    def __init__(self, env: gym.Env, expert_indices: tuple[int, ...]) -> None:
        super().__init__(env)
        self._expert = np.asarray(expert_indices, dtype=np.intp)
        space = env.observation_space
        low, high = space.low.copy(), space.high.copy()  # type: ignore[union-attr]
        low[self._expert] = high[self._expert] = SENTINEL
        self.observation_space = spaces.Box(low, high, dtype=space.dtype)  # type: ignore[arg-type]

    def _mark(self, obs: np.ndarray, info: dict[str, Any]) -> tuple[np.ndarray, dict[str, Any]]:
        obs = obs.copy()
        obs[self._expert] = SENTINEL
        info = {**info, "expert_view": obs[self._expert].copy(), "nested": {"x": SENTINEL}}
        return obs, info

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        return self._mark(*self.env.reset(**kwargs))

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        obs, info = self._mark(obs, info)
        return obs, reward, terminated, truncated, info


def make_sentinel_hopper() -> gym.Env:
    split = load_split("Hopper-v5")
    assert isinstance(split, IndexSplit)
    return SentinelExpertView(gym.make("Hopper-v5", max_episode_steps=50), split.expert_indices)


def sentinel_hopper_split() -> IndexSplit:
    """The Hopper-v5 split, pointed at the sentinel env."""
    split = load_split("Hopper-v5")
    assert isinstance(split, IndexSplit)
    return IndexSplit(
        "SentinelHopper-v5",
        "hoil.testing:hoil-testing/SentinelHopper-v5",
        split.observation_size,
        split.expert_indices,
        split.learner_indices,
    )


class CounterEnv(gym.Env):
    """``obs_t = [t, 1000 + t, 2000 + t, 3000 + t]`` (float64); reward ``t``; ends at ``length``."""

    def __init__(self, length: int = 7) -> None:
        self.length = length
        self.observation_space = spaces.Box(-np.inf, np.inf, (4,), dtype=np.float64)
        self.action_space = spaces.Discrete(2)
        self._t = 0

    def _obs(self) -> np.ndarray:
        return self._t + np.array([0.0, 1000.0, 2000.0, 3000.0])

    def reset(self, *, seed: int | None = None, options: Any = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self._t = 0
        return self._obs(), {}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        self._t += 1
        return self._obs(), float(self._t), self._t >= self.length, False, {}


def counter_split() -> IndexSplit:
    """Expert view = indices 0, 2 (``[t, 2000 + t]``); learner view = 1, 3."""
    return IndexSplit("Counter-v0", "hoil.testing:hoil-testing/Counter-v0", 4, (0, 2), (1, 3))


class PointTargetEnv(gym.Env):
    """A one-dimensional reaching task small enough to learn in CI.

    ``obs = [x, target]``, both uniform in [-1, 1] at reset; the action moves
    ``x`` by ``0.1 * a``, ``a`` in [-1, 1]; the reward is ``-|x - target|``; an
    episode lasts 30 steps. :func:`point_target_expert` solves it.
    """

    length = 30

    def __init__(self) -> None:
        self.observation_space = spaces.Box(-2.0, 2.0, (2,), dtype=np.float64)
        self.action_space = spaces.Box(-1.0, 1.0, (1,), dtype=np.float32)
        self._state = np.zeros(2)
        self._t = 0

    def reset(self, *, seed: int | None = None, options: Any = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self._state = self.np_random.uniform(-1, 1, 2)
        self._t = 0
        return self._state.copy(), {}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        a = float(np.clip(np.asarray(action).reshape(-1)[0], -1, 1))
        self._state[0] = np.clip(self._state[0] + 0.1 * a, -2, 2)
        self._t += 1
        reward = -abs(self._state[0] - self._state[1])
        return self._state.copy(), reward, False, self._t >= self.length, {}


def point_target_split() -> IndexSplit:
    """The homogeneous split of PointTarget: both views are ``[x, target]``."""
    return IndexSplit(
        "PointTarget.full-v0", "hoil.testing:hoil-testing/PointTarget-v0", 2, (0, 1), (0, 1)
    )


def point_target_expert(obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """``a = clip(10 (target - x))``: reaches the target and stays (``(n, 2) -> (n, 1)``)."""
    return np.clip(10 * (obs[:, 1:2] - obs[:, 0:1]), -1, 1).astype(np.float32)


def random_zoo_policy(
    split_name: str, acts_on: str, seed: int = 0, hidden: int = 16, deterministic: bool = True
) -> Any:
    """An untrained :class:`~hoil.zoo.policy.ZooPolicy` (random weights) for ``split_name``."""
    from hoil.zoo.acting import make_acting_env
    from hoil.zoo.policy import PolicyHeader, ZooPolicy

    split = load_split(split_name)
    env = make_acting_env(split, acts_on)
    obs_shape, action_space = env.observation_space.shape, env.action_space
    env.close()
    rng = np.random.default_rng(seed)
    discrete = isinstance(action_space, spaces.Discrete)
    n_out = int(action_space.n) if discrete else int(np.prod(action_space.shape))
    n_in = int(np.prod(obs_shape))
    arrays = {
        "obs_mean": np.zeros(obs_shape),
        "obs_var": np.ones(obs_shape) * (255.0**2 if split.kind == "atari" else 1.0),
        "hidden_0_w": rng.normal(0, 1 / np.sqrt(n_in), (hidden, n_in)).astype(np.float32),
        "hidden_0_b": np.zeros(hidden, np.float32),
        "head_w": rng.normal(0, 1, (n_out, hidden)).astype(np.float32),
        "head_b": np.zeros(n_out, np.float32),
    }
    if not discrete:
        arrays["log_std"] = np.full(n_out, -0.5, np.float32)
        arrays["action_low"] = action_space.low.astype(np.float32)
        arrays["action_high"] = action_space.high.astype(np.float32)
    header = PolicyHeader(
        env_id=split.env_id,
        split=split.name,
        acts_on=acts_on,
        action="discrete" if discrete else "box",
        activation="tanh",
        deterministic=deterministic,
        obs_clip=10.0,
        obs_epsilon=1e-8,
        step=0,
    )
    return ZooPolicy(header, arrays)


def metric_rows_without_wall_time(run: Path) -> list[dict[str, str]]:
    """A run folder's ``metrics.csv`` rows as text, without ``time/wall_s``: what two
    runs of one config must agree on to the last digit."""
    with open(Path(run) / "metrics.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    for row in rows:
        row.pop("time/wall_s")
    return rows


# ------------------------------------------- probes for caller code in sub-envs
# A test of the learner's env passes these where the env could hand a caller's
# object to a sub-env (in the worker process of a SubprocVecEnv). Each leaves
# the file CALLER_CODE_MARKER if any of its code runs: at a class check, or
# when unpickled. (Module-level, so that a worker can unpickle them.)

CALLER_CODE_MARKER = Path(tempfile.gettempdir()) / "hoil-testing-caller-code-ran"


def mark_caller_code_ran() -> float:
    """Create :data:`CALLER_CODE_MARKER`; returns 0.0 (a usable action)."""
    CALLER_CODE_MARKER.touch()
    return 0.0


class _MarkingMeta(type):
    def __instancecheck__(cls, obj: Any) -> bool:
        mark_caller_code_ran()
        return False

    def __subclasscheck__(cls, sub: Any) -> bool:
        mark_caller_code_ran()
        return False


class MarkingWrapper(metaclass=_MarkingMeta):
    """A "wrapper class" whose ``isinstance``/``issubclass`` checks leave the marker."""


class MarkOnUnpickle:
    """An object that leaves the marker when unpickled (and becomes 0.0 there)."""

    def __float__(self) -> float:
        return 0.0

    def __int__(self) -> int:
        return 0

    def __reduce__(self) -> tuple[Any, ...]:
        return (mark_caller_code_ran, ())


def register_testing_envs() -> None:
    for env_id, entry in (
        ("hoil-testing/SentinelHopper-v5", make_sentinel_hopper),
        ("hoil-testing/Counter-v0", CounterEnv),
        ("hoil-testing/PointTarget-v0", PointTargetEnv),
    ):
        if env_id not in gym.registry:
            gym.register(env_id, entry_point=entry, disable_env_checker=True)


register_testing_envs()


def tiny_run_config(
    method: str,
    expert: Path | str,
    pi1: Path | str | None = None,
    *,
    env: str = "Hopper",
    steps: int = 1024,
    segment_steps: int = 512,
    budget_ratio: float = 0.25,
    method_options: dict[str, Any] | None = None,
    diagnostics: bool = False,
    eval_max_steps: int | None = None,
    seed: int = 0,
    n_steps: int = 128,
    batch_size: int = 64,
) -> Any:
    """A RunConfig of a test-sized run: 2 demonstrations and 2 pi_1 episodes from the
    zoo policy files ``expert`` and ``pi1`` (default: ``expert``), one evaluation
    episode, PPO on 2 sub-envs with one epoch."""
    from hoil.algorithms.core import PPOConfig
    from hoil.experiments.run import DataConfig, EvaluationConfig, RunConfig, ScheduleConfig

    return RunConfig(
        env=env,
        method=method,
        method_options=method_options or {},
        budget_ratio=budget_ratio,
        seed=seed,
        data=DataConfig(demos=2, evolving=2, expert=str(expert), pi1=str(pi1 or expert)),
        schedule=ScheduleConfig(steps=steps, segment_steps=segment_steps),
        evaluation=EvaluationConfig(episodes=1, max_steps=eval_max_steps, diagnostics=diagnostics),
        ppo=PPOConfig(n_envs=2, n_steps=n_steps, batch_size=batch_size, n_epochs=1),
    )


def run_cli(args: list[str]) -> int:
    """``hoil ARGS`` in this process (``hoil.cli.main``), its exit status; the torch
    thread count that the command sets is put back after it (tests share a process)."""
    import torch

    from hoil.cli import main

    threads = torch.get_num_threads()
    try:
        return main(args)
    finally:
        torch.set_num_threads(threads)
