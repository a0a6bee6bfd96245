"""The FIFO buffer keeps what a deque of rows would, oldest first, through checkpoints."""

from __future__ import annotations

from collections import deque

import numpy as np
import pytest

from hoil.algorithms.buffers import FifoBuffer


def test_rows_match_a_deque_of_rows_through_wraps_and_checkpoints() -> None:
    rng = np.random.default_rng(0)
    buffer = FifoBuffer(7, ("obs", "label"))
    rows: deque[tuple[np.ndarray, int]] = deque(maxlen=7)
    for k in (0, 3, 5, 1, 9, 7, 2, 4):  # empty adds, wraps, adds larger than the capacity
        obs, label = rng.normal(size=(k, 2)), rng.integers(0, 9, size=k)
        buffer.add(obs=obs, label=label)
        rows.extend(zip(obs, label, strict=True))
        held = buffer.arrays()
        assert len(buffer) == len(rows)
        np.testing.assert_array_equal(held["obs"], np.array([o for o, _ in rows]).reshape(-1, 2))
        np.testing.assert_array_equal(held["label"], [lab for _, lab in rows])
        idx = rng.integers(0, max(len(buffer), 1), size=5 if len(buffer) else 0)
        np.testing.assert_array_equal(buffer.take(idx)["obs"], held["obs"][idx])
        restored = FifoBuffer(7, ("obs", "label"))
        restored.load(buffer.state())
        for name in held:
            np.testing.assert_array_equal(restored.arrays()[name], held[name])
        buffer = restored  # go on from the restored copy
    assert held["obs"].dtype == np.float64 and held["label"].dtype == np.int64


def test_empty_buffer_and_refusals() -> None:
    buffer = FifoBuffer(3, ("obs", "label"))
    assert len(buffer) == 0 and buffer.arrays() == {} and buffer.state() == {}
    buffer.load({})
    assert len(buffer) == 0
    with pytest.raises(ValueError, match="fields"):
        buffer.add(obs=np.zeros((1, 2)))
    with pytest.raises(ValueError, match="unequal"):
        buffer.add(obs=np.zeros((2, 2)), label=np.zeros(1))
    buffer.add(obs=np.zeros((1, 2), np.float32), label=np.zeros(1, np.int64))
    with pytest.raises(ValueError, match="do not fit"):
        buffer.add(obs=np.zeros((1, 3), np.float32), label=np.zeros(1, np.int64))
    with pytest.raises(ValueError, match="do not fit"):  # float64 into float32 would round
        buffer.add(obs=np.zeros((1, 2)), label=np.zeros(1, np.int64))
    with pytest.raises(IndexError):
        buffer.take(np.array([1]))
    with pytest.raises(ValueError, match="capacity"):
        FifoBuffer(0, ("obs",))
