"""rliable's bootstrap interval estimates, seeded so that a report repeats itself.

rliable's stratified bootstraps draw their resampling indices from NumPy's global
generator (``np.random.choice`` in ``update_indices``), not from the
``random_state`` they are given, so two calls with one seed gave different
confidence intervals (a 3-run IQM's lower end: 0.133, then 0.100). Here the global
generator is seeded for the call and put back after it, so the same scores give
the same intervals and nothing else that draws from it is disturbed.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np


def interval_estimates(
    scores: Mapping[str, Any], func: Callable[..., np.ndarray], reps: int, seed: int = 0
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """``rliable.library.get_interval_estimates(scores, func)``: point estimates and
    95% percentile-bootstrap intervals (``(2, k)`` per key) from ``reps`` resamples,
    the same for the same ``seed``. ``scores`` maps a name to a ``(runs, tasks)``
    matrix, or to a list of them for a ``func`` of several (probability of
    improvement)."""
    from rliable import library as rly

    state = np.random.get_state()
    np.random.seed(seed)
    try:
        with warnings.catch_warnings():  # arch deprecates the RandomState rliable passes
            warnings.simplefilter("ignore", FutureWarning)
            return rly.get_interval_estimates(
                scores, func, reps=reps, random_state=np.random.RandomState(seed)
            )
    finally:
        np.random.set_state(state)
