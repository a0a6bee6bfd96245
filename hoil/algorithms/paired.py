"""What TPIL and GAMA share: methods that bridge the two views with learned maps,
fitted on paired samples (pi_1's evolving data, then the queried ones).

Per rollout of the learner (:meth:`PairedViewMethod.on_rollout`):

1. The method scores the rollout's samples: an expert logit (the reward's source)
   and a domain score (how surely its domain classifier still tells that a
   sample comes from the learner's view).
2. The query strategy (default ``domain-confident``: domain > 0.5, least
   expert-like first) picks samples within the budget released so far; the
   oracle reveals their expert views and the pairs join a FIFO buffer.
3. Every ``update_every``-th rollout the method updates its networks on that
   rollout, the data and the pairs.
4. The reward, from the updated networks' expert logit, as the adversarial
   loop's (:mod:`hoil.algorithms.rewards`: the logit with absorbing states, or
   the paper's ``-log(1 - D)`` in [0, 1]).
"""

from __future__ import annotations

from abc import abstractmethod
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from hoil.algorithms.buffers import FifoBuffer
from hoil.algorithms.core import LearnerContext, Method
from hoil.algorithms.options import check_option_ranges
from hoil.algorithms.queries import STRATEGIES, Querier
from hoil.algorithms.rewards import AbsorbingState, RewardConfig, learned_reward, terminal_weight
from hoil.algorithms.rollout import RolloutBatch, current_obs
from hoil.algorithms.weighting import ExpertViewScaler
from hoil.errors import OptionError
from hoil.oracle import Budget


@dataclass(frozen=True)
class PairedViewConfig:
    learning_rate: float = 1e-3
    batch_size: int = 256
    """Samples per side in a minibatch."""
    epochs: int = 5
    """Passes over a rollout's samples per update."""
    pretrain_steps: int = 2_000
    """Minibatches of pretraining on the evolving data."""
    image_pretrain_steps: int = 500
    """The same with pixel expert views (Atari), whose CNN steps cost far more."""
    update_every: int = 3
    """Rollouts per update (3 = the paper's learner : discriminator = 3 : 1)."""
    buffer_size: int = 5_000
    """Queried pairs kept."""
    strategy: str = "domain-confident"
    reward: RewardConfig = field(default_factory=RewardConfig)
    """The learned reward (:mod:`hoil.algorithms.rewards`): ``reward.form=paper`` is the
    paper's ``-log(1 - D)`` in [0, 1], the default DAC's logit with absorbing states."""
    consistent_normalization: bool = True
    """As the adversarial loop's: the rollout normalised with the current statistics."""

    def __post_init__(self) -> None:
        check_option_ranges(
            self,
            counts=("batch_size", "epochs", "pretrain_steps", "image_pretrain_steps",
                    "update_every", "buffer_size"),
            positive=("learning_rate",),
        )  # fmt: skip
        usable = sorted(set(STRATEGIES) - {"rejection-guided"})  # it needs IWRE's g2
        if self.strategy not in usable:
            raise OptionError(f"strategy must be one of {', '.join(usable)}, got {self.strategy!r}")


