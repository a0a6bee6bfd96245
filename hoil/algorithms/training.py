"""Gradient steps: one optimiser step on a loss, and ``steps`` of them on random minibatches.

:func:`fit_minibatches` is the loop of the rejection models (Eq. 17), behaviour
cloning and LBC's teacher: each step draws its minibatch's indices from the run's
generator, then takes one optimiser step on the loss of those samples.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

import torch

LossT = TypeVar("LossT")


def descend(optimizer: torch.optim.Optimizer, loss: torch.Tensor) -> None:
    """One step of ``optimizer`` down the gradient of the scalar ``loss``."""
    optimizer.zero_grad()
    loss.backward()
    optimizer.step()


def fit_minibatches(
    optimizer: torch.optim.Optimizer,
    loss_of: Callable[[torch.Tensor], LossT],
    n: int,
    batch_size: int,
    steps: int,
    generator: torch.Generator,
) -> LossT | None:
    """``steps`` optimiser steps, each on ``loss_of(idx)`` with ``idx (batch_size,)``
    drawn uniformly (with replacement) from ``0 .. n - 1`` by ``generator``.

    ``loss_of`` returns the scalar to minimise, or a tuple whose first item it is
    (e.g. :class:`~hoil.algorithms.rejection.RejectionLoss`). Returns the last
    step's ``loss_of`` (``None`` when ``steps`` is 0).
    """
    last = None
    for _ in range(steps):
        idx = torch.randint(n, (batch_size,), generator=generator)
        last = loss_of(idx)
        descend(optimizer, last[0] if isinstance(last, tuple) else last)  # type: ignore[arg-type]
    return last
