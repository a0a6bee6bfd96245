"""Behaviour cloning: BC (alpha-weighted, on pi_1's O_L data) and the clone step others reuse.

:func:`behaviour_clone` maximises the weighted log-likelihood of demonstrated
actions under an SB3 actor-critic policy: the warm start of IWRE's pi_2 and
LBC's student update use it too.

BC (supplement Table 2) clones pi_1's learner-view evolving data with the
importance weights alpha of D_w1, so that the clone leans towards the expert's
part of pi_1's behaviour. It takes no env steps: the run evaluates it once.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from hoil.algorithms.core import LearnerContext, Method
from hoil.algorithms.options import check_option_ranges
from hoil.algorithms.rollout import RolloutBatch
from hoil.algorithms.training import fit_minibatches
from hoil.algorithms.weighting import WeightingConfig, pi1_alpha, pretrained_d1
from hoil.errors import HoilError


def behaviour_clone(
    policy: Any,
    obs: torch.Tensor,
    actions: torch.Tensor,
    weights: torch.Tensor,
    steps: int,
    batch_size: int,
    learning_rate: float,
    generator: torch.Generator,
    fit_log_std: bool = True,
) -> float:
    """``steps`` minibatches of weighted max-likelihood on ``(obs, actions)``; the last loss.

    ``obs``: ``(n, *O_L)`` normalised as the policy sees them; ``actions``:
    ``(n, *A)``; ``weights``: ``(n,)``. Only the actor's parameters move (the
    value head's loss is not part of it). ``fit_log_std=False`` leaves a Gaussian
    policy's state-independent ``log_std`` where it is: the clone takes the mean
    actions only, and keeps the spread it started with (a policy without one,
    e.g. a categorical one, is refused).
    """

    def loss_of(idx: torch.Tensor) -> torch.Tensor:
        _, log_prob, _ = policy.evaluate_actions(obs[idx], actions[idx])
        w = weights[idx]
        return -(w * log_prob).sum() / w.sum().clamp_min(1e-8)

    params = dict(policy.named_parameters())
    if not fit_log_std:
        if "log_std" not in params:
            raise HoilError("keeping the log std while cloning needs a Gaussian policy "
                            "(continuous actions)")  # fmt: skip
        del params["log_std"]
    optimizer = torch.optim.Adam(params.values(), lr=learning_rate)
    policy.set_training_mode(True)
    loss = fit_minibatches(optimizer, loss_of, len(obs), batch_size, steps, generator)
    policy.set_training_mode(False)
    return float("nan") if loss is None else float(loss.detach())


def clone_pi1(
    context: LearnerContext,
    weights: torch.Tensor,
    steps: int,
    batch_size: int,
    lr: float,
    fit_log_std: bool = True,
) -> float:
    """Weighted behaviour cloning of pi_1's learner-view (o_L, a) into ``context.policy``
    (BC itself, and IWRE's warm start of pi_2); returns the last loss.
    ``fit_log_std``: see :func:`behaviour_clone`."""
    obs = context.normalize_learner_obs(context.evolving.learner_observations)
    return behaviour_clone(
        context.policy,
        torch.as_tensor(np.asarray(obs), dtype=torch.float32),
        torch.as_tensor(context.evolving.actions),
        weights,
        steps,
        batch_size,
        lr,
        context.generator,
        fit_log_std,
    )


@dataclass(frozen=True)
class BCConfig:
    weighting: WeightingConfig = field(default_factory=WeightingConfig)
    """D_w1 and alpha (when ``weighted``)."""
    steps: int = 10_000
    """Minibatches of cloning."""
    batch_size: int = 256
    learning_rate: float = 3e-4
    weighted: bool = True
    """alpha-weighted (the paper's BC); ``False``: plain BC of pi_1."""

    def __post_init__(self) -> None:
        check_option_ranges(self, counts=("steps", "batch_size"), positive=("learning_rate",))


class BC(Method):
    """alpha-weighted behaviour cloning of pi_1's (o_L, a)."""

    name = "bc"
    config_class = BCConfig
    offline = True

    def __init__(self, config: BCConfig | None = None) -> None:
        self.config = config or BCConfig()
        self._metrics: dict[str, float] = {}

    def setup(self, context: LearnerContext) -> None:
        """D_w1 and alpha (weighted BC), or weight 1 per pi_1 sample."""
        super().setup(context)
        self._weights = torch.ones(len(context.evolving))
        if self.config.weighted:
            d1, stats = pretrained_d1(context.demonstrations, context.evolving,
                                      context.action_space, self.config.weighting,
                                      context.generator, context.reference)  # fmt: skip
            self._weights, alpha = pi1_alpha(d1, self.config.weighting)
            self._metrics.update({**stats, **alpha})

    def fit_policy(self, policy: Any, context: LearnerContext) -> dict[str, float]:
        """Clone pi_1 into the learner's policy (the run set the normaliser from pi_1's data)."""
        self._metrics["bc/loss"] = clone_pi1(
            context, self._weights, self.config.steps, self.config.batch_size,
            self.config.learning_rate,
        )  # fmt: skip
        return self.metrics()

    def metrics(self) -> dict[str, float]:
        return dict(self._metrics)

    def on_rollout(self, batch: RolloutBatch) -> torch.Tensor:
        raise AssertionError("BC takes no env steps; the run calls fit_policy")
