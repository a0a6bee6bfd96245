"""A first-in first-out buffer of named fields: the queried samples a method keeps.

D_w2's queried positives and g2's buffer (the adversarial loop), TPIL's and GAMA's
queried pairs and LBC's aggregated labels are each one :class:`FifoBuffer`.
Buffers hold raw (un-normalised) learner observations, so that every use
normalises them with the policy's current statistics.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


class FifoBuffer:
    """The latest ``capacity`` rows of named arrays, in one preallocated ring per field.

    Each field's row shape and dtype are those of its first :meth:`add` (the data
    decide them: float64 or float32 learner views, uint8 frames, int64 or float32
    actions), and the rings are allocated then; later rows must fit them without a
    lossy cast. Reads come oldest first, the order of appending.

    >>> b = FifoBuffer(3, ("obs", "label"))
    >>> b.add(obs=np.zeros((2, 4)), label=np.array([1, 0]))
    >>> b.add(obs=np.ones((2, 4)), label=np.array([2, 3]))
    >>> len(b), b.arrays()["label"].tolist()
    (3, [0, 2, 3])
    """

    def __init__(self, capacity: int, names: Sequence[str]) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be at least 1, got {capacity}")
        self.capacity = capacity
        self.names = tuple(names)
        self._rings: dict[str, np.ndarray] = {}
        self._start = 0  # ring position of the oldest row
        self._size = 0

    def __len__(self) -> int:
        return self._size

    def add(self, **rows: np.ndarray) -> None:
        """Append ``k`` rows of every field (``name=array (k, *row shape)``); the oldest
        go once more than ``capacity`` are held."""
        if set(rows) != set(self.names):
            raise ValueError(f"add takes the fields {self.names}, got {tuple(rows)}")
        arrays = {name: np.asarray(value) for name, value in rows.items()}
        k = len(arrays[self.names[0]])
        if any(len(a) != k for a in arrays.values()):
            raise ValueError(f"fields of unequal lengths: {[len(a) for a in arrays.values()]}")
        if not self._rings:
            self._rings = {n: np.empty((self.capacity, *a.shape[1:]), a.dtype)
                           for n, a in arrays.items()}  # fmt: skip
        for name, a in arrays.items():
            ring = self._rings[name]
            if a.shape[1:] != ring.shape[1:] or not np.can_cast(a.dtype, ring.dtype, "safe"):
                raise ValueError(
                    f"{name}: rows {a.shape[1:]} {a.dtype} do not fit the buffer's "
                    f"{ring.shape[1:]} {ring.dtype}"
                )
        kept = min(k, self.capacity)
        end = (self._start + self._size) % self.capacity
        positions = (end + np.arange(kept)) % self.capacity
        for name, a in arrays.items():
            self._rings[name][positions] = a[k - kept :]
        dropped = max(0, self._size + kept - self.capacity)
        self._start = (self._start + dropped) % self.capacity
        self._size = min(self._size + kept, self.capacity)

    def take(self, indices: np.ndarray) -> dict[str, np.ndarray]:
        """The rows at ``indices`` (positions ``0 .. len - 1``, oldest first) of every field."""
        indices = np.asarray(indices)
        if indices.size and (indices.min() < 0 or indices.max() >= self._size):
            raise IndexError(f"indices outside the {self._size} rows held")
        positions = (self._start + indices) % self.capacity
        return {name: ring[positions] for name, ring in self._rings.items()}

    def arrays(self) -> dict[str, np.ndarray]:
        """Every held row of every field, oldest first (copies; ``{}`` before any add)."""
        return self.take(np.arange(self._size))

    def state(self) -> dict[str, np.ndarray]:
        """The held rows, for checkpoints (:meth:`load` restores them)."""
        return self.arrays()

    def load(self, state: dict[str, np.ndarray]) -> None:
        """Hold exactly the rows of a :meth:`state`."""
        self._rings, self._start, self._size = {}, 0, 0
        if state:
            self.add(**state)
