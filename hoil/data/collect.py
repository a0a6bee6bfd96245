"""Roll a policy out in the paired env and record the views a dataset keeps.

The policy reads what it acts on (``"state"``, ``"expert"`` or ``"learner"``);
the recording keeps only the views asked for, so a demonstration never holds
more of the expert than its O_E. Atari's O_E is a stack of the 4 latest frames;
to store each frame once, the recording keeps the newest frame of every step and
:func:`stack_frames` rebuilds the stacks on load (exactly, see the tests).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from hoil.envs.views import EXPERT, make_paired_env
from hoil.errors import HoilError
from hoil.splits import AtariSplit, Split
from hoil.zoo.acting import Actor


@dataclass
class Episode:
    """One recorded episode: ``views[name]`` has ``steps + 1`` observations (the
    last is the final one, on which no action was taken)."""

    seed: int
    views: dict[str, list[np.ndarray]] = field(default_factory=dict)
    actions: list[np.ndarray] = field(default_factory=list)
    rewards: list[float] = field(default_factory=list)
    terminations: list[bool] = field(default_factory=list)
    truncations: list[bool] = field(default_factory=list)

    @property
    def steps(self) -> int:
        return len(self.actions)


def recorded_view(split: Split, view: str, observation: np.ndarray) -> np.ndarray:
    """What a dataset stores of one view's observation (Atari O_E: the newest frame)."""
    if isinstance(split, AtariSplit) and view == EXPERT:
        return np.asarray(observation[-1])
    return np.asarray(observation)


def collect(
    split: Split,
    actor: Actor,
    acts_on: str,
    record: Sequence[str],
    n_episodes: int,
    seed: int,
    max_steps: int | None = None,
) -> list[Episode]:
    """``n_episodes`` episodes of ``actor``; episode ``i`` resets with ``seed + i``.

    The actor's random draws come from one generator seeded with ``seed``, so the
    same arguments give the same episodes. ``max_steps`` truncates long episodes
    (the truncation is recorded).
    """
    if n_episodes < 1:
        raise HoilError(f"a dataset needs at least 1 episode, got {n_episodes}")
    env = make_paired_env(split, include_state=acts_on == "state")
    rng = np.random.default_rng(seed)
    episodes = []
    try:
        for i in range(n_episodes):
            episode = Episode(seed=seed + i, views={view: [] for view in record})
            obs, _ = env.reset(seed=seed + i)
            env.action_space.seed(seed + i)
            done = False
            while not done:
                for view in record:
                    episode.views[view].append(recorded_view(split, view, obs[view]))
                action = actor(obs[acts_on][None], rng)[0]
                obs, reward, terminated, truncated, _ = env.step(action)
                truncated = truncated or (max_steps is not None and episode.steps + 1 >= max_steps)
                episode.actions.append(np.asarray(action))
                episode.rewards.append(float(reward))
                episode.terminations.append(bool(terminated))
                episode.truncations.append(bool(truncated and not terminated))
                done = terminated or truncated
            for view in record:
                episode.views[view].append(recorded_view(split, view, obs[view]))
            episodes.append(episode)
    finally:
        env.close()
    return episodes


def stack_frames(frames: np.ndarray, episode_starts: np.ndarray, stack: int) -> np.ndarray:
    """Rebuild frame stacks ``(n, stack, H, W)`` from the newest frames ``(n, H, W)``.

    Within an episode the stack of step ``t`` is frames ``t - stack + 1 .. t``,
    with the episode's first frame repeated before its start (Gymnasium's
    ``FrameStackObservation`` pads with the reset observation).
    """
    n = len(frames)
    index = np.empty((n, stack), dtype=np.int64)
    for start, end in itertools.pairwise(episode_starts):
        t = np.arange(start, end)[:, None] + np.arange(-stack + 1, 1)[None, :]
        index[start:end] = np.maximum(t, start)
    return frames[index]