class PairedViewMethod(Method):
    """The shared loop of TPIL and GAMA; subclasses define the networks."""

    config: Any

    def __init__(self, config: Any) -> None:
        self.config = config
        self.rollouts = 0
        self._metrics: dict[str, float] = {}

    def will_query(self, budget: Budget) -> bool:
        return self.config.strategy != "none" and budget.releases_any

    # ------------------------------------------------------------ subclasses

    @abstractmethod
    def build(self, context: LearnerContext) -> None:
        """Create the networks and optimisers."""

    @abstractmethod
    def train_step(self, learner_obs: torch.Tensor, learner_actions: torch.Tensor) -> dict:
        """One minibatch update against these learner samples (normalised O_L);
        returns the losses."""

    @abstractmethod
    def scores(self, obs: torch.Tensor, actions: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(expert logit (n,), domain probability (n,))`` of normalised learner samples."""

    @abstractmethod
    def nets_state(self) -> dict[str, Any]:
        """Networks and optimisers, for checkpoints."""

    @abstractmethod
    def load_nets_state(self, state: dict[str, Any]) -> None: ...

    # ----------------------------------------------------------------- setup

    def setup(self, context: LearnerContext) -> None:
        super().setup(context)
        self.querier = Querier(
            self.config.strategy, context.oracle, context.generator, context.unnormalize_learner_obs
        )
        # revealed (raw o_E, raw o_L, a): the expert views all came through the oracle
        self.pairs = FifoBuffer(self.config.buffer_size, ("views", "obs", "actions"))
        self.scaler = ExpertViewScaler(context.demonstrations, context.evolving)
        demos, evolving = context.demonstrations, context.evolving
        self.demo_views = self.scaler(demos.observations)
        self.demo_actions = torch.as_tensor(demos.actions)
        self.pi1_views = self.scaler(evolving.expert_observations)
        self.pi1_raw = evolving.learner_observations
        self.pi1_actions = torch.as_tensor(evolving.actions)
        # the expert logit's positives are the demonstrations: their absorbing rate
        ones = np.ones(len(demos))
        self.absorbing = AbsorbingState(
            terminal_weight(demos.episode_starts, demos.terminated, ones),
            float(len(demos)),
            memory=self.config.reward.termination_memory,
        )
        self.build(context)
        steps = (
            self.config.image_pretrain_steps if self.scaler.image else self.config.pretrain_steps
        )
        # pi_1's O_L samples stand in for the learner's
        losses = self.train_steps(steps, self.pi1_learner_obs(), self.pi1_actions)
        self._metrics.update({f"pretrain/{k}": v for k, v in losses.items()})

    def train_steps(self, steps: int, obs: torch.Tensor, actions: torch.Tensor) -> dict:
        """``steps`` of :meth:`train_step`; the last one's losses (none if no step)."""
        losses: dict[str, float] = {}
        for _ in range(steps):
            losses = self.train_step(obs, actions)
        return losses

    def pi1_learner_obs(self) -> torch.Tensor:
        """pi_1's learner views, normalised with the policy's current statistics."""
        return torch.as_tensor(
            self.context.normalize_learner_obs(self.pi1_raw), dtype=torch.float32
        )

    def randint(self, n: int, size: int | None = None) -> torch.Tensor:
        return torch.randint(n, (size or self.config.batch_size,), generator=self.context.generator)

    def paired_batch(self) -> tuple[torch.Tensor, torch.Tensor]:
        """A minibatch of paired ``(prepared o_E, normalised o_L)``: from pi_1's
        evolving data, and half from the queried pairs once there are some."""
        size = self.config.batch_size
        n_queried = size // 2 if len(self.pairs) else 0
        idx = self.randint(len(self.pi1_raw), size - n_queried)
        views, raw = self.pi1_views[idx], self.pi1_raw[idx.numpy()]
        if n_queried:
            q = self.pairs.take(self.randint(len(self.pairs), n_queried).numpy())
            views = torch.cat([views, self.scaler(q["views"]).to(views.dtype)])
            raw = np.concatenate([raw, q["obs"]])
        obs = torch.as_tensor(self.context.normalize_learner_obs(raw), dtype=torch.float32)
        return views, obs

    # -------------------------------------------------------------- training

    def query(self, batch: RolloutBatch, obs: torch.Tensor) -> None:
        if not self.querier.can_ask():
            self._metrics["queries/asked_this_rollout"] = 0
            return
        expert_logit, domain = self.scores(obs, batch.actions)
        d = torch.sigmoid(expert_logit).numpy()
        queried = self.querier.ask(batch, d, None, domain.numpy())
        self._metrics["queries/asked_this_rollout"] = 0 if queried is None else len(queried.picks)
        self._metrics["queries/candidates"] = float((domain > 0.5).float().mean())
        if queried is not None:
            self.pairs.add(
                views=queried.views, obs=queried.raw_obs, actions=queried.actions.numpy()
            )

    def on_rollout(self, batch: RolloutBatch) -> torch.Tensor:
        c = self.config
        obs = current_obs(batch, self.context.normalize_learner_obs) if (
            c.consistent_normalization
        ) else batch.obs  # fmt: skip
        self.query(batch, obs)
        if self.rollouts % c.update_every == 0:
            steps = c.epochs * -(-len(obs) // c.batch_size)
            self._metrics.update(self.train_steps(steps, obs, batch.actions))
        self.rollouts += 1
        expert_logit, domain = self.scores(obs, batch.actions)
        self._metrics["disc/d_learner_mean"] = float(torch.sigmoid(expert_logit).mean())
        self._metrics["domain/learner_recognised"] = float((domain > 0.5).float().mean())
        self.absorbing.observe(batch.terminated)
        terminated = None if batch.terminated is None else torch.as_tensor(batch.terminated)
        rewards = learned_reward(expert_logit, terminated, self.absorbing.logit, c.reward.form,
                                 self.context.gamma, c.reward.clip)  # fmt: skip
        self._metrics["reward/mean"] = float(rewards.mean())
        self._metrics["reward/absorbing_logit"] = self.absorbing.logit
        return rewards

    def metrics(self) -> dict[str, float]:
        return dict(self._metrics)

    def state_dict(self) -> dict[str, Any]:
        return {"rollouts": self.rollouts, "metrics": dict(self._metrics),
                "pairs": self.pairs.state(), "nets": self.nets_state(),
                "absorbing": self.absorbing.state_dict()}  # fmt: skip

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.rollouts = state["rollouts"]
        self._metrics = dict(state["metrics"])
        self.pairs.load(state["pairs"])
        self.load_nets_state(state["nets"])
        self.absorbing.load_state_dict(state["absorbing"])
