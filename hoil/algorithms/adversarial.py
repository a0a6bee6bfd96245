"""The adversarial loop: GAIL, IW, GAIL-Rand, IW-Rand and IWRE as settings of one method.

One learner-view discriminator D_w2 on ``(o_L, a)`` tells positives from the
learner's own samples; the learner's reward is D_w2's logit with DAC's absorbing
states (or the paper's ``-log(1 - D_w2)`` in [0, 1]: ``reward.form=paper``; see
:mod:`hoil.algorithms.rewards`). What the five methods of the paper's comparison differ in are the
switches of :class:`AdversarialConfig`:

============  ==================  =========  ==========  ==================
preset        importance_weights  rejection  warm_start  strategy
============  ==================  =========  ==========  ==================
gail          no                  no         no          none
iw            yes                 no         no          none
gail-rand     no                  no         no          random
iw-rand       yes                 no         no          random
iwre          yes                 yes        yes         rejection-guided
============  ==================  =========  ==========  ==================

and ``gail-homogeneous`` is ``gail`` with the demonstrations as positives (on a
``.full`` split, where both views are the full observation); ``iwre-fill`` is
``iwre`` with the strategy ``rejection-guided-fill`` (the budget binds).

Setup, Algorithm 1 (:meth:`Adversarial.setup`):

1. D_w1 on ``(o_E, a)``: demonstrations against pi_1's expert views (Eq. 5),
   when anything needs it (weights, rejection, queries).
2. g1 by the selective loss (Eq. 17) against D_w1 (rejection only).
3. D_w2; pi_1's ``(o_L, a)`` as its positives, weighted by alpha (Eq. 8) or 1;
   warm-started on them against pi_1's samples unweighted (``d2_warm_start_steps``).
   With ``mapped_demonstrations`` (an option) the demonstrations, carried into O_L
   by a map fitted on pi_1's paired samples (:mod:`hoil.algorithms.view_map`),
   join the positives.
4. g2 warm-started on pi_1's ``(o_L, a)`` with their three-way labels (rejection),
   reading the warm-started D_w2.
5. pi_2 warm-started by weighted behaviour cloning of pi_1 (warm start).

Each rollout, Algorithm 2 (:meth:`Adversarial.on_rollout`):

1. Query: the strategy picks samples within the budget released so far; D_w1
   (and g1) label their revealed expert views H/O/N; H samples join D_w2's
   positives, every queried sample joins g2's buffer. With ``d1_online`` D_w1
   and g1 also learn from the revealed views, and with ``queried_weights =
   "importance"`` every held queried sample is a positive, importance-weighted
   (options; :mod:`hoil.algorithms.online_expert_view`).
2. Every ``update_every``-th rollout, D_w2 is updated (Eq. 9).
3. The rollout's rewards from D_w2 (and its absorbing state's logit).

With ``importance_weights=False``, ``rejection=False``, ``warm_start=False``
and a budget of 0 this is GAIL to the last digit (a test checks it).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import torch

from hoil.algorithms.bc import clone_pi1
from hoil.algorithms.buffers import FifoBuffer
from hoil.algorithms.core import LearnerContext, Method
from hoil.algorithms.discriminator import DiscriminatorConfig, DiscriminatorTrainer, Samples
from hoil.algorithms.nets import ObsActDiscriminator, is_image
from hoil.algorithms.online_expert_view import OnlineExpertView
from hoil.algorithms.options import check_option_ranges
from hoil.algorithms.queries import REJECTION_STRATEGIES, STRATEGIES, Querier, latent_candidates
from hoil.algorithms.rejection import H, Labeller, RejectionModel, three_way_labels
from hoil.algorithms.rewards import AbsorbingState, RewardConfig, learned_reward, terminal_weight
from hoil.algorithms.rollout import RolloutBatch, current_obs
from hoil.algorithms.training import fit_minibatches
from hoil.algorithms.view_map import ViewMap, ViewMapConfig
from hoil.algorithms.weighting import (
    ExpertViewDiscriminator,
    WeightingConfig,
    fit_g1,
    pi1_alpha,
    pretrained_d1,
)
from hoil.errors import HoilError, OptionError
from hoil.oracle import Budget

POSITIVES = ("pi1", "demonstrations")
QUERIED_WEIGHTS = ("threshold", "importance")


@dataclass(frozen=True)
class AdversarialConfig:
    """Every setting of the adversarial loop; the presets (:data:`PRESETS`) set the switches."""

    discriminator: DiscriminatorConfig = field(
        default_factory=lambda: DiscriminatorConfig(gradient_penalty=10.0)
    )
    """D_w2 (and the rejection models' network sizes and batch size); a gradient
    penalty of 10 (DAC's) by default, 0 to turn it off."""
    update_every: int = 3
    """Rollouts per D_w2 update (3 = the paper's 3 : 1)."""
    weighting: WeightingConfig = field(default_factory=WeightingConfig)
    """D_w1 and alpha."""
    importance_weights: bool = True
    """alpha-weighted pi_1 positives (``False``: weight 1, as GAIL)."""
    rejection: bool = True
    """Train g1 and g2 (``False``: no rejection models; queried samples are H when
    D_w1 > 0.5)."""
    warm_start: bool = True
    """Behaviour-clone pi_2 from pi_1's learner view before training."""
    warm_start_keeps_std: bool = False
    """The warm start clones pi_1's mean actions only and leaves pi_2's log std at its
    initial value (``log_std_init``), so that PPO explores from pi_1's actions as
    widely as an unwarmed learner does from its random ones. ``False``: the clone
    fits the log std too (max-likelihood shrinks it to pi_1's residual spread, about
    half the initial one on Hopper). Continuous actions only."""
    strategy: str = "rejection-guided"
    """Query strategy (:mod:`hoil.algorithms.queries`; ``none``: never query)."""
    positives: str = "pi1"
    """D_w2's positives: pi_1's learner view (HOIL), or ``demonstrations`` (homogeneous
    GAIL, on a split whose views are the same)."""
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
    """The rejection models' and the warm start's step size."""
    reward: RewardConfig = field(default_factory=RewardConfig)
    """The learned reward (:mod:`hoil.algorithms.rewards`): ``reward.form=paper`` is the
    paper's ``-log(1 - D)`` in [0, 1], the default DAC's logit with absorbing states."""
    d2_warm_start_steps: int = 500
    """Minibatches of D_w2's warm start before training (and before g2's, which reads
    D_w2): its positives (pi_1, alpha-weighted where weighted) against pi_1's samples
    unweighted, so that it starts at ``alpha / (1 + alpha)`` (IW) or 0.5 (GAIL) on
    pi_1's support; the supplement pretrains D_w2 for every method. 0: none."""
    d2_selective_update: bool = False
    """Also update D_w2 by the selective risk of Eq. 17 on the queried samples each
    time g2 is updated (Algorithm 2's "update D_w2 and g2 by Eq. 17"): their labels
    from D_w1 (expert or not), each weighed by g2's acceptance, so the overlap
    region O counts little. Off by default until measured (rejection only)."""
    queried_share: float | None = None
    """The share of D_w2's positive weight that the queried H samples carry together,
    each the same (in (0, 1)). ``None``: each weighs 1, as a pi_1 sample does before
    alpha (the paper's Eq. 9: their share is their count's, at most ``buffer_size``
    against pi_1's samples). A share fixes how much the latent demonstrations, the
    only expert-only samples the learner has, count however few they are."""
    d1_online: bool = False
    """Keep D_w1 (and g1) learning from the revealed expert views: each time
    ``buffer_size`` new queried samples have arrived, D_w1 takes one update on the
    demonstrations against the held revealed views and as many of its own
    negatives, g1 is refitted to it, and every held queried sample is labelled
    again (:mod:`hoil.algorithms.online_expert_view`). ``False``: the paper's D_w1,
    fixed after its pretraining. Only for methods that query."""
    queried_weights: str = "threshold"
    """How the queried samples join D_w2's positives: ``threshold`` (the paper) the
    ones labelled H, each weighing 1; ``importance`` (needs ``d1_online``) every held
    queried sample, weighed by ``exp(logit D_w1)`` of its revealed view under the
    updated D_w1, normalised and clipped as alpha (``weighting.clip``,
    ``weighting.clip_rule``): the learner's own samples weighed towards the expert's
    density, as alpha weighs pi_1's, where a threshold at 0.5 keeps next to none.
    ``queried_share`` then sets their weight together, as for H."""
    consistent_normalization: bool = True
    """D_w2 sees the rollout's observations normalised with the statistics its
    positives are normalised with (the current ones); ``False``: as the policy saw
    them, each step's own statistics (the earlier behaviour)."""
    mapped_demonstrations: float | None = None
    """The share of D_w2's positive weight that the demonstrations carry together,
    carried into O_L by a map ``(o_E, a) -> o_L`` fitted on pi_1's paired samples at
    setup (:mod:`hoil.algorithms.view_map`), each the same (in (0, 1)). ``None``:
    none, the paper's positives (pi_1's and the queried H samples). Vector expert
    views only; for every method with pi_1's positives."""
    view_map: ViewMapConfig = field(default_factory=ViewMapConfig)
    """The map of ``mapped_demonstrations``."""

    def __post_init__(self) -> None:
        check_option_ranges(
            self,
            counts=("update_every", "rejection_pretrain_steps", "rejection_image_pretrain_steps",
                    "buffer_size", "rejection_epochs", "bc_steps", "bc_batch_size"),
            non_negative=("coverage_penalty",),
            positive=("learning_rate",),
            fractions=("coverage",),
        )  # fmt: skip
        usable = sorted(set(STRATEGIES) - {"domain-confident"})  # it needs a domain classifier
        if self.strategy not in usable:
            raise OptionError(f"strategy must be one of {', '.join(usable)}, got {self.strategy!r}")
        for name in ("queried_share", "mapped_demonstrations"):
            share = getattr(self, name)
            if share is not None and not (
                isinstance(share, int | float) and not isinstance(share, bool) and 0 < share < 1
            ):
                raise OptionError(f"{name} must be a number in (0, 1) or none, got {share!r}")
        steps = self.d2_warm_start_steps
        if isinstance(steps, bool) or not isinstance(steps, int) or steps < 0:
            raise OptionError(f"d2_warm_start_steps must be an integer >= 0, got {steps!r}")
        if self.queried_weights not in QUERIED_WEIGHTS:
            raise OptionError(f"queried_weights must be one of {', '.join(QUERIED_WEIGHTS)}, "
                              f"got {self.queried_weights!r}")  # fmt: skip
        if self.queried_weights == "importance" and not self.d1_online:
            raise OptionError("queried_weights=importance weighs by the updated D_w1: "
                              "it needs d1_online=true")  # fmt: skip
        if self.warm_start_keeps_std and not self.warm_start:
            raise OptionError("warm_start_keeps_std is a setting of the warm start: "
                              "it needs warm_start=true")  # fmt: skip
        if self.d1_online and self.strategy == "none":
            raise OptionError("d1_online learns from revealed views: it needs a query strategy")
        if self.positives not in POSITIVES:
            raise OptionError(
                f"positives must be one of {', '.join(POSITIVES)}, got {self.positives!r}"
            )
        if self.positives == "demonstrations" and (
            self.importance_weights
            or self.rejection
            or self.warm_start
            or self.strategy != "none"
            or self.mapped_demonstrations is not None
        ):
            raise OptionError(
                "positives=demonstrations is homogeneous GAIL: it takes no importance "
                "weights, rejection, warm start, queries or mapped demonstrations"
            )


_GAIL = AdversarialConfig(importance_weights=False, rejection=False, warm_start=False,
                          strategy="none")  # fmt: skip
PRESETS: dict[str, AdversarialConfig] = {
    "gail": _GAIL,
    "iw": replace(_GAIL, importance_weights=True),
    "gail-rand": replace(_GAIL, strategy="random"),
    "iw-rand": replace(_GAIL, importance_weights=True, strategy="random"),
    "iwre": AdversarialConfig(),
    "gail-homogeneous": replace(_GAIL, positives="demonstrations"),
    "iwre-fill": AdversarialConfig(strategy="rejection-guided-fill"),
}
"""The registered adversarial methods, as settings of :class:`AdversarialConfig`;
``iwre-fill`` is IWRE spending the rest of the released budget (a variant, not one of
the paper's methods: see :data:`hoil.algorithms.registry.PAPER_METHODS`)."""


class Adversarial(Method):
    """The adversarial loop (see the module docstring); ``name`` is the preset's."""

    config_class = AdversarialConfig

    def __init__(self, config: AdversarialConfig | None = None, name: str = "iwre") -> None:
        self.config = config or PRESETS[name]
        self.name = name  # type: ignore[misc]
        self.rollouts = 0
        self._metrics: dict[str, float] = {}
        self.d1: ExpertViewDiscriminator | None = None
        self.g1: RejectionModel | None = None
        self.labeller: Labeller | None = None
        self.g2: RejectionModel | None = None
        self.online: OnlineExpertView | None = None

    @property
    def homogeneous_only(self) -> bool:  # type: ignore[override]
        return self.config.positives == "demonstrations"

    def will_query(self, budget: Budget) -> bool:
        """Whether it ever asks the oracle under ``budget`` (a strategy, a budget above 0)."""
        return self.config.strategy != "none" and budget.releases_any

    def offers_hon_labels(self, budget: Budget) -> bool:
        """Whether it has D_w1 under ``budget`` (weights, rejection, or queries it will
        make), and so H/O/N labels for the diagnostics."""
        c = self.config
        needs_d1 = c.importance_weights or c.rejection or self.will_query(budget)
        return c.positives == "pi1" and needs_d1

    # ------------------------------------------------------ Algorithm 1: setup

    def setup(self, context: LearnerContext) -> None:
        started = time.monotonic()
        super().setup(context)
        c = self.config
        self.querier = Querier(
            c.strategy, context.oracle, context.generator, context.unnormalize_learner_obs
        )
        if (
            self.will_query(context.oracle.budget)
            and c.strategy in REJECTION_STRATEGIES
            and (not c.rejection)
        ):
            raise HoilError(
                f"{self.name}: {c.strategy} queries need the rejection models; "
                "set rejection=true or choose another strategy"
            )
        if c.warm_start and c.warm_start_keeps_std and not hasattr(context.policy, "log_std"):
            raise HoilError(f"{self.name}: warm_start_keeps_std needs a Gaussian policy "
                            "(continuous actions)")  # fmt: skip
        # raw o_L: each use normalises them with the policy's current statistics
        self._queried = FifoBuffer(c.buffer_size, ("obs", "actions"))  # H: D_w2's positives
        self._g2_buffer = FifoBuffer(c.buffer_size, ("obs", "actions", "labels", "targets"))
        self._new_in_g2_buffer = 0
        if self.offers_hon_labels(context.oracle.budget):
            self.d1 = self._fit_d1(context)  # 1. D_w1 (Eq. 5)
            if c.rejection:
                self.g1 = self._fit_g1(context, self.d1)  # 2. g1 (Eq. 17)
            self.labeller = Labeller(self.d1, self.g1)
            if c.d1_online and self.will_query(context.oracle.budget):
                self.online = OnlineExpertView(self.labeller, c.buffer_size, c.rejection_epochs,
                                               context.generator)  # fmt: skip
        net = ObsActDiscriminator(context.learner_obs_dim, context.action_space,
                                  c.discriminator.hidden)  # fmt: skip
        self.d2 = DiscriminatorTrainer(net, c.discriminator, context.generator)  # 3. D_w2
        self._positive_obs_raw, actions, self._positive_weights = self._own_positives(context)
        self._positive_actions = torch.as_tensor(actions)
        self._mapped = self._mapped_demonstrations(context)
        self.absorbing = self._absorbing_state(context)
        if c.d2_warm_start_steps and c.positives == "pi1":
            self._warm_start_d2()
        if c.rejection:
            self.g2 = self._warm_start_g2(context)  # 4. g2
        if c.warm_start:  # 5. pi_2
            self._metrics["warm_start/bc_loss"] = clone_pi1(
                context, self._positive_weights, c.bc_steps, c.bc_batch_size, c.learning_rate,
                fit_log_std=not c.warm_start_keeps_std,
            )  # fmt: skip
        if self.d1 is not None:
            self._metrics["time/pretrain_s"] = round(time.monotonic() - started, 1)

    def _fit_d1(self, context: LearnerContext) -> ExpertViewDiscriminator:
        d1, stats = pretrained_d1(context.demonstrations, context.evolving, context.action_space,
                                  self.config.weighting, context.generator,
                                  context.reference)  # fmt: skip
        self._metrics.update(stats)
        return d1

    def _fit_g1(self, context: LearnerContext, d1: ExpertViewDiscriminator) -> RejectionModel:
        c = self.config
        g1 = self._rejection_model(context.demonstrations.observations.shape[1:], context)
        steps = c.rejection_image_pretrain_steps if d1.image else c.rejection_pretrain_steps
        stats = fit_g1(g1, d1, d1.pi1, steps)
        self._metrics.update({f"g1/{k}": v for k, v in stats.items()})
        return g1

    def _own_positives(self, context: LearnerContext) -> tuple[np.ndarray, Any, torch.Tensor]:
        """D_w2's own positives: raw ``(o_L, a)`` and their weights ``(n,)``."""
        if self.config.positives == "demonstrations":
            split = context.split
            if getattr(split, "expert_indices", None) != getattr(split, "learner_indices", ()):
                raise HoilError(
                    f"{self.name} needs a homogeneous split (e.g. {split.family}.full), "
                    f"not {split.name}"
                )
            demos = context.demonstrations
            return demos.observations, demos.actions, torch.ones(len(demos))
        evolving = context.evolving
        if not self.config.importance_weights:
            return evolving.learner_observations, evolving.actions, torch.ones(len(evolving))
        assert self.d1 is not None
        weights, stats = pi1_alpha(self.d1, self.config.weighting)
        self._metrics.update(stats)
        return evolving.learner_observations, evolving.actions, weights

    def _mapped_demonstrations(
        self, context: LearnerContext
    ) -> tuple[np.ndarray, Any, torch.Tensor] | None:
        """``mapped_demonstrations``: the demonstrations' raw ``(o_L, a)``, their learner
        views predicted by a map fitted on pi_1's paired samples, and their weights
        ``(n,)``, each the same, together ``share / (1 - share)`` times the weight of
        D_w2's own positives; ``None`` when off."""
        share = self.config.mapped_demonstrations
        if share is None:
            return None
        demos, evolving = context.demonstrations, context.evolving
        if is_image(demos.observations.shape[1:]):
            raise HoilError(f"{self.name}: mapped_demonstrations needs vector expert views, "
                            f"not images ({context.split.name})")  # fmt: skip
        view_map = ViewMap(self.config.view_map, context.generator)
        paired = (evolving.expert_observations, evolving.actions, evolving.episode_starts)
        self._metrics.update(view_map.fit(*paired, evolving.learner_observations))
        mapped = view_map(demos.observations, demos.actions, demos.episode_starts)
        each = share / (1 - share) * float(self._positive_weights.sum()) / len(mapped)
        return mapped, demos.actions, torch.full((len(mapped),), each)

    def _warm_start_d2(self) -> None:
        """D_w2 on pi_1's data: its positives against the same samples unweighted."""
        positives = self._own_samples()
        negatives = Samples(positives.obs, positives.actions, torch.ones(len(positives)))
        stats = self.d2.fit(positives, negatives, steps=self.config.d2_warm_start_steps)
        self._metrics.update({f"d2_warm_start/{k}": v for k, v in stats.items()})

    def _absorbing_state(self, context: LearnerContext) -> AbsorbingState:
        """The absorbing state's positive side: D_w2's own positives' episodes (and the
        mapped demonstrations') that ended by termination, each weighing what its last
        sample weighs (alpha for IW)."""
        data = context.demonstrations if self.config.positives == "demonstrations" else (
            context.evolving
        )  # fmt: skip
        weights = self._positive_weights.numpy()
        terminal = terminal_weight(data.episode_starts, data.terminated, weights)
        total = float(weights.sum())
        if self._mapped is not None:  # the mapped demonstrations' episodes, at their weight
            demos, mapped = context.demonstrations, self._mapped[2].numpy()
            terminal += terminal_weight(demos.episode_starts, demos.terminated, mapped)
            total += float(mapped.sum())
        return AbsorbingState(terminal, total, memory=self.config.reward.termination_memory)

    def _warm_start_g2(self, context: LearnerContext) -> RejectionModel:
        """g2 on pi_1's ``(o_L, a)``, targets and labels from D_w1 and g1 on their O_E."""
        c = self.config
        g2 = self._rejection_model((context.learner_obs_dim,), context)
        assert self.d1 is not None and self.labeller is not None
        labels, _ = self.labeller.prepared(self.d1.pi1.obs, self.d1.pi1.actions)
        self._metrics.update({f"pi1/share_{n}": float((labels == v).float().mean())
                              for n, v in (("H", 1), ("O", 0), ("N", -1))})  # fmt: skip
        positives = self._own_samples()  # pi_1's, in the order of its labels
        d_logits = self.d2.logits(positives.obs, positives.actions)
        stats = g2.fit(d_logits, positives.obs, positives.actions, (labels == H).float(), labels,
                       c.rejection_pretrain_steps)  # fmt: skip
        self._metrics.update({f"g2/{k}": v for k, v in stats.items()})
        return g2

    def _rejection_model(self, shape: tuple[int, ...], context: LearnerContext) -> RejectionModel:
        c = self.config
        return RejectionModel(shape, context.action_space, c.discriminator.hidden,
                              c.learning_rate, c.discriminator.batch_size, c.coverage,
                              c.coverage_penalty, context.generator)  # fmt: skip

    # ---------------------------------------------------- Algorithm 2: a rollout

    def on_rollout(self, batch: RolloutBatch) -> torch.Tensor:
        c = self.config
        obs = current_obs(batch, self.context.normalize_learner_obs) if (
            c.consistent_normalization
        ) else batch.obs  # fmt: skip
        if self.querier.active:
            self._query(batch, obs)
        if self.rollouts % c.update_every == 0:
            negatives = Samples(obs, batch.actions, torch.ones(len(obs)))
            stats = self.d2.fit(self.positives(), negatives)
            self._metrics.update({f"disc/{k}": v for k, v in stats.items()})
        self.rollouts += 1
        return self._rewards(batch, obs)

    def _rewards(self, batch: RolloutBatch, obs: torch.Tensor) -> torch.Tensor:
        """3. The rollout's rewards from D_w2 (see :mod:`hoil.algorithms.rewards`)."""
        c = self.config
        self.absorbing.observe(batch.terminated)
        logits = self.d2.logits(obs, batch.actions)
        terminated = None if batch.terminated is None else torch.as_tensor(batch.terminated)
        rewards = learned_reward(logits, terminated, self.absorbing.logit, c.reward.form,
                                 self.context.gamma, c.reward.clip)  # fmt: skip
        self._metrics["disc/d_learner_mean"] = float(torch.sigmoid(logits).mean())
        self._metrics["reward/mean"] = float(rewards.mean())
        self._metrics["reward/absorbing_logit"] = self.absorbing.logit
        self._metrics["reward/terminations_per_step"] = self.absorbing.negative_rate
        return rewards

    def _query(self, batch: RolloutBatch, obs: torch.Tensor) -> None:
        """Query, label the revealed views H/O/N, keep H as positives and all for g2."""
        if not self.querier.can_ask():
            self._metrics["queries/asked_this_rollout"] = 0
            return
        d2 = self.d2.prob(obs, batch.actions).numpy()
        g2 = None if self.g2 is None else self.g2.accept(obs, batch.actions).numpy()
        self._log_candidates(d2, g2)
        queried = self.querier.ask(batch, d2, g2)
        self._metrics["queries/asked_this_rollout"] = 0 if queried is None else len(queried.picks)
        if queried is None:
            return
        assert self.labeller is not None
        labels_t, d1_t = self.labeller(queried.views, queried.actions)
        labels, d1 = labels_t.numpy(), d1_t.numpy()
        expert = labels == H
        actions = queried.actions.numpy()
        self._queried.add(obs=queried.raw_obs[expert], actions=actions[expert])
        if self.g2 is not None:
            self._g2_buffer.add(obs=queried.raw_obs, actions=actions, labels=labels,
                                targets=(d1 > 0.5).astype(np.float32))  # fmt: skip
            self._new_in_g2_buffer += len(queried.picks)
        if self.online is not None and self.online.add(queried.raw_obs, actions, queried.views):
            self._relearn_expert_view()
        self._metrics["queries/held_H"] = len(self._queried)  # D_w2's queried positives
        # no rejection: H means "D_w1 calls it expert"
        name = "labelled_expert" if self.g2 is None else "labelled_H"
        self._metrics[f"queries/{name}"] = float(expert.mean())
        if self.g2 is not None and self._new_in_g2_buffer >= self.config.buffer_size:
            self._update_g2()

    def _relearn_expert_view(self) -> None:
        """``d1_online``: update D_w1 and g1 on the held revealed views, then label
        every held queried sample again: D_w2's queried positives become the held
        ones now labelled H, and g2's buffer (the same samples) takes the new labels."""
        assert self.online is not None
        self._metrics.update(self.online.update())
        held = self.online.relabelled()
        expert = held["labels"] == H
        self._queried.load({"obs": held["obs"][expert], "actions": held["actions"][expert]})
        self._metrics["d1_online/held_H"] = float(expert.mean())
        if self.g2 is not None:  # g2's buffer holds the same samples, in the same order
            assert len(self._g2_buffer) == len(held["obs"])
            self._g2_buffer.load(held)

    def _log_candidates(self, d2: np.ndarray, g2: np.ndarray | None) -> None:
        """Log the shares of the rollout's ``(n,)`` scores that the query rule reads:
        D_w2 > 0.5, g2 > 0.5 and both (the rejection-guided rule's candidates). When
        the rule runs dry, they tell which model stopped it; g2 only learns from
        queried samples, so a region it rejects stays unqueried (``iwre-fill`` spends
        the rest of the budget there)."""
        self._metrics["queries/d2_above_half"] = float((d2 > 0.5).mean())
        if g2 is not None:
            self._metrics["queries/g2_above_half"] = float((g2 > 0.5).mean())
            self._metrics["queries/candidates"] = float(latent_candidates(d2, g2).mean())

    def _update_g2(self) -> None:
        assert self.g2 is not None
        held = self._g2_buffer.arrays()
        obs = self.context.normalize_learner_obs(held["obs"])
        normed = torch.as_tensor(obs, dtype=torch.float32)
        actions = torch.as_tensor(held["actions"])
        steps = self.config.rejection_epochs * -(-len(obs) // self.config.discriminator.batch_size)
        d_logits = self.d2.logits(normed, actions)
        targets = torch.as_tensor(held["targets"])
        stats = self.g2.fit(d_logits, normed, actions, targets,
                            torch.as_tensor(held["labels"]), steps)  # fmt: skip
        self._metrics.update({f"g2/{k}": v for k, v in stats.items()})
        if self.config.d2_selective_update:
            loss = self._selective_d2_update(normed, actions, targets, steps)
            self._metrics["disc/selective_risk"] = loss
        self._new_in_g2_buffer = 0

    def _selective_d2_update(
        self, obs: torch.Tensor, actions: torch.Tensor, targets: torch.Tensor, steps: int
    ) -> float:
        """Eq. 17's risk for D_w2 on queried samples ``(n, *O_L)``: the cross-entropy
        against D_w1's verdict ``targets (n,)``, weighed by g2's (fixed) acceptance and
        normalised by its mean; ``steps`` minibatches. Returns the last risk."""
        assert self.g2 is not None
        accept = self.g2.accept(obs, actions)
        net = self.d2.net
        net.train()

        def risk(idx: torch.Tensor) -> torch.Tensor:
            logits = net(obs[idx], actions[idx])
            bce = torch.nn.functional.binary_cross_entropy_with_logits(
                logits, targets[idx].float(), reduction="none"
            )
            g = accept[idx]
            return (bce * g).mean() / g.mean().clamp_min(1e-8)

        size = self.config.discriminator.batch_size
        last = fit_minibatches(self.d2.optimizer, risk, len(obs), size, steps,
                               self.context.generator)  # fmt: skip
        return float("nan") if last is None else float(last.detach())

    def positives(self) -> Samples:
        """D_w2's positives: its own (pi_1's, weighted), the mapped demonstrations (an
        option) and the queried H samples, all normalised with the policy's current
        statistics."""
        own = self._own_samples()
        total = float(own.weights.sum())
        parts = [own]
        if self._mapped is not None:
            parts.append(self._normalised(*self._mapped))
        queried, weights = self._queried_positives()
        if len(weights):
            share = self.config.queried_share
            if share is not None:  # together share / (1 - share) times pi_1's total weight
                weights *= share / (1 - share) * total / len(weights)
            parts.append(self._normalised(queried["obs"], queried["actions"], weights))
        if len(parts) == 1:
            return own
        return Samples(*(torch.cat([p[i].to(own[i].dtype) for p in parts]) for i in range(3)))

    def _own_samples(self) -> Samples:
        """D_w2's own positives (pi_1's, or the demonstrations for homogeneous GAIL),
        normalised with the policy's current statistics."""
        return self._normalised(self._positive_obs_raw, self._positive_actions,
                                self._positive_weights)  # fmt: skip

    def _normalised(self, raw_obs: np.ndarray, actions: Any, weights: torch.Tensor) -> Samples:
        """Samples of raw learner views ``(n, *O_L)``, normalised with the policy's
        current statistics, their actions and weights ``(n,)``."""
        obs = self.context.normalize_learner_obs(raw_obs)
        return Samples(torch.as_tensor(obs, dtype=torch.float32), torch.as_tensor(actions),
                       weights)  # fmt: skip

    def _queried_positives(self) -> tuple[dict[str, np.ndarray], torch.Tensor]:
        """The queried samples among D_w2's positives (raw ``obs``, ``actions``) and
        their weights ``(n,)`` before ``queried_share``: the H samples, each 1, or
        (``queried_weights = "importance"``) every held one, importance-weighted."""
        if self.config.queried_weights == "importance" and self.online is not None:
            if not len(self.online.revealed):
                return {}, torch.ones(0)
            w = self.config.weighting
            held, weights, ess = self.online.weighted(w.clip, w.clip_rule)
            self._metrics["queries/importance_ess"] = ess
            return held, weights
        return self._queried.arrays(), torch.ones(len(self._queried))

    # ------------------------------------------------- H/O/N labels (diagnostics)

    def expert_view_verdict(
        self, views: np.ndarray, actions: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """``(labels, d1)`` of raw expert views ``(m, *O_E)`` (diagnostics only): the
        three-way labels from D_w1 and g1 (without rejection models every sample is
        accepted) and D_w1's probabilities, both ``(m,)``, from one pass."""
        if self.labeller is None:
            raise HoilError(f"{self.name} has no D_w1: it offers no H/O/N labels")
        return self.labeller(views, actions)

    def learner_view_labels(self, obs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """Three-way labels from D_w2 and g2 of normalised learner observations."""
        d2 = self.d2.prob(obs, actions)
        g2 = torch.ones_like(d2) if self.g2 is None else self.g2.accept(obs, actions)
        return three_way_labels(d2, g2)

    # ------------------------------------------------------------------- state

    def metrics(self) -> dict[str, float]:
        return dict(self._metrics)

    def state_dict(self) -> dict[str, Any]:
        """What changes while training (D_w1 and g1 are fixed after setup, which a
        resume repeats exactly, unless ``d1_online`` updates them)."""
        state: dict[str, Any] = {
            "rollouts": self.rollouts,
            "metrics": dict(self._metrics),
            "d2": self.d2.net.state_dict(),
            "d2_optimizer": self.d2.optimizer.state_dict(),
            "queried": self._queried.state(),
            "g2_buffer": self._g2_buffer.state(),
            "new_in_g2_buffer": self._new_in_g2_buffer,
            "absorbing": self.absorbing.state_dict(),
        }
        if self.g2 is not None:
            state["g2"] = self.g2.state_dict()
        if self.online is not None:
            state["online"] = self.online.state_dict()
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.rollouts = state["rollouts"]
        self._metrics = dict(state["metrics"])
        self.d2.net.load_state_dict(state["d2"])
        self.d2.optimizer.load_state_dict(state["d2_optimizer"])
        self._queried.load(state["queried"])
        self._g2_buffer.load(state["g2_buffer"])
        self._new_in_g2_buffer = state["new_in_g2_buffer"]
        self.absorbing.load_state_dict(state["absorbing"])
        if self.g2 is not None:
            self.g2.load_state_dict(state["g2"])
        if self.online is not None:
            self.online.load_state_dict(state["online"])
