"""The queried positives: learner samples whose revealed expert view was judged expert-like.

GAIL-Rand, IW-Rand and IWRE keep the latest ones (5,000 by default) as extra
positives of D_w2. They are stored raw (un-normalised learner observations), so
that each D_w2 update normalises them with the policy's current statistics,
as it does pi_1's samples.
"""

from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np
import torch

from hoil.algorithms.discriminator import Samples


class QueriedPositives:
    """A first-in first-out store of ``(raw o_L, a)`` pairs."""

    def __init__(self, capacity: int) -> None:
        self._items: deque[tuple[np.ndarray, np.ndarray]] = deque(maxlen=capacity)

    def __len__(self) -> int:
        return len(self._items)

    def add(self, raw_obs: np.ndarray, actions: np.ndarray) -> None:
        """Append rows of ``raw_obs (k, *O_L)`` and ``actions (k, *A)``."""
        for obs, action in zip(raw_obs, actions, strict=True):
            self._items.append((obs, action))

    def samples(self, normalize: Any) -> Samples | None:
        """All held pairs as weight-1 positives, normalised by ``normalize``."""
        if not self._items:
            return None
        obs = np.stack([o for o, _ in self._items])
        actions = torch.as_tensor(np.stack([a for _, a in self._items]))
        normed = torch.as_tensor(normalize(obs), dtype=torch.float32)
        return Samples(normed, actions, torch.ones(len(obs)))

    def state(self) -> list[tuple[np.ndarray, np.ndarray]]:
        return list(self._items)

    def load(self, items: list[tuple[np.ndarray, np.ndarray]]) -> None:
        self._items.clear()
        self._items.extend(items)


class QueriedPairs:
    """A first-in first-out store of revealed ``(raw o_E, raw o_L, a)`` triples:
    the pairs TPIL aligns its encoders on and GAMA fits its map to. The expert
    views in it all came through the oracle."""

    def __init__(self, capacity: int) -> None:
        self._items: deque[tuple[np.ndarray, np.ndarray, np.ndarray]] = deque(maxlen=capacity)

    def __len__(self) -> int:
        return len(self._items)

    def add(self, views: np.ndarray, raw_obs: np.ndarray, actions: np.ndarray) -> None:
        for view, obs, action in zip(views, raw_obs, actions, strict=True):
            self._items.append((view, obs, action))

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(views (k, *O_E), raw o_L (k, *O_L), actions (k, *A))``, ``k >= 1``."""
        if not self._items:
            raise ValueError("no queried pairs yet")
        return tuple(np.stack([item[i] for item in self._items]) for i in range(3))  # type: ignore[return-value]

    def state(self) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        return list(self._items)

    def load(self, items: list[tuple[np.ndarray, np.ndarray, np.ndarray]]) -> None:
        self._items.clear()
        self._items.extend(items)
