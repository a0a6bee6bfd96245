"""rliable's aggregate metrics, computed the same way without scipy's per-call cost.

rliable's bootstraps call the metric once per resample: 10,000 times per method for
an IQM's interval and 10,000 per pair for a probability of improvement. Its
``aggregate_iqm`` (``scipy.stats.trim_mean``) and ``probability_of_improvement``
(``scipy.stats.mannwhitneyu`` per task) go through scipy's argument-checking
wrappers, about 2-4 ms a call, so a report of 11 methods spent minutes in them
(``benchmarks/status.py`` over the committed results: 12.5 CPU minutes). These are
the same statistics in plain NumPy, equal to rliable's to the last bit on the same
input (``tests/test_aggregates.py`` checks it on tied and untied scores); the
bootstraps around them stay rliable's.
"""

from __future__ import annotations

import numpy as np


def iqm(scores: np.ndarray) -> float:
    """The interquartile mean of a ``(runs, tasks)`` score matrix over all its
    entries: ``scipy.stats.trim_mean(scores, 0.25, axis=None)``, which is what
    ``rliable.metrics.aggregate_iqm`` returns (the same partition, so the same sum)."""
    flat = np.asarray(scores).ravel()
    low = int(0.25 * flat.size)
    high = flat.size - low
    return float(np.mean(np.partition(flat, (low, high - 1))[low:high]))


def probability_of_improvement(scores_x: np.ndarray, scores_y: np.ndarray) -> float:
    """P(X > Y) averaged over tasks, ties counted a half: per task the Mann-Whitney U
    statistic of ``scores_x[:, task]`` against ``scores_y[:, task]`` over the number
    of pairs, as ``rliable.metrics.probability_of_improvement`` computes it (0.5
    where the two columns are equal). ``scores_x`` is ``(runs_x, tasks)``,
    ``scores_y`` ``(runs_y, tasks)``."""
    x = np.asarray(scores_x, dtype=np.float64)
    y = np.asarray(scores_y, dtype=np.float64)
    per_task = []
    for task in range(x.shape[1]):
        a, b = x[:, task], y[:, task]
        if np.array_equal(a, b):
            per_task.append(0.5)
            continue
        above = np.count_nonzero(a[:, None] > b[None, :])
        tied = np.count_nonzero(a[:, None] == b[None, :])
        per_task.append((above + 0.5 * tied) / (a.size * b.size))
    return float(np.mean(per_task))
