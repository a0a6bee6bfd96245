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

Who holds what. The run (or the user's script) owns the :class:`QueryOracle`:
it checkpoints it (:meth:`~QueryOracle.save`, whose file holds every retained
expert view) and restores it once, into a fresh oracle. The learner's env
(:class:`hoil.envs.TwoViewVecEnv`) deposits views and counts steps. A method
holds only :attr:`QueryOracle.access`, an :class:`OracleAccess` that can reveal
under the budget and read the counts, nothing else. The counters and the budget
are read-only properties, and check-and-charge runs under a lock, so threads
cannot overspend or lose charges.

Example::

    >>> import numpy as np
    >>> oracle = QueryOracle(Budget(ratio=0.5))
    >>> keys = oracle._deposit(np.arange(8.0).reshape(4, 2))  # done by the env
    >>> oracle._record_steps(4)                              # done by the env
    >>> access = oracle.access                               # what a method gets
    >>> access.remaining
    2
    >>> access.reveal(keys[:2]).tolist()
    [[0.0, 1.0], [2.0, 3.0]]
    >>> access.reveal(keys[:1]).tolist(), access.used  # re-asking is free
    ([[0.0, 1.0]], 2)
"""

from __future__ import annotations

import math
import numbers
import re
import threading
import zipfile
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from hoil.config import DECIMAL
from hoil.errors import BudgetError, BudgetExceededError, OracleStateError, UnknownSampleError
from hoil.io import atomic_write

DEFAULT_MAX_RETAINED_BYTES = 256 * 2**20
DEFAULT_MAX_RETENTION = 100_000

_UNLIMITED = frozenset({"inf", "+inf", "infinity", "unlimited"})
_COUNT = re.compile(r"[0-9]+")


def _as_ratio(value: Any) -> float:
    """A budget ratio as a Python float; one-line :class:`BudgetError` otherwise.

    Accepts Python and numpy numbers (not booleans). A numpy float32 is read as
    the decimal it prints as (``np.float32(0.1)`` is 0.1, not 0.10000000149).
    """
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise BudgetError(f"budget ratio must be a number, got {value!r}")
    if isinstance(value, np.floating) and not isinstance(value, np.float64):
        value = float(str(value))
    try:
        ratio = float(value)
    except OverflowError:
        raise BudgetError(f"budget ratio {value} is too large; use 'inf' for unlimited") from None
    if math.isnan(ratio):
        raise BudgetError(f"budget ratio must be a number, got {value!r}")
    if ratio < 0:
        raise BudgetError(f"budget ratio must be >= 0, got {ratio}")
    return ratio + 0.0  # -0.0 -> 0.0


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
        ratio = _as_ratio(self.ratio)
        cap = self.max_queries
        if cap is not None:
            if isinstance(cap, bool | np.bool_) or not isinstance(cap, numbers.Integral) or cap < 0:
                raise BudgetError(f"max_queries must be a non-negative integer, got {cap!r}")
            object.__setattr__(self, "max_queries", int(cap))
        object.__setattr__(self, "ratio", ratio)

    @classmethod
    def parse(cls, ratio: str | float, max_queries: str | int | None = None) -> Budget:
        """Build a budget from user input (CLI strings or numbers), with one-line errors.

        Text must be a plain decimal (``0.25``, ``1e-1``) or ``inf``; a decimal
        too large for a float (``1e309``) is an error, not unlimited.
        """
        value: Any = ratio
        if isinstance(ratio, str):
            text = ratio.strip()
            if text.lower() in _UNLIMITED:
                value = math.inf
            elif DECIMAL.fullmatch(text):
                value = float(text)
                if math.isinf(value):
                    raise BudgetError(f"budget ratio {ratio} is too large; use 'inf' for unlimited")
            else:
                raise BudgetError(
                    f"budget ratio must be a number (a decimal or 'inf'), got {ratio!r}"
                )
        cap: Any = max_queries
        if isinstance(max_queries, str):
            if not _COUNT.fullmatch(max_queries.strip()):
                raise BudgetError(
                    f"max_queries must be a non-negative integer, got {max_queries!r}"
                )
            cap = int(max_queries)
        return cls(value, cap)

    @property
    def unlimited(self) -> bool:
        return math.isinf(self.ratio) and self.max_queries is None

    @property
    def releases_any(self) -> bool:
        """Whether any query is ever released (a ratio above 0 and a cap above 0)."""
        return self.ratio > 0 and (self.max_queries is None or self.max_queries > 0)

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


_COUNTER_NAMES = ("next_key", "steps", "used", "repeat_reveals", "refused")
_STATE_KEYS = frozenset(
    {"retention", "budget_ratio", "budget_max_queries", "counters", "slot_key", "slot_revealed"}
)


class QueryOracle:
    """Budgeted reveal of hidden expert views, keyed by learner observation.

    The owner's object: it deposits (env side), reveals, checkpoints. Hand a
    learner :attr:`access` instead (see the module docstring).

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
        if not isinstance(budget, Budget):
            raise BudgetError(f"budget must be a Budget, got {budget!r}")
        if retention is not None and (
            isinstance(retention, bool) or not isinstance(retention, int) or retention < 1
        ):
            raise BudgetError(f"retention must be a positive integer, got {retention!r}")
        # A private copy: the caller's Budget object cannot change what this oracle allows.
        self._budget = Budget(budget.ratio, budget.max_queries)
        self._lock = threading.RLock()
        self._retention_request = retention
        self._views: np.ndarray | None = None  # (retention, *view_shape)
        self._slot_key = np.empty(0, dtype=np.int64)  # key held by each slot, -1 = empty
        self._slot_revealed = np.empty(0, dtype=bool)
        self._next_key = 0  # keys issued so far
        self._steps = 0  # learner env steps counted so far
        self._used = 0  # distinct samples revealed (charged)
        self._repeat_reveals = 0  # free re-asks of samples revealed before
        self._refused = 0  # requests refused for exceeding the budget
        self._restorable = True  # until the first deposit, step, reveal or restore
        self._access = OracleAccess(self)

    # ----------------------------------------------------------- budget accounting

    @property
    def access(self) -> OracleAccess:
        """The learner's handle: reveal under the budget and read the counts."""
        return self._access

    @property
    def budget(self) -> Budget:
        """A copy of the budget (the oracle's own never leaves it)."""
        return Budget(self._budget.ratio, self._budget.max_queries)

    @property
    def next_key(self) -> int:
        """Keys issued so far."""
        return self._next_key

    @property
    def steps(self) -> int:
        """Learner env steps counted so far."""
        return self._steps

    @property
    def used(self) -> int:
        """Distinct samples revealed (charged)."""
        return self._used

    @property
    def repeat_reveals(self) -> int:
        """Free re-asks of samples revealed before."""
        return self._repeat_reveals

    @property
    def refused(self) -> int:
        """Requests refused for exceeding the budget."""
        return self._refused

    @property
    def retention(self) -> int:
        return int(self._slot_key.shape[0]) or (self._retention_request or 0)

    @property
    def allowed(self) -> float:
        """Total reveals released so far."""
        return self._budget.allowed(self._steps)

    @property
    def remaining(self) -> float:
        """New reveals the learner may still buy now (``inf`` if unlimited)."""
        with self._lock:
            return self.allowed - self._used

    def metrics(self) -> dict[str, float]:
        """Audit counts for the run's metrics (``oracle/`` keys)."""
        with self._lock:
            return {
                "oracle/queries_used": self._used,
                "oracle/queries_allowed": self.allowed,
                "oracle/repeat_reveals": self._repeat_reveals,
                "oracle/refused_requests": self._refused,
                "oracle/steps": self._steps,
                "oracle/observations_held": min(self._next_key, self.retention),
            }

    # ------------------------------------------------- env side (TwoViewVecEnv only)

    def _deposit(self, views: np.ndarray) -> np.ndarray:
        """Store a batch of expert views, shape ``(n, *view_shape)``; return their keys ``(n,)``.

        Called by :class:`hoil.envs.TwoViewVecEnv` for every observation it hands
        the learner; nothing else should call it.
        """
        views = np.asarray(views)
        with self._lock:
            if self._views is None:
                self._allocate(views.shape[1:], views.dtype)
            assert self._views is not None
            n = views.shape[0]
            if views.shape[1:] != self._views.shape[1:]:
                raise ValueError(f"expert view shape {views.shape[1:]} != {self._views.shape[1:]}")
            if n > self.retention:
                raise BudgetError(f"retention {self.retention} is smaller than one batch ({n})")
            self._restorable = False
            keys = np.arange(self._next_key, self._next_key + n, dtype=np.int64)
            slots = keys % self.retention
            self._views[slots] = views
            self._slot_key[slots] = keys
            self._slot_revealed[slots] = False
            self._next_key += n
            return keys

    def _record_steps(self, n: int) -> None:
        """Count ``n`` learner env steps (this releases budget)."""
        n = int(n)
        if n < 0:
            raise ValueError(f"steps must be >= 0, got {n}")
        with self._lock:
            self._restorable = False
            self._steps += n

    def _allocate(self, shape: tuple[int, ...], dtype: np.dtype) -> None:
        retention = self._retention_request
        if retention is None:
            per_view = max(1, int(np.prod(shape)) * np.dtype(dtype).itemsize)
            retention = max(1, min(DEFAULT_MAX_RETENTION, DEFAULT_MAX_RETAINED_BYTES // per_view))
        self._views = np.zeros((retention, *shape), dtype=dtype)
        self._slot_key = np.full(retention, -1, dtype=np.int64)
        self._slot_revealed = np.zeros(retention, dtype=bool)

    # ---------------------------------------------------------------- learner side

    def _slots(self, keys: Any) -> np.ndarray:
        """Ring-buffer slots of ``keys`` ``(n,)``; raises for keys not held now."""
        keys = np.asarray(keys)
        if keys.ndim == 1 and keys.size == 0:
            return np.empty(0, dtype=np.int64)  # [] is float64 to numpy, and needs no check
        if keys.ndim != 1 or not np.issubdtype(keys.dtype, np.integer):
            raise UnknownSampleError(f"sample keys must be a 1-D integer array, got {keys!r}")
        if keys.dtype == np.uint64 and int(keys.max()) > np.iinfo(np.int64).max:
            bad = int(keys.max())
            raise UnknownSampleError(f"sample key {bad} was never issued by this oracle")
        keys = keys.astype(np.int64)  # small integer dtypes would overflow in key % retention
        if keys.min() < 0 or keys.max() >= self._next_key:  # also: nothing deposited yet
            bad = keys[(keys < 0) | (keys >= self._next_key)][0]
            raise UnknownSampleError(f"sample key {int(bad)} was never issued by this oracle")
        slots = keys % self.retention
        stale = self._slot_key[slots] != keys
        if stale.any():
            raise UnknownSampleError(
                f"sample key {int(keys[stale][0])} is no longer retained (the oracle keeps the "
                f"last {self.retention} observations)"
            )
        return slots

    def cost(self, keys: Any) -> int:
        """How much revealing ``keys`` would charge now (distinct, not yet revealed)."""
        with self._lock:
            slots = self._slots(keys)
            if slots.size == 0:
                return 0
            return int((~self._slot_revealed[np.unique(slots)]).sum())

    def is_revealed(self, keys: Any) -> np.ndarray:
        """Boolean mask ``(n,)``: which of ``keys`` were revealed before (free to re-ask)."""
        with self._lock:
            return self._slot_revealed[self._slots(keys)]

    def reveal(self, keys: Any) -> np.ndarray:
        """Reveal the expert views of ``keys``; shape ``(n, *view_shape)``, a copy.

        Charges 1 per distinct key not revealed before. All or nothing: a request
        that would exceed the budget raises and changes nothing but the refusal
        count. Check and charge are one step under the oracle's lock.

        Raises:
            BudgetExceededError: the new samples exceed :attr:`remaining`.
            UnknownSampleError: a key was never issued or is no longer retained.
        """
        with self._lock:
            slots = self._slots(keys)
            if slots.size == 0:
                shape = () if self._views is None else self._views.shape[1:]
                dtype = np.float64 if self._views is None else self._views.dtype
                return np.empty((0, *shape), dtype=dtype)
            assert self._views is not None
            unique = np.unique(slots)
            new = unique[~self._slot_revealed[unique]]
            remaining = self.allowed - self._used
            if new.size > remaining:
                self._refused += 1
                raise BudgetExceededError(
                    f"query of {new.size} new samples exceeds the budget: {remaining} left "
                    f"({self._used} used of {self.allowed} released after {self._steps} steps "
                    f"at ratio {self._budget.ratio})"
                )
            self._restorable = False
            self._repeat_reveals += int(slots.size - new.size)
            self._slot_revealed[new] = True
            self._used += int(new.size)
            return self._views[slots].copy()

    # ------------------------------------------------------------- checkpointing

    def state_dict(self) -> dict[str, np.ndarray]:
        """Everything needed to resume: counters, budget and the retained views (copies).

        The owner's: it holds every retained expert view, so it is not on
        :class:`OracleAccess`.
        """
        with self._lock:
            state = {
                # -1: not chosen yet (the default is picked at the first deposit)
                "retention": np.int64(self.retention or -1),
                "budget_ratio": np.float64(self._budget.ratio),
                "budget_max_queries": np.int64(
                    -1 if self._budget.max_queries is None else self._budget.max_queries
                ),
                "counters": np.array(
                    [getattr(self, f"_{name}") for name in _COUNTER_NAMES], dtype=np.int64
                ),
                "slot_key": self._slot_key.copy(),
                "slot_revealed": self._slot_revealed.copy(),
            }
            if self._views is not None:
                # Only the slots that hold a view: keys fill slots 0, 1, 2, ... in
                # order, so a run shorter than the retention saves just its part.
                state["views"] = self._views[: min(self._next_key, self.retention)].copy()
            return state

    def load_state_dict(self, state: dict[str, np.ndarray]) -> None:
        """Restore :meth:`state_dict` into this oracle, which must be fresh.

        A restore is a resume, never a rollback: it is refused once this oracle
        has deposited, counted a step, revealed or been restored. The state is
        checked whole (budget, shapes, key layout, counters against each other)
        before anything changes.

        Raises:
            OracleStateError: this oracle was used already, or the state is
                inconsistent (a forged or damaged checkpoint).
            BudgetError: the state was made with another budget.
        """
        with self._lock:
            if not self._restorable:
                raise OracleStateError(
                    "an oracle can be restored only before its first use: a restore may "
                    "resume a run, never roll one back"
                )
            checked = _checked_state(state, self._budget)
            (
                self._retention_request,
                counters,
                self._slot_key,
                self._slot_revealed,
                self._views,
            ) = checked
            (
                self._next_key,
                self._steps,
                self._used,
                self._repeat_reveals,
                self._refused,
            ) = counters
            self._restorable = False

    def save(self, path: str | Path) -> None:
        """Write :meth:`state_dict` to ``path`` (``.npz``) atomically."""
        state = self.state_dict()
        atomic_write(Path(path), lambda handle: np.savez(handle, **state))

    def load(self, path: str | Path) -> None:
        """Read a file written by :meth:`save` (see :meth:`load_state_dict`).

        Raises:
            OracleStateError: the file is missing, unreadable or inconsistent.
        """
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as data:
                state = {k: data[k] for k in data.files}
        except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as err:
            raise OracleStateError(f"{path}: unreadable oracle checkpoint ({err})") from None
        try:
            self.load_state_dict(state)
        except OracleStateError as err:
            raise OracleStateError(f"{path}: {err}") from None


def _checked_state(
    state: dict[str, np.ndarray], budget: Budget
) -> tuple[int | None, list[int], np.ndarray, np.ndarray, np.ndarray | None]:
    """Validate a :meth:`QueryOracle.state_dict`; returns what the oracle restores."""
    if not isinstance(state, dict) or not _STATE_KEYS <= set(state) <= _STATE_KEYS | {"views"}:
        keys = sorted(state) if isinstance(state, dict) else type(state).__name__
        raise OracleStateError(f"oracle state has the wrong fields: {keys}")
    try:
        cap = int(state["budget_max_queries"])
        saved = Budget(float(state["budget_ratio"]), None if cap < 0 else cap)
        retention = int(state["retention"])
        counters_array = np.asarray(state["counters"])
        slot_key = np.asarray(state["slot_key"])
        slot_revealed = np.asarray(state["slot_revealed"])
    except (TypeError, ValueError, BudgetError) as err:
        raise OracleStateError(f"oracle state is malformed ({err})") from None
    if saved != budget:
        raise BudgetError(
            f"checkpoint was made with budget {saved.to_dict()}, this run has {budget.to_dict()}"
        )
    if counters_array.shape != (len(_COUNTER_NAMES),) or counters_array.dtype != np.int64:
        raise OracleStateError("oracle state is inconsistent: counters must be 5 int64 values")
    counters = [int(c) for c in counters_array]
    next_key, steps, used, repeats, _refused = counters
    if min(counters) < 0:
        raise OracleStateError(f"oracle state is inconsistent: negative counters {counters}")
    if used > budget.allowed(steps):
        raise OracleStateError(
            f"oracle state is inconsistent: {used} used, {budget.allowed(steps)} released"
        )
    views = None if "views" not in state else np.asarray(state["views"])
    if views is None:  # nothing was ever deposited
        if next_key != 0 or used != 0 or repeats != 0 or slot_key.size or slot_revealed.size:
            raise OracleStateError("oracle state is inconsistent: keys issued but no views")
        return (
            (None if retention < 1 else retention),
            counters,
            slot_key.astype(np.int64),
            (slot_revealed.astype(bool)),
            None,
        )
    if (
        retention < 1
        or slot_key.shape != (retention,)
        or slot_key.dtype != np.int64
        or slot_revealed.shape != (retention,)
        or slot_revealed.dtype != np.bool_
        or views.shape[:1] != (min(next_key, retention),)
        or not (np.issubdtype(views.dtype, np.number) or views.dtype == np.bool_)
    ):
        raise OracleStateError("oracle state is inconsistent (retention and buffers differ)")
    if views.shape[0] < retention:  # saved compact (see state_dict): back to the full ring
        full = np.zeros((retention, *views.shape[1:]), dtype=views.dtype)
        full[: views.shape[0]] = views
        views = full
    held = slot_key >= 0
    slots = np.arange(retention)
    expected_low = next_key - retention
    if (
        (slot_key[held] % retention != slots[held]).any()
        or (slot_key[held] >= next_key).any()
        or (slot_key[held] < expected_low).any()
        or (slot_key[~held] != -1).any()
        or held.sum() != min(next_key, retention)
    ):
        raise OracleStateError("oracle state is inconsistent: keys do not match their slots")
    if (slot_revealed & ~held).any() or int(slot_revealed.sum()) > used:
        raise OracleStateError(
            "oracle state is inconsistent: more samples marked revealed than were charged"
        )
    return retention, counters, slot_key, slot_revealed, views


class OracleAccess:
    """A learner's handle on a :class:`QueryOracle`: reveal, and read the counts.

    It has no deposit, no state, no save or restore, and nothing writable: a
    method that holds it can spend the budget and nothing more. (Its one
    attribute is name-mangled and private; Python cannot hide it from code that
    goes looking, and nothing in hoil reaches for it.)
    """

    __slots__ = ("__oracle",)

    def __init__(self, oracle: QueryOracle) -> None:
        self.__oracle = oracle

    def reveal(self, keys: Any) -> np.ndarray:
        """See :meth:`QueryOracle.reveal`."""
        return self.__oracle.reveal(keys)

    def cost(self, keys: Any) -> int:
        """See :meth:`QueryOracle.cost`."""
        return self.__oracle.cost(keys)

    def is_revealed(self, keys: Any) -> np.ndarray:
        """See :meth:`QueryOracle.is_revealed`."""
        return self.__oracle.is_revealed(keys)

    def metrics(self) -> dict[str, float]:
        return self.__oracle.metrics()

    @property
    def budget(self) -> Budget:
        return self.__oracle.budget

    @property
    def remaining(self) -> float:
        return self.__oracle.remaining

    @property
    def allowed(self) -> float:
        return self.__oracle.allowed

    @property
    def used(self) -> int:
        return self.__oracle.used

    @property
    def steps(self) -> int:
        return self.__oracle.steps

    @property
    def retention(self) -> int:
        return self.__oracle.retention

    def __repr__(self) -> str:
        return f"OracleAccess(used={self.used}, allowed={self.allowed})"

    def __reduce__(self) -> Any:
        raise TypeError("an oracle's access cannot be pickled or copied")
