"""GAIL-Rand and IW-Rand: GAIL / IW plus random queries through the oracle (Table 2).

Each rollout, the learner spends the budget released so far on samples of that
rollout drawn uniformly at random (among those not revealed before). The oracle
reveals their expert views; D_w1 labels them, and those with ``D_w1 > 0.5`` join
D_w2's positives (a first-in first-out buffer of the latest 5,000, the paper's
size). They are the baselines that show what IWRE's query rule is worth.
"""

from __future__ import annotations

from collections import deque

import numpy as np
import torch

from hoil.algorithms.core import LearnerContext
from hoil.algorithms.discriminator import Samples
from hoil.algorithms.iw import IW
from hoil.algorithms.queries import Candidates, random_queries
from hoil.algorithms.rollout import RolloutBatch

QUERY_BUFFER = 5_000


class IWRand(IW):
    """IW + random queries labelled by D_w1."""

    name = "iw-rand"

    def setup(self, context: LearnerContext) -> None:
        self._queried: deque[tuple[np.ndarray, np.ndarray]] = deque(maxlen=QUERY_BUFFER)
        super().setup(context)

    def before_update(self, batch: RolloutBatch) -> None:
        oracle = self.context.oracle
        candidates = Candidates(batch.keys, oracle.is_revealed(batch.keys), np.zeros(0))
        picks = random_queries(candidates, oracle.remaining, self.context.generator)
        self._metrics["queries/asked_this_rollout"] = len(picks)
        if len(picks) == 0:
            return
        views = oracle.reveal(batch.keys[picks])
        actions = batch.actions[picks]
        expert_like = (self.d1.prob(views, actions) > 0.5).numpy()
        raw = self.context.unnormalize_learner_obs(batch.obs[picks].numpy())
        for obs, action in zip(raw[expert_like], actions.numpy()[expert_like], strict=True):
            self._queried.append((obs, action))
        self._metrics["queries/labelled_expert"] = float(expert_like.mean())

    def extra_positives(self) -> Samples | None:
        if not self._queried:
            return None
        obs = np.stack([o for o, _ in self._queried])
        actions = torch.as_tensor(np.stack([a for _, a in self._queried]))
        normed = torch.as_tensor(self.context.normalize_learner_obs(obs), dtype=torch.float32)
        return Samples(normed, actions, torch.ones(len(obs)))

    def state_dict(self) -> dict:
        return {**super().state_dict(), "queried": list(self._queried),
                "d1": self.d1.trainer.net.state_dict()}  # fmt: skip

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        self._queried.clear()
        self._queried.extend(state["queried"])
        self.d1.trainer.net.load_state_dict(state["d1"])


class GAILRand(IWRand):
    """GAIL + random queries labelled by D_w1 (pi_1's positives weigh 1)."""

    name = "gail-rand"
    uses_alpha = False
