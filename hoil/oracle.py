"""The query oracle: the only way an expert-view observation reaches the learner.

HOIL's "OC operation" (observation coexistence, Cai et al. 2023) reveals the
expert view O_E of a learner sample, at a price. :class:`QueryOracle` holds the
hidden O_E views of the learner's recent observations under opaque integer keys
and reveals them on request, under a :class:`Budget`:

- a query reveals the O_E view of one sample and costs 1, whichever method asks;
  asking again for a sample already revealed costs nothing;
- the budget is released with the learner's env steps: after ``t`` steps at most
  ``floor(ratio * t)`` samples (optionally capped at ``max_queries``) may have
  been revealed, so no method can spend it all on its first rollout;
- a request for more new samples than the budget has left is refused whole with
  :class:`~hoil.errors.BudgetExceededError` (nothing is revealed or charged);
- memory is bounded: the oracle retains the last ``retention`` observations in a
  ring buffer; older keys are refused with :class:`~hoil.errors.UnknownSampleError`.

Only :class:`hoil.envs.TwoViewVecEnv` deposits views and counts steps; learners
hold keys (``env.obs_keys``) and call :meth:`QueryOracle.reveal`.

Example::

    >>> import numpy as np
    >>> oracle = QueryOracle(Budget(ratio=0.5))
    >>> keys = oracle._deposit(np.arange(8.0).reshape(4, 2))  # done by the env
    >>> oracle._record_steps(4)                              # done by the env
    >>> oracle.remaining
    2
    >>> oracle.reveal(keys[:2]).tolist()
    [[0.0, 1.0], [2.0, 3.0]]
    >>> oracle.reveal(keys[:1]).tolist(), oracle.used  # re-asking is free
    ([[0.0, 1.0]], 2)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from hoil.errors import BudgetError, BudgetExceededError, UnknownSampleError
from hoil.io import atomic_write

DEFAULT_MAX_RETAINED_BYTES = 256 * 2**20
DEFAULT_MAX_RETENTION = 100_000


@dataclass(frozen=True)
class Budget:
    """How many expert-view reveals the learner may buy.

    Attributes:
        ratio: queries allowed per learner env step (the paper's budget ratio:
            0, 0.1, 0.25, 0.4, 0.5); ``math.inf`` means unlimited (LBC).
        max_queries: optional absolute cap on the total, whatever the ratio.
    """

    ratio: float = 0.0
    max_queries: int | None = None

    def __post_init__(self) -> None:
        ratio = self.ratio
        if isinstance(ratio, bool) or not isinstance(ratio, int | float):
            raise BudgetError(f"budget ratio must be a number, got {ratio!r}")
        try:
            ratio = float(ratio)
        except OverflowError:
            raise BudgetError(
                f"budget ratio {ratio} is too large; use 'inf' for unlimited"
            ) from None
        if math.isnan(ratio):
            raise BudgetError(f"budget ratio must be a number, got {ratio!r}")
        if ratio < 0:
            raise BudgetError(f"budget ratio must be >= 0, got {ratio}")
        cap = self.max_queries
        if cap is not None and (isinstance(cap, bool) or not isinstance(cap, int) or cap < 0):
            raise BudgetError(f"max_queries must be a non-negative integer, got {cap!r}")
        object.__setattr__(self, "ratio", ratio)

    @classmethod
    def parse(cls, ratio: str | float, max_queries: str | int | None = None) -> Budget:
        """Build a budget from user input (CLI strings or numbers), with one-line errors."""
        try:
            value = float(ratio) if isinstance(ratio, str) else ratio
        except ValueError:
            raise BudgetError(f"budget ratio must be a number, got {ratio!r}") from None
        cap: Any = max_queries
        if isinstance(max_queries, str):
            try:
                cap = int(max_queries)
            except ValueError:
                raise BudgetError(
                    f"max_queries must be a non-negative integer, got {max_queries!r}"
                ) from None
        return cls(value, cap)

    @property
    def unlimited(self) -> bool:
        return math.isinf(self.ratio) and self.max_queries is None

    def allowed(self, steps: int) -> float:
        """Queries released after ``steps`` learner env steps (``inf`` if unlimited).

        Exact for decimal ratios: 0.29 x 100 steps releases 29, not 28.
        """
        if math.isinf(self.ratio):
            released: float = math.inf
        else:
            exact = Fraction(repr(self.ratio))  # the decimal the user wrote
            released = steps * exact.numerator // exact.denominator
        return released if self.max_queries is None else min(released, self.max_queries)

    def to_dict(self) -> dict[str, Any]:
        return {"ratio": self.ratio, "max_queries": self.max_queries}


class QueryOracle:
    """Budgeted reveal of hidden expert views, keyed by learner observation.

    Args:
        budget: the query budget.
        retention: how many of the most recent observations stay revealable.
            ``None`` picks as many as fit in 256 MiB, at most 100,000 (for
            MuJoCo views that is 100,000; for 4x84x84 Atari frames about 9,500).
            It must cover at least one rollout (``n_steps * n_envs`` plus the
            episodes' terminal observations), or a learner's query of its rollout
            finds keys already forgotten.
    """

    def __init__(self, budget: Budget, retention: int | None = None) -> None:
        if retention is not None and (
            isinstance(retention, bool) or not isinstance(retention, int) or retention < 1
        ):
            raise BudgetError(f"retention must be a positive integer, got {retention!r}")
        self.budget = budget
        self._retention_request = retention
        self._views: np.ndarray | None = None  # (retention, *view_shape)
        self._slot_key = np.empty(0, dtype=np.int64)  # key held by each slot, -1 = empty
        self._slot_revealed = np.empty(0, dtype=bool)
        self.next_key = 0  # keys issued so far
        self.steps = 0  # learner env steps counted so far
        self.used = 0  # distinct samples revealed (charged)
        self.repeat_reveals = 0  # free re-asks of samples revealed before
        self.refused = 0  # requests refused for exceeding the budget

    # ----------------------------------------------------------- budget accounting

    @property
    def retention(self) -> int:
        return int(self._slot_key.shape[0]) or (self._retention_request or 0)

    @property
    def allowed(self) -> float:
        """Total reveals released so far."""
        return self.budget.allowed(self.steps)

    @property
    def remaining(self) -> float:
        """New reveals the learner may still buy now (``inf`` if unlimited)."""
        return self.allowed - self.used

    def metrics(self) -> dict[str, float]:
        """Audit counts for the run's metrics (``oracle/`` keys)."""
        return {
            "oracle/queries_used": self.used,
            "oracle/queries_allowed": self.allowed,
            "oracle/repeat_reveals": self.repeat_reveals,
            "oracle/refused_requests": self.refused,
            "oracle/steps": self.steps,
            "oracle/observations_held": min(self.next_key, self.retention),
        }

    # ------------------------------------------------- env side (TwoViewVecEnv only)

    def _deposit(self, views: np.ndarray) -> np.ndarray:
        """Store a batch of expert views, shape ``(n, *view_shape)``; return their keys ``(n,)``.

        Called by :class:`hoil.envs.TwoViewVecEnv` for every observation it hands
        the learner; nothing else should call it.
        """
        views = np.asarray(views)
        if self._views is None:
            self._allocate(views.shape[1:], views.dtype)
        assert self._views is not None
        n = views.shape[0]
        if views.shape[1:] != self._views.shape[1:]:
            raise ValueError(f"expert view shape {views.shape[1:]} != {self._views.shape[1:]}")
        if n > self.retention:
            raise BudgetError(f"retention {self.retention} is smaller than one batch ({n})")
        keys = np.arange(self.next_key, self.next_key + n, dtype=np.int64)
        slots = keys % self.retention
        self._views[slots] = views
        self._slot_key[slots] = keys
        self._slot_revealed[slots] = False
        self.next_key += n
        return keys

    def _record_steps(self, n: int) -> None:
        """Count ``n`` learner env steps (this releases budget)."""
        self.steps += int(n)

    def _allocate(self, shape: tuple[int, ...], dtype: np.dtype) -> None:
        retention = self._retention_request
        if retention is None:
            per_view = max(1, int(np.prod(shape)) * np.dtype(dtype).itemsize)
            retention = max(1, min(DEFAULT_MAX_RETENTION, DEFAULT_MAX_RETAINED_BYTES // per_view))
        self._views = np.zeros((retention, *shape), dtype=dtype)
        self._slot_key = np.full(retention, -1, dtype=np.int64)
        self._slot_revealed = np.zeros(retention, dtype=bool)

    # ---------------------------------------------------------------- learner side

    def _slots(self, keys: np.ndarray) -> np.ndarray:
        """Ring-buffer slots of ``keys`` ``(n,)``; raises for keys not held now."""
        keys = np.asarray(keys)
        if keys.ndim == 1 and keys.size == 0:
            return np.empty(0, dtype=np.int64)  # [] is float64 to numpy, and needs no check
        if keys.ndim != 1 or not np.issubdtype(keys.dtype, np.integer):
            raise UnknownSampleError(f"sample keys must be a 1-D integer array, got {keys!r}")
        keys = keys.astype(np.int64)  # small integer dtypes would overflow in key % retention
        if keys.min() < 0 or keys.max() >= self.next_key:  # also: nothing deposited yet
            bad = keys[(keys < 0) | (keys >= self.next_key)][0]
            raise UnknownSampleError(f"sample key {int(bad)} was never issued by this oracle")
        slots = keys % self.retention
        stale = self._slot_key[slots] != keys
        if stale.any():
            raise UnknownSampleError(
                f"sample key {int(keys[stale][0])} is no longer retained (the oracle keeps the "
                f"last {self.retention} observations)"
            )
        return slots

    def cost(self, keys: np.ndarray) -> int:
        """How much revealing ``keys`` would charge now (distinct, not yet revealed)."""
        slots = self._slots(keys)
        if slots.size == 0:
            return 0
        return int((~self._slot_revealed[np.unique(slots)]).sum())

    def is_revealed(self, keys: np.ndarray) -> np.ndarray:
        """Boolean mask ``(n,)``: which of ``keys`` were revealed before (free to re-ask)."""
        return self._slot_revealed[self._slots(keys)]

    def reveal(self, keys: np.ndarray) -> np.ndarray:
        """Reveal the expert views of ``keys``; shape ``(n, *view_shape)``, a copy.

        Charges 1 per distinct key not revealed before. All or nothing: a request
        that would exceed the budget raises and changes nothing but the refusal
        count.

        Raises:
            BudgetExceededError: the new samples exceed :attr:`remaining`.
            UnknownSampleError: a key was never issued or is no longer retained.
        """
        slots = self._slots(keys)
        if slots.size == 0:
            shape = () if self._views is None else self._views.shape[1:]
            dtype = np.float64 if self._views is None else self._views.dtype
            return np.empty((0, *shape), dtype=dtype)
        assert self._views is not None
        unique = np.unique(slots)
        new = unique[~self._slot_revealed[unique]]
        if new.size > self.remaining:
            self.refused += 1
            raise BudgetExceededError(
                f"query of {new.size} new samples exceeds the budget: {self.remaining} left "
                f"({self.used} used of {self.allowed} released after {self.steps} steps at "
                f"ratio {self.budget.ratio})"
            )
        self.repeat_reveals += int(slots.size - new.size)
        self._slot_revealed[new] = True
        self.used += int(new.size)
        return self._views[slots].copy()

    # ------------------------------------------------------------- checkpointing

    def state_dict(self) -> dict[str, np.ndarray]:
        """Everything needed to resume: counters, budget and the retained views (copies)."""
        state = {
            # -1: not chosen yet (the default is picked at the first deposit)
            "retention": np.int64(self.retention or -1),
            "budget_ratio": np.float64(self.budget.ratio),
            "budget_max_queries": np.int64(
                -1 if self.budget.max_queries is None else self.budget.max_queries
            ),
            "counters": np.array(
                [self.next_key, self.steps, self.used, self.repeat_reveals, self.refused],
                dtype=np.int64,
            ),
            "slot_key": self._slot_key.copy(),
            "slot_revealed": self._slot_revealed.copy(),
        }
        if self._views is not None:
            state["views"] = self._views.copy()
        return state

    def load_state_dict(self, state: dict[str, np.ndarray]) -> None:
        """Restore :meth:`state_dict`; the budget must be the one this oracle was made with."""
        cap = int(state["budget_max_queries"])
        saved = Budget(float(state["budget_ratio"]), None if cap < 0 else cap)
        if saved != self.budget:
            raise BudgetError(
                f"checkpoint was made with budget {saved.to_dict()}, "
                f"this run has {self.budget.to_dict()}"
            )
        retention = int(state["retention"])
        slot_key = np.array(state["slot_key"], dtype=np.int64)
        slot_revealed = np.array(state["slot_revealed"], dtype=bool)
        views = np.array(state["views"]) if "views" in state else None
        counters = [int(c) for c in state["counters"]]
        sizes = {slot_key.shape[0], slot_revealed.shape[0]} | (
            set() if views is None else {views.shape[0]}
        )
        if len(counters) != 5 or (views is not None and sizes != {retention}):
            raise BudgetError("oracle checkpoint is inconsistent (retention and buffers differ)")
        self._retention_request = None if retention < 1 else retention
        self.next_key, self.steps, self.used, self.repeat_reveals, self.refused = counters
        self._slot_key, self._slot_revealed, self._views = slot_key, slot_revealed, views

    def save(self, path: str | Path) -> None:
        """Write :meth:`state_dict` to ``path`` (``.npz``) atomically."""
        state = self.state_dict()
        atomic_write(Path(path), lambda handle: np.savez(handle, **state))

    def load(self, path: str | Path) -> None:
        """Read a file written by :meth:`save`."""
        with np.load(Path(path), allow_pickle=False) as data:
            self.load_state_dict({k: data[k] for k in data.files})
