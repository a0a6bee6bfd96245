"""hoil's NumPy IQM and probability of improvement equal rliable's, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from rliable import metrics

from hoil.experiments.results.aggregates import iqm, probability_of_improvement


def _scores(rng: np.random.Generator, runs: int, tasks: int) -> np.ndarray:
    """A ``(runs, tasks)`` score matrix: continuous half the time, else rounded to
    whole numbers so that runs tie, within a method and across two."""
    values = rng.normal(size=(runs, tasks))
    return values if rng.random() < 0.5 else np.round(values)


@pytest.mark.parametrize("seed", [0, 1])
def test_iqm_equals_rliables(seed: int) -> None:
    rng = np.random.default_rng(seed)
    for _ in range(40):
        scores = _scores(rng, int(rng.integers(1, 13)), int(rng.integers(1, 4)))
        assert iqm(scores) == metrics.aggregate_iqm(scores)


@pytest.mark.parametrize("seed", [0, 1])
def test_probability_of_improvement_equals_rliables(seed: int) -> None:
    rng = np.random.default_rng(seed)
    for _ in range(40):
        tasks = int(rng.integers(1, 4))
        x = _scores(rng, int(rng.integers(1, 13)), tasks)
        y = _scores(rng, int(rng.integers(1, 13)), tasks)
        assert probability_of_improvement(x, y) == metrics.probability_of_improvement(x, y)


def test_probability_of_improvement_on_known_cases() -> None:
    same = np.array([[1.0], [2.0], [2.0]])
    assert probability_of_improvement(same, same) == 0.5
    assert probability_of_improvement(same + 10, same) == 1.0
    assert probability_of_improvement(same, same + 10) == 0.0
    # of the 3 x 2 pairs, 2 > 1 twice, and 1 = 1, 2 = 2, 2 = 2 tie (a half each)
    assert probability_of_improvement(same, np.array([[1.0], [2.0]])) == (2 + 0.5 * 3) / 6
