"""Typed, validated containers of HOIL's two datasets.

Both are flat over transitions (episode boundaries in ``episode_starts``); the
observation of a transition is the one its action was taken on.

- :class:`Demonstrations`: the expert's trajectories under O_E only. This is all
  the learner's side ever gets of the expert; ``returns`` are the true returns,
  kept for evaluation and reports, never for learning.
- :class:`EvolvingData`: pi_1's trajectories under both views (the paper's
  "coexistence" period), paired step by step; the same container holds the
  reference data of two policies that imitate nobody (random, no-op), recorded in
  the same period (:func:`hoil.data.datasets.load_reference`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hoil.errors import HoilError


def _check_episodes(
    episode_starts: np.ndarray,
    n: int,
    returns: np.ndarray,
    what: str,
    terminated: np.ndarray | None = None,
) -> None:
    if episode_starts.ndim != 1 or len(episode_starts) < 2:
        raise HoilError(f"{what}: episode_starts must be (n_episodes + 1,) offsets")
    if episode_starts[0] != 0 or episode_starts[-1] != n or np.any(np.diff(episode_starts) < 1):
        raise HoilError(f"{what}: episode_starts must rise from 0 to {n} by >= 1")
    if returns.shape != (len(episode_starts) - 1,):
        raise HoilError(f"{what}: returns must be (n_episodes,) = ({len(episode_starts) - 1},)")
    if terminated is not None and terminated.shape != returns.shape:
        raise HoilError(f"{what}: terminated must be (n_episodes,) = ({len(returns)},)")


def _check_rows(name: str, array: np.ndarray, n: int, what: str) -> None:
    if len(array) != n:
        raise HoilError(f"{what}: {name} has {len(array)} rows, actions have {n}")


@dataclass(frozen=True)
class Demonstrations:
    """Expert (o_E, a) pairs.

    Attributes:
        split: the split name the views follow (e.g. ``"Hopper-v5"``).
        observations: ``(n, *O_E shape)``.
        actions: ``(n, *action shape)``.
        episode_starts: ``(n_episodes + 1,)`` int64 offsets; episode ``i`` is
            ``[episode_starts[i], episode_starts[i + 1])``.
        returns: ``(n_episodes,)`` true returns, evaluation only.
        terminated: ``(n_episodes,)`` bool, whether each episode ended by the env's
            termination (a fall) rather than a time limit; ``None`` if unknown.
        sources: the datasets the samples were read from, each
            ``"<minari id>@<digest>"`` (:func:`hoil.data.datasets.dataset_source`);
            empty for data built in memory. A run records them, so that two runs
            (on two machines, say) can tell whether they learned from the same bytes.
    """

    split: str
    observations: np.ndarray
    actions: np.ndarray
    episode_starts: np.ndarray
    returns: np.ndarray
    terminated: np.ndarray | None = None
    sources: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        what = f"{self.split} demonstrations"
        _check_rows("observations", self.observations, len(self.actions), what)
        _check_episodes(self.episode_starts, len(self.actions), self.returns, what, self.terminated)

    @property
    def n_episodes(self) -> int:
        return len(self.episode_starts) - 1

    def __len__(self) -> int:
        return len(self.actions)


@dataclass(frozen=True)
class EvolvingData:
    """pi_1's paired (o_E, o_L, a) samples.

    Attributes:
        split: the split name.
        expert_observations: ``(n, *O_E shape)``.
        learner_observations: ``(n, *O_L shape)``, the same steps.
        actions: ``(n, *action shape)``.
        episode_starts: ``(n_episodes + 1,)`` offsets.
        returns: ``(n_episodes,)`` true returns, evaluation only.
        terminated: ``(n_episodes,)`` bool, whether each episode ended by termination;
            ``None`` if unknown.
        sources: the datasets the samples were read from (as
            :attr:`Demonstrations.sources`).
    """

    split: str
    expert_observations: np.ndarray
    learner_observations: np.ndarray
    actions: np.ndarray
    episode_starts: np.ndarray
    returns: np.ndarray
    terminated: np.ndarray | None = None
    sources: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        what = f"{self.split} evolving data"
        n = len(self.actions)
        _check_rows("expert_observations", self.expert_observations, n, what)
        _check_rows("learner_observations", self.learner_observations, n, what)
        _check_episodes(self.episode_starts, n, self.returns, what, self.terminated)

    @property
    def n_episodes(self) -> int:
        return len(self.episode_starts) - 1

    def __len__(self) -> int:
        return len(self.actions)

    @staticmethod
    def concatenate(parts: Sequence[EvolvingData]) -> EvolvingData:
        """The episodes of ``parts`` (one split's), one data set after another."""
        if not parts or len({p.split for p in parts}) != 1:
            raise HoilError(f"concatenate needs data of one split, got {[p.split for p in parts]}")
        offsets = np.cumsum([0] + [len(p) for p in parts[:-1]])
        starts = [parts[0].episode_starts[:1]]
        starts += [p.episode_starts[1:] + offset for p, offset in zip(parts, offsets, strict=True)]
        terminated = None if any(p.terminated is None for p in parts) else (
            np.concatenate([p.terminated for p in parts])  # type: ignore[misc]
        )  # fmt: skip
        return EvolvingData(
            split=parts[0].split,
            expert_observations=np.concatenate([p.expert_observations for p in parts]),
            learner_observations=np.concatenate([p.learner_observations for p in parts]),
            actions=np.concatenate([p.actions for p in parts]),
            episode_starts=np.concatenate(starts).astype(np.int64),
            returns=np.concatenate([p.returns for p in parts]),
            terminated=terminated,
            sources=tuple(source for p in parts for source in p.sources),
        )
