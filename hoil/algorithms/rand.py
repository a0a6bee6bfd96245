"""GAIL-Rand and IW-Rand: GAIL / IW plus random queries through the oracle (Table 2).

Each rollout, the learner spends the budget released so far on samples of that
rollout drawn uniformly at random (among those not revealed before). The oracle
reveals their expert views; D_w1 labels them, and those with ``D_w1 > 0.5`` join
D_w2's positives (a first-in first-out buffer of the latest 5,000, the paper's
size). They are the baselines that show what IWRE's query rule is worth.
"""

from __future__ import annotations

import numpy as np

from hoil.algorithms.core import LearnerContext
from hoil.algorithms.discriminator import Samples
from hoil.algorithms.iw import IW
from hoil.algorithms.queried import QueriedPositives
from hoil.algorithms.queries import Candidates, random_queries
from hoil.algorithms.rollout import RolloutBatch

QUERY_BUFFER = 5_000


class IWRand(IW):
    """IW + random queries labelled by D_w1."""

    name = "iw-rand"

    def setup(self, context: LearnerContext) -> None:
        self._queried = QueriedPositives(QUERY_BUFFER)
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
        self._queried.add(raw[expert_like], actions.numpy()[expert_like])
        self._metrics["queries/labelled_expert"] = float(expert_like.mean())

    def extra_positives(self) -> Samples | None:
        return self._queried.samples(self.context.normalize_learner_obs)

    def state_dict(self) -> dict:
        return {**super().state_dict(), "queried": self._queried.state(),
                "d1": self.d1.trainer.net.state_dict()}  # fmt: skip

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        self._queried.load(state["queried"])
        self.d1.trainer.net.load_state_dict(state["d1"])


class GAILRand(IWRand):
    """GAIL + random queries labelled by D_w1 (pi_1's positives weigh 1)."""

    name = "gail-rand"
    uses_alpha = False
