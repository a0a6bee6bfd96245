"""A map from the expert's view into the learner's, fitted on pi_1's paired samples.

D_w2 learns "expert" from pi_1's learner views (weighted) and the few queried H
samples, so it cannot reward what lies beyond pi_1's support. The demonstrations
do lie there, but in O_E. pi_1's evolving data holds both views of the same steps,
so a regression ``(o_E, a) -> o_L`` fitted on it can carry the demonstrations
into O_L (``AdversarialConfig.mapped_demonstrations``): useful where the map
carries over from pi_1's states to the expert's. ``benchmarks/view_map_probe.py``
measures that per split (``benchmarks/results/view-map-<split>.md``): on Hopper the
expert's learner view is predicted with R^2 0.50-0.88 from a window of 16 steps,
on Walker2d -0.57-0.73, on Swimmer's motor angle -4.0 and on Reacher worse still.

The input is a window of the last ``window`` expert views and actions within the
episode (newest first; the episode's first step repeated before its start), since
one frame of velocities does not tell an angle that a few frames do. The data
are standardised per feature; the targets are standardised for the fit and
returned in raw learner-view units. Vector expert views only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from hoil.algorithms.options import check_option_ranges
from hoil.algorithms.training import fit_minibatches


@dataclass(frozen=True)
class ViewMapConfig:
    window: int = 16
    """Steps of expert views and actions the map reads (the probe's best on Hopper)."""
    hidden: int = 256
    """Width of the map's two tanh layers."""
    steps: int = 3_000
    """Adam steps of the fit."""
    batch_size: int = 256
    learning_rate: float = 1e-3

    def __post_init__(self) -> None:
        check_option_ranges(self, counts=("window", "hidden", "steps", "batch_size"),
                            positive=("learning_rate",))  # fmt: skip


def windowed(
    views: np.ndarray, actions: np.ndarray, episode_starts: np.ndarray, window: int
) -> np.ndarray:
    """The map's input ``(n, window * (dE + dA))`` of expert views ``(n, dE)`` and
    actions ``(n, dA)`` (or ``(n,)``), episodes at offsets ``episode_starts``
    ``(episodes + 1,)``: each step's last ``window`` steps, newest first."""
    views = views.reshape(len(views), -1)
    actions = np.asarray(actions, dtype=np.float32).reshape(len(actions), -1)
    steps = np.arange(len(views))
    first = np.repeat(episode_starts[:-1], np.diff(episode_starts))  # each step's episode start
    both = np.concatenate([views, actions], 1)
    lagged = [both[np.maximum(steps - lag, first)] for lag in range(window)]
    return np.concatenate(lagged, 1).astype(np.float32)


class ViewMap:
    """``(o_E window, a window) -> o_L``: fitted once by :meth:`fit`, applied by ``()``."""

    def __init__(self, config: ViewMapConfig, generator: torch.Generator) -> None:
        self.config = config
        self.generator = generator
        self.net: nn.Module | None = None
        self._x: tuple[np.ndarray, np.ndarray] | None = None
        self._y: tuple[np.ndarray, np.ndarray] | None = None

    def fit(
        self,
        views: np.ndarray,
        actions: np.ndarray,
        episode_starts: np.ndarray,
        learner_obs: np.ndarray,
    ) -> dict[str, float]:
        """Fit on paired samples: expert views ``(n, dE)``, actions, episode offsets and
        the learner views ``(n, dL)`` of the same steps. Returns ``view_map/`` numbers:
        the last minibatch loss (standardised units) and the R^2 on the fitted data."""
        c = self.config
        inputs = windowed(views, actions, episode_starts, c.window)
        targets = learner_obs.reshape(len(learner_obs), -1).astype(np.float32)
        self._x = (inputs.mean(0), inputs.std(0) + 1e-6)
        self._y = (targets.mean(0), targets.std(0) + 1e-6)
        x = torch.as_tensor((inputs - self._x[0]) / self._x[1])
        y = torch.as_tensor((targets - self._y[0]) / self._y[1])
        self.net = nn.Sequential(nn.Linear(x.shape[1], c.hidden), nn.Tanh(),
                                 nn.Linear(c.hidden, c.hidden), nn.Tanh(),
                                 nn.Linear(c.hidden, y.shape[1]))  # fmt: skip
        optimizer = torch.optim.Adam(self.net.parameters(), lr=c.learning_rate)
        net = self.net

        def loss_of(idx: torch.Tensor) -> torch.Tensor:
            return ((net(x[idx]) - y[idx]) ** 2).mean()

        last = fit_minibatches(optimizer, loss_of, len(x), c.batch_size, c.steps, self.generator)
        fitted = self._apply(inputs)
        return {
            "view_map/loss": float("nan") if last is None else float(last.detach()),
            "view_map/r2_fitted": float(r_squared(fitted, targets).mean()),
        }

    def __call__(
        self, views: np.ndarray, actions: np.ndarray, episode_starts: np.ndarray
    ) -> np.ndarray:
        """Learner views ``(n, dL)`` (raw units) of expert views ``(n, dE)`` and actions."""
        return self._apply(windowed(views, actions, episode_starts, self.config.window))

    def _apply(self, inputs: np.ndarray) -> np.ndarray:
        if self.net is None or self._x is None or self._y is None:
            raise RuntimeError("ViewMap.fit must run before the map is applied")
        with torch.no_grad():
            out = self.net(torch.as_tensor((inputs - self._x[0]) / self._x[1])).numpy()
        return (out * self._y[1] + self._y[0]).astype(np.float32)


def r_squared(predicted: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """``(d,)``: 1 - residual / total sum of squares per feature (0: the data's own
    mean; below 0: worse than it)."""
    total = ((truth - truth.mean(0)) ** 2).sum(0)
    return 1.0 - ((predicted - truth) ** 2).sum(0) / np.maximum(total, 1e-12)
