"""LBC, learning by cheating (supplement Table 2): a student on O_L taught by a teacher on O_E.

The teacher is a privileged expert-view policy: behaviour cloning of the expert
demonstrations (o_E, a), available in HOIL by construction. The student (the
learner's PPO policy, on O_L) is trained DAgger-style on its own states: every
rollout, the oracle reveals the expert view of *every* sample (LBC needs O_E
all along, so it runs only with an unlimited budget, and its query count says
so), the teacher labels them, and the student clones the aggregated labels.

PPO only collects the rollouts here: LBC's PPO learning rate is 0, so the
student's parameters move by the cloning step alone.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import torch
from gymnasium import spaces
from torch import nn

from hoil.algorithms.bc import behaviour_clone
from hoil.algorithms.buffers import FifoBuffer
from hoil.algorithms.core import LearnerContext, Method
from hoil.algorithms.nets import FrameEncoder, is_image, mlp
from hoil.algorithms.options import check_option_ranges
from hoil.algorithms.queries import Querier
from hoil.algorithms.rollout import RolloutBatch
from hoil.algorithms.training import fit_minibatches
from hoil.algorithms.weighting import ExpertViewScaler
from hoil.errors import BudgetError
from hoil.oracle import Budget


class ExpertViewPolicy(nn.Module):
    """The teacher: ``o_E -> action`` (mean action, or logits for discrete actions)."""

    def __init__(self, shape: tuple[int, ...], action_space: spaces.Space) -> None:
        super().__init__()
        self.discrete = isinstance(action_space, spaces.Discrete)
        n_out = int(action_space.n) if self.discrete else int(np.prod(action_space.shape))
        self.encoder: nn.Module = FrameEncoder(shape) if is_image(shape) else nn.Flatten()
        n_in = self.encoder.features if is_image(shape) else int(np.prod(shape))
        self.head = mlp([n_in, 256, 256, n_out], nn.ReLU)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.head(self.encoder(obs).float())

    @torch.no_grad()
    def act(self, obs: torch.Tensor) -> torch.Tensor:
        out = self(obs)
        return out.argmax(1) if self.discrete else out


@dataclass(frozen=True)
class LBCConfig:
    teacher_steps: int = 5_000
    """Minibatches of the teacher's cloning of the demonstrations."""
    student_steps: int = 200
    """Minibatches of student cloning after each rollout."""
    batch_size: int = 256
    learning_rate: float = 3e-4
    aggregate: int = 100_000
    """Latest labelled samples kept (DAgger's aggregated data set)."""

    def __post_init__(self) -> None:
        check_option_ranges(
            self,
            counts=("teacher_steps", "student_steps", "batch_size", "aggregate"),
            positive=("learning_rate",),
        )


class LBC(Method):
    """DAgger from an expert-view teacher, reading O_E of every sample."""

    name = "lbc"
    config_class = LBCConfig
    ppo_overrides: ClassVar[dict[str, Any]] = {"learning_rate": 0.0, "n_epochs": 1}
    unlimited_budget_only = True

    def __init__(self, config: LBCConfig | None = None) -> None:
        self.config = config or LBCConfig()
        self._metrics: dict[str, float] = {}

    def will_query(self, budget: Budget) -> bool:
        return budget.releases_any

    def setup(self, context: LearnerContext) -> None:
        super().setup(context)
        if not context.oracle.budget.unlimited:
            raise BudgetError(
                "lbc reads the expert view of every sample: run it with --budget-ratio inf"
            )
        demos = context.demonstrations
        shape = tuple(demos.observations.shape[1:])
        # the one expert-view standardisation every method uses (D_w1's, TPIL's, GAMA's)
        self.scaler = ExpertViewScaler(demos, context.evolving)
        self.teacher = ExpertViewPolicy(shape, context.action_space)
        self._fit_teacher(self.scaler(demos.observations), torch.as_tensor(demos.actions))
        self._labelled = FifoBuffer(self.config.aggregate, ("obs", "labels"))
        self.querier = Querier(
            "every", context.oracle, context.generator, context.unnormalize_learner_obs
        )

    def _fit_teacher(self, views: torch.Tensor, actions: torch.Tensor) -> None:
        """Clone the demonstrations' actions from their prepared expert views."""

        def loss_of(idx: torch.Tensor) -> torch.Tensor:
            out = self.teacher(views[idx])
            if self.teacher.discrete:
                return nn.functional.cross_entropy(out, actions[idx].long())
            return nn.functional.mse_loss(out, actions[idx].float())

        c = self.config
        optimizer = torch.optim.Adam(self.teacher.parameters(), lr=c.learning_rate)
        loss = fit_minibatches(
            optimizer, loss_of, len(views), c.batch_size, c.teacher_steps, self.context.generator
        )
        self._metrics["lbc/teacher_loss"] = float("nan") if loss is None else float(loss.detach())

    def on_rollout(self, batch: RolloutBatch) -> torch.Tensor:
        queried = self.querier.ask(batch)
        if queried is None or len(queried.picks) < len(batch.obs):
            raise BudgetError("lbc reads the expert view of every sample: the budget ran out")
        labels = self.teacher.act(self.scaler(queried.views)).numpy()
        raw = queried.raw_obs.reshape(len(labels), -1)
        labels = labels.reshape(len(labels), *self.context.action_space.shape)
        # float64 rows, as the aggregate has always held (the student clones float64 labels)
        self._labelled.add(obs=raw.astype(np.float64), labels=labels.astype(np.float64))
        data = self._labelled.arrays()
        obs = self.context.normalize_learner_obs(data["obs"])
        self._metrics["lbc/student_loss"] = behaviour_clone(
            self.context.policy,
            torch.as_tensor(obs, dtype=torch.float32),
            torch.as_tensor(data["labels"]),
            torch.ones(len(obs)),
            self.config.student_steps,
            self.config.batch_size,
            self.config.learning_rate,
            self.context.generator,
        )
        self._metrics["lbc/aggregated_samples"] = len(obs)
        return torch.zeros(len(batch.obs))

    def metrics(self) -> dict[str, float]:
        return dict(self._metrics)

    def state_dict(self) -> dict[str, Any]:
        return {"teacher": self.teacher.state_dict(), "labelled": self._labelled.state(),
                "metrics": dict(self._metrics)}  # fmt: skip

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.teacher.load_state_dict(state["teacher"])
        self._labelled.load(state["labelled"])
        self._metrics = dict(state["metrics"])
