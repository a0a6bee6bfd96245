"""IWRE: importance weighting with rejection (Cai et al., ICLR 2023; Algorithms 1 and 2).

Pretraining (Algorithm 1), in :meth:`IWRE.pretrain` and :meth:`IWRE.setup`:

1. D_w1 on (o_E, a): expert demonstrations against pi_1's expert views (Eq. 5).
2. g1 on (o_E, a) by the selective loss (Eq. 17) against D_w1's errors: it
   rejects the overlap O where D_w1 is unsure.
3. alpha (Eq. 8) and the three-way label (H/O/N) of every pi_1 sample.
4. Warm start: pi_2 by alpha-weighted behaviour cloning of pi_1's (o_L, a); g2 on
   pi_1's (o_L, a) with the labels of step 3; D_w2 is fitted against pi_2's first
   rollout before that rollout is rewarded.

Training (Algorithm 2), per rollout, in :meth:`IWRE.before_update` and GAIL's hook:

1. Query: the strategy (default rejection-guided: ``D_w2 > 0.5`` and ``g2 > 0.5``,
   highest ``D_w2 * g2`` first) picks samples within the budget released so far;
   the oracle reveals their expert views; D_w1 and g1 label them (H/O/N).
2. Queried samples labelled H join D_w2's positives (the latest 5,000), beside
   pi_1's alpha-weighted O_L samples; every 3rd rollout D_w2 is updated (Eq. 9).
3. All queried samples go to g2's buffer (5,000); each time it has filled with
   new samples, g2 gets 4 epochs of the selective loss on it.
4. The learner's reward is ``-log(1 - D_w2)`` scaled into [0, 1].

With ``importance_weights=False``, ``rejection=False``, ``warm_start=False`` and a
budget of 0, IWRE is GAIL, to the last digit (a test checks it).
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from hoil.algorithms.bc import clone_pi1
from hoil.algorithms.core import LearnerContext
from hoil.algorithms.discriminator import Samples
from hoil.algorithms.iw import IW, IWConfig
from hoil.algorithms.nets import ObsActDiscriminator, batched_logits
from hoil.algorithms.options import check_option_ranges
from hoil.algorithms.queried import QueriedPositives
from hoil.algorithms.queries import STRATEGIES, Candidates, get_strategy
from hoil.algorithms.rejection import H, three_way_labels
from hoil.algorithms.rejection import selective_loss as rejection_loss
from hoil.algorithms.rollout import RolloutBatch
from hoil.errors import HoilError, OptionError


@dataclass(frozen=True)
class IWREConfig(IWConfig):
    importance_weights: bool = True
    """alpha-weighted pi_1 positives (``False``: weight 1, as GAIL)."""
    rejection: bool = True
    """Train g1 and g2 (``False``: no rejection models)."""
    warm_start: bool = True
    """Behaviour-clone pi_2 from pi_1's learner view before training."""
    strategy: str = "rejection-guided"
    """Query strategy (:mod:`hoil.algorithms.queries`)."""
    coverage: float = 0.8
    """c of Eq. 19."""
    coverage_penalty: float = 1.0
    """lambda of Eq. 19."""
    rejection_pretrain_steps: int = 2_000
    """Minibatches of g1's pretraining and of g2's warm start."""
    rejection_image_pretrain_steps: int = 500
    """g1's pretraining on pixel expert views (Atari; see ``image_pretrain_steps``)."""
    buffer_size: int = 5_000
    """Queried samples kept (D_w2's queried positives and g2's buffer)."""
    rejection_epochs: int = 4
    """Passes of g2 over its buffer each time it has filled with new samples."""
    bc_steps: int = 2_000
    bc_batch_size: int = 256
    learning_rate: float = 3e-4

    def __post_init__(self) -> None:
        super().__post_init__()
        check_option_ranges(
            self,
            counts=("rejection_pretrain_steps", "rejection_image_pretrain_steps", "buffer_size",
                    "rejection_epochs", "bc_steps", "bc_batch_size"),
            positive=("learning_rate",),
            fractions=("coverage",),
            non_negative=("coverage_penalty",),
        )  # fmt: skip
        usable = sorted(set(STRATEGIES) - {"domain-confident"})  # it needs a domain classifier
        if self.strategy not in usable:
            raise OptionError(f"strategy must be one of {', '.join(usable)}, got {self.strategy!r}")


