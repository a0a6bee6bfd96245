"""hoil's NumPy IQM and probability of improvement equal rliable's, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from rliable import metrics

from hoil.experiments.results.aggregates import iqm, probability_of_improvement


def _matrices(seed: int) -> list[np.ndarray]:
    """Score matrices of 1-12 runs and 1-3 tasks: continuous, and rounded to a
    coarse grid so that runs tie (within and across methods)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(40):
        runs, tasks = int(rng.integers(1, 13)), int(rng.integers(1, 4))
        values = rng.normal(size=(runs, tasks))
        out.append(values if rng.random() < 0.5 else np.round(values, 0))
    return out


@pytest.mark.parametrize("seed", [0, 1])
def test_iqm_equals_rliables(seed: int) -> None:
    for scores in _matrices(seed):
        assert iqm(scores) == metrics.aggregate_iqm(scores)


@pytest.mark.parametrize("seed", [0, 1])
def test_probability_of_improvement_equals_rliables(seed: int) -> None:
    matrices = _matrices(seed)
    rng = np.random.default_rng(seed + 100)
    compared = 0
    for x, y in zip(matrices[::2], matrices[1::2], strict=True):
        y = np.round(rng.normal(size=(y.shape[0], x.shape[1])), int(rng.integers(0, 2)))
        assert probability_of_improvement(x, y) == metrics.probability_of_improvement(x, y)
        compared += 1
    same = np.array([[1.0], [2.0], [2.0]])
    assert (
        probability_of_improvement(same, same)
        == 0.5
        == metrics.probability_of_improvement(same, same)
    )
    assert probability_of_improvement(same + 10, same) == 1.0
    assert compared == 20