class IWRE(IW):
    """IWRE: D_w2 with alpha-weighted pi_1 positives and rejection-guided queries."""

    name = "iwre"
    config_class = IWREConfig
    config: IWREConfig

    def __init__(self, config: IWREConfig | None = None) -> None:
        super().__init__(config or IWREConfig())

    @property
    def uses_alpha(self) -> bool:  # type: ignore[override]
        return self.config.importance_weights

    def _can_query(self, context: LearnerContext) -> bool:
        """Whether this run will ever ask the oracle (a strategy and a budget above 0)."""
        return self.config.strategy != "none" and context.oracle.budget.allowed(2**62) > 0

    def _needs_d1(self, context: LearnerContext) -> bool:
        return self.config.importance_weights or self.config.rejection or self._can_query(context)

    # ------------------------------------------------------------ pretraining

    def pretrain(self, context: LearnerContext) -> None:
        size = self.config.buffer_size
        self._queried = QueriedPositives(size)
        self._g2_buffer: deque[tuple[np.ndarray, np.ndarray, int, float]] = deque(maxlen=size)
        self._new_in_g2_buffer = 0
        self.strategy = get_strategy(self.config.strategy)
        rejection_guided = self.config.strategy == "rejection-guided"
        if self._can_query(context) and rejection_guided and not self.config.rejection:
            raise HoilError(
                "iwre: rejection-guided queries need the rejection models; "
                "set rejection=true or choose another strategy"
            )
        self.d1 = None
        if not self._needs_d1(context):
            return
        super().pretrain(context)  # D_w1 (Eq. 5)
        if self.config.rejection:
            self.g1 = self._rejection_net(context.demonstrations.observations.shape[1:], context)
            pooled = Samples(
                torch.cat([self.d1.demonstrations.obs, self.d1.pi1.obs]),
                torch.cat([self.d1.demonstrations.actions, self.d1.pi1.actions.to(
                    self.d1.demonstrations.actions.dtype)]),
                torch.ones(len(self.d1.demonstrations) + len(self.d1.pi1)),
            )  # fmt: skip
            targets = torch.cat([torch.ones(len(self.d1.demonstrations)),
                                 torch.zeros(len(self.d1.pi1))])  # fmt: skip
            g1_steps = (self.config.rejection_image_pretrain_steps if self.d1.image
                        else self.config.rejection_pretrain_steps)  # fmt: skip
            self._metrics.update(
                self._fit_rejection(self.g1, self.d1.trainer.net, pooled, targets, None,
                                    steps=g1_steps, prefix="g1")
            )  # fmt: skip

    def _rejection_net(self, shape: tuple[int, ...], context: LearnerContext) -> Any:
        net = ObsActDiscriminator(shape, context.action_space, self.config.discriminator.hidden)
        optimizer = torch.optim.Adam(net.parameters(), lr=self.config.learning_rate)
        return net, optimizer

    def _fit_rejection(
        self,
        g: Any,
        d_net: torch.nn.Module,
        samples: Samples,
        targets: torch.Tensor,
        labels: torch.Tensor | None,
        steps: int,
        prefix: str,
    ) -> dict[str, float]:
        """``steps`` minibatches of Eq. 17 for the rejection model ``g`` (D fixed)."""
        net, optimizer = g
        d_logits = batched_logits(d_net, samples.obs, samples.actions)
        net.train()
        size = self.config.discriminator.batch_size
        loss = None
        for _ in range(steps):
            idx = torch.randint(len(samples), (size,), generator=self.context.generator)
            accept = torch.sigmoid(net(samples.obs[idx], samples.actions[idx]))
            loss = rejection_loss(
                d_logits[idx],
                accept,
                targets[idx],
                None if labels is None else labels[idx],
                self.config.coverage,
                self.config.coverage_penalty,
            )
            optimizer.zero_grad()
            loss.total.backward()
            optimizer.step()
        net.eval()
        if loss is None:
            return {}
        return {
            f"{prefix}/loss": float(loss.total.detach()),
            f"{prefix}/coverage": float(loss.coverage.detach()),
        }

    def _accept(self, g: Any, obs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        return torch.sigmoid(batched_logits(g[0], obs, actions))

    def setup(self, context: LearnerContext) -> None:
        started = time.monotonic()
        super().setup(context)  # pretrain, then D_w2 and pi_1's positives
        if self.config.rejection:
            self.g2 = self._rejection_net((context.learner_obs_dim,), context)
            labels = self._pi1_labels()
            self._metrics.update({f"pi1/share_{n}": float((labels == v).float().mean())
                                  for n, v in (("H", 1), ("O", 0), ("N", -1))})  # fmt: skip
            positives = self.positives()
            targets = (labels == H).float()
            self._metrics.update(
                self._fit_rejection(self.g2, self.d2.net, positives, targets, labels,
                                    steps=self.config.rejection_pretrain_steps, prefix="g2")
            )  # fmt: skip
        if self.config.warm_start:
            self._metrics["warm_start/bc_loss"] = clone_pi1(
                context, self._pi1_weights, self.config.bc_steps,
                self.config.bc_batch_size, self.config.learning_rate,
            )  # fmt: skip
        self._metrics["time/pretrain_s"] = round(time.monotonic() - started, 1)

    def _pi1_labels(self) -> torch.Tensor:
        """Three-way labels of pi_1's samples from D_w1 and g1 on their expert views."""
        d = torch.sigmoid(self.d1.logits(self.d1.pi1.obs, self.d1.pi1.actions))
        g = self._accept(self.g1, self.d1.pi1.obs, self.d1.pi1.actions)
        return three_way_labels(d, g)

    def expert_view_labels(self, views: np.ndarray, actions: torch.Tensor) -> torch.Tensor:
        """Three-way labels from D_w1 and g1 of raw expert views (diagnostics only;
        without rejection models every sample is accepted)."""
        prepared = self.d1.prepare(views)
        d1 = torch.sigmoid(self.d1.logits(prepared, actions))
        g1 = (
            self._accept(self.g1, prepared, actions)
            if self.config.rejection
            else torch.ones_like(d1)
        )
        return three_way_labels(d1, g1)

    def learner_view_labels(self, obs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """Three-way labels from D_w2 and g2 of normalised learner observations."""
        d2 = self.d2.prob(obs, actions)
        g2 = self._accept(self.g2, obs, actions) if self.config.rejection else torch.ones_like(d2)
        return three_way_labels(d2, g2)

    # ---------------------------------------------------------------- training

    def before_update(self, batch: RolloutBatch) -> None:
        oracle = self.context.oracle
        if self.config.strategy == "none" or oracle.remaining < 1:
            self._metrics["queries/asked_this_rollout"] = 0
            return
        d2 = self.d2.prob(batch.obs, batch.actions).numpy()
        g2 = None
        if self.config.rejection:
            g2 = self._accept(self.g2, batch.obs, batch.actions).numpy()
        candidates = Candidates(batch.keys, oracle.is_revealed(batch.keys), d2, g2)
        picks = self.strategy(candidates, oracle.remaining, self.context.generator)
        self._metrics["queries/asked_this_rollout"] = len(picks)
        if len(picks) == 0:
            return
        views = oracle.reveal(batch.keys[picks])
        actions = batch.actions[picks]
        prepared = self.d1.prepare(views)
        d1 = torch.sigmoid(self.d1.logits(prepared, actions))
        if self.config.rejection:
            g1 = self._accept(self.g1, prepared, actions)
        else:  # no rejection: every queried sample is accepted (H or N)
            g1 = torch.ones(len(picks))
        labels = three_way_labels(d1, g1).numpy()
        raw = self.context.unnormalize_learner_obs(batch.obs[picks].numpy())
        for obs, action, label, d in zip(raw, actions.numpy(), labels, d1.numpy(), strict=True):
            self._g2_buffer.append((obs, action, int(label), float(d > 0.5)))
        self._queried.add(raw[labels == H], actions.numpy()[labels == H])
        self._new_in_g2_buffer += len(picks)
        self._metrics["queries/labelled_H"] = float((labels == H).mean())
        if self.config.rejection and self._new_in_g2_buffer >= self.config.buffer_size:
            self._update_g2()

    def _update_g2(self) -> None:
        obs = np.stack([o for o, *_ in self._g2_buffer])
        samples = Samples(
            torch.as_tensor(self.context.normalize_learner_obs(obs), dtype=torch.float32),
            torch.as_tensor(np.stack([a for _, a, *_ in self._g2_buffer])),
            torch.ones(len(obs)),
        )
        labels = torch.tensor([label for *_, label, _ in self._g2_buffer])
        targets = torch.tensor([t for *_, t in self._g2_buffer])
        steps = self.config.rejection_epochs * -(-len(obs) // self.config.discriminator.batch_size)
        self._metrics.update(
            self._fit_rejection(self.g2, self.d2.net, samples, targets, labels, steps, "g2")
        )
        self._new_in_g2_buffer = 0

    def extra_positives(self) -> Samples | None:
        return self._queried.samples(self.context.normalize_learner_obs)

    # ----------------------------------------------------------------- state

    def state_dict(self) -> dict[str, Any]:
        state = {
            **super().state_dict(),
            "queried": self._queried.state(),
            "g2_buffer": list(self._g2_buffer),
            "new_in_g2_buffer": self._new_in_g2_buffer,
        }
        if self.config.rejection:
            state["g2"] = self.g2[0].state_dict()
            state["g2_optimizer"] = self.g2[1].state_dict()
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        super().load_state_dict(state)
        self._queried.load(state["queried"])
        self._g2_buffer.clear()
        self._g2_buffer.extend(state["g2_buffer"])
        self._new_in_g2_buffer = state["new_in_g2_buffer"]
        if self.config.rejection:
            self.g2[0].load_state_dict(state["g2"])
            self.g2[1].load_state_dict(state["g2_optimizer"])
