"""The expert-view discriminator D_w1 and the importance weights alpha it gives (Eq. 5, Eq. 8).

D_w1 on (o_E, a) tells the expert demonstrations (label 1) from pi_1's evolving
data under O_E (label 0). At its optimum ``D_w1 = rho_E / (rho_E + rho_pi1)``, so
the importance weight of a pi_1 sample is

    alpha(x) = rho_E / rho_pi1 = D_w1 / (1 - D_w1) = exp(logit_w1(x_E)).

The weights are normalised to mean 1 over the pi_1 data and clipped at ``clip``
(default 10: a few samples must not carry the whole update), by one of two rules
(``WeightingConfig.clip_rule``): ``renormalise`` clips once and normalises to
mean 1 again, which lifts the largest weights above ``clip`` again where the
mass sits on a few samples (on Swimmer's pi_1 to 107, an effective sample size
of 1.4%); ``bounded`` finds the mean-1 weights ``min(s * alpha, clip)`` (one
scale ``s``), which no weight exceeds. Their effective sample size
``(sum w)^2 / sum w^2`` is reported as a fraction of the samples.

D_w1 also labels the learner samples revealed by the oracle (GAIL-Rand, IW-Rand,
IWRE); :class:`ExpertViewDiscriminator` keeps the normalisation of O_E it was
trained with so that revealed views are scored the same way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import torch
from gymnasium import spaces

from hoil.algorithms.discriminator import DiscriminatorConfig, DiscriminatorTrainer, Samples
from hoil.algorithms.nets import ObsActDiscriminator, batched_logits, is_image
from hoil.algorithms.options import check_option_ranges
from hoil.algorithms.rejection import RejectionModel
from hoil.data.containers import Demonstrations, EvolvingData
from hoil.errors import OptionError

CLIP_RULES = ("renormalise", "bounded")


@dataclass(frozen=True)
class WeightingConfig:
    discriminator: DiscriminatorConfig = field(default_factory=DiscriminatorConfig)
    pretrain_steps: int = 2_000
    """Minibatches of D_w1's pretraining (a fixed count: its cost does not grow
    with the data; 2,000 x 256 is ~25 passes over 20 MuJoCo trajectories)."""
    image_pretrain_steps: int = 500
    """The same for pixel expert views (Atari): a CNN step costs ~100 MLP steps on a
    CPU, and 500 x 256 is still ~8 passes over 20 Qbert trajectories
    (``benchmarks/atari_pretrain.py`` measures the time)."""
    clip: float = 10.0
    clip_rule: str = "renormalise"
    """``renormalise``: clip the mean-1 weights at ``clip`` once and normalise to mean
    1 again (the largest may end above ``clip``); ``bounded``: the mean-1 weights
    ``min(s * alpha, clip)`` for the one scale ``s`` that gives mean 1, so none
    exceeds ``clip`` (needs ``clip >= 1``). See :func:`importance_weights`."""
    early_stopping: bool = True
    """Hold out some episodes of each side and keep D_w1 where its held-out loss was
    lowest (a calibrated D_w1: after a fixed 2,000 steps it called 53-80% of the
    learner's own samples expert). ``False``: the fixed step count, every episode."""
    held_out: float = 0.2
    """Share of each side's episodes held out (at least one; none if a side has only
    one episode, which then trains the fixed step count)."""
    check_every: int = 100
    """Minibatches between held-out checks."""
    patience: int = 3
    """Checks without a new best before stopping."""

    def __post_init__(self) -> None:
        check_option_ranges(
            self,
            counts=("pretrain_steps", "image_pretrain_steps", "check_every", "patience"),
            fractions=("held_out",),
        )
        if not (isinstance(self.clip, int | float) and self.clip > 0):  # inf: no clipping
            raise OptionError(f"clip must be a number > 0, got {self.clip!r}")
        if self.clip_rule not in CLIP_RULES:
            raise OptionError(
                f"clip_rule must be one of {', '.join(CLIP_RULES)}, got {self.clip_rule!r}"
            )
        if self.clip_rule == "bounded" and not self.clip >= 1:
            raise OptionError(f"clip_rule bounded needs clip >= 1 (mean 1), got {self.clip!r}")


class ExpertViewScaler:
    """Raw expert views -> network input: flat views standardised with the pooled
    statistics of the demonstrations and pi_1's expert views; frames kept uint8
    (the CNN scales them). Revealed views go through the same map."""

    def __init__(self, demonstrations: Demonstrations, evolving: EvolvingData) -> None:
        self.image = is_image(demonstrations.observations.shape[1:])
        if not self.image:
            pooled = np.concatenate([demonstrations.observations, evolving.expert_observations])
            self.mean = torch.as_tensor(pooled.mean(0), dtype=torch.float32)
            self.std = torch.as_tensor(pooled.std(0) + 1e-8, dtype=torch.float32)

    def __call__(self, views: np.ndarray) -> torch.Tensor:
        """``(n, *O_E)`` raw -> ``(n, *O_E)`` tensor."""
        if self.image:
            return torch.as_tensor(views)
        return (torch.as_tensor(views, dtype=torch.float32) - self.mean) / self.std


class ExpertViewDiscriminator:
    """D_w1 with the O_E normalisation it was trained with.

    Its negatives are pi_1's expert views (Eq. 5), and with ``reference`` data
    (:func:`~hoil.data.datasets.load_reference`) also those of policies that imitate
    nobody. ``pi1`` stays pi_1's samples alone: alpha and g1 are computed on them.
    Where the reference policies rarely go where pi_1 goes, D_w1 there still
    estimates ``rho_E / rho_pi1`` up to a constant factor, which alpha's
    normalisation to mean 1 removes."""

    def __init__(
        self,
        demonstrations: Demonstrations,
        evolving: EvolvingData,
        action_space: spaces.Space,
        config: DiscriminatorConfig,
        generator: torch.Generator,
        reference: EvolvingData | None = None,
    ) -> None:
        shape = demonstrations.observations.shape[1:]
        self.scaler = ExpertViewScaler(demonstrations, evolving)
        self.image = self.scaler.image
        net = ObsActDiscriminator(shape, action_space, config.hidden)
        self.trainer = DiscriminatorTrainer(net, config, generator)
        self.demonstrations = _samples(
            self.prepare(demonstrations.observations), demonstrations.actions
        )
        self.pi1 = _samples(self.prepare(evolving.expert_observations), evolving.actions)
        self.pi1_starts = evolving.episode_starts
        self.reference = None if reference is None else (
            _samples(self.prepare(reference.expert_observations), reference.actions)
        )  # fmt: skip
        self.reference_starts = None if reference is None else reference.episode_starts

    def prepare(self, views: np.ndarray) -> torch.Tensor:
        """Raw O_E views -> the network's input (see :class:`ExpertViewScaler`)."""
        return self.scaler(views)

    def negatives(self) -> Samples:
        """D_w1's negatives: pi_1's samples, then the reference data's."""
        return joined(self.pi1, self.reference)

    def pretrain(self, steps: int) -> dict[str, float]:
        """Eq. 5: expert demonstrations (1) against pi_1 (and the reference) under O_E (0)."""
        return self.trainer.fit(self.demonstrations, self.negatives(), steps=steps)

    def pretrain_early_stopped(
        self, max_steps: int, demo_starts: np.ndarray, config: WeightingConfig
    ) -> dict[str, float]:
        """Eq. 5 on all but the held-out episodes of each data set, checked every
        ``check_every`` steps on the held-out ones by their balanced cross-entropy;
        D_w1 is left at the best check's weights. Returns its numbers."""
        train_d, held_d = _episode_split(demo_starts, config.held_out)
        train_p, held_p = _episode_split(self.pi1_starts, config.held_out)
        if not (len(held_d) and len(held_p)):
            return {**self.pretrain(max_steps), "stopped_at": float(max_steps)}
        train_r = held_r = None
        if self.reference is not None:
            assert self.reference_starts is not None
            kept, held_out = _episode_split(self.reference_starts, config.held_out)
            train_r, held_r = subset(self.reference, kept), subset(self.reference, held_out)
        train = (
            subset(self.demonstrations, train_d),
            joined(subset(self.pi1, train_p), train_r),
        )
        held_pi1 = subset(self.pi1, held_p)
        held = (subset(self.demonstrations, held_d), joined(held_pi1, held_r))
        best, best_state, best_step, waited, done = np.inf, None, 0, 0, 0
        stats: dict[str, float] = {}
        while done < max_steps and waited < config.patience:
            steps = min(config.check_every, max_steps - done)
            stats = self.trainer.fit(*train, steps=steps)
            done += steps
            loss = self._balanced_loss(*held)
            if loss < best:
                best, best_step, waited = loss, done, 0
                best_state = {k: v.clone() for k, v in self.trainer.net.state_dict().items()}
            else:
                waited += 1
        if best_state is not None:
            self.trainer.net.load_state_dict(best_state)
        d_expert = torch.sigmoid(self.logits(held[0].obs, held[0].actions))
        d_pi1 = torch.sigmoid(self.logits(held_pi1.obs, held_pi1.actions))
        out = {
            **stats,
            "stopped_at": float(best_step),
            "heldout_loss": float(best),
            "heldout_accuracy_expert": float((d_expert > 0.5).float().mean()),
            "heldout_accuracy_pi1": float((d_pi1 <= 0.5).float().mean()),
        }
        if held_r is not None and len(held_r.obs):
            d_reference = torch.sigmoid(self.logits(held_r.obs, held_r.actions))
            out["heldout_accuracy_reference"] = float((d_reference <= 0.5).float().mean())
        return out

    def _balanced_loss(self, positives: Samples, negatives: Samples) -> float:
        bce = torch.nn.functional.binary_cross_entropy_with_logits
        pos = self.logits(positives.obs, positives.actions)
        neg = self.logits(negatives.obs, negatives.actions)
        return float((bce(pos, torch.ones_like(pos)) + bce(neg, torch.zeros_like(neg))) / 2)

    def logits(self, views: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        return batched_logits(self.trainer.net, views, actions)

    def prob(self, views: np.ndarray, actions: np.ndarray | torch.Tensor) -> torch.Tensor:
        """``D_w1`` of raw views ``(n, *O_E)`` and actions."""
        return torch.sigmoid(self.logits(self.prepare(views), torch.as_tensor(actions)))


def importance_weights(
    logits: torch.Tensor, clip: float, rule: str = "renormalise"
) -> tuple[torch.Tensor, float]:
    """alpha = exp(logit) ``(n,)`` normalised to mean 1 and clipped at ``clip`` by
    ``rule`` (``renormalise``: clip, then normalise to mean 1 again; ``bounded``:
    :func:`bounded_weights`).

    Returns ``(weights (n,), effective sample size / n)``.
    """
    log_w = logits - logits.max()  # exp without overflow; the scale cancels below
    w = torch.exp(log_w)
    w = w / w.mean()
    if rule == "bounded":
        w = bounded_weights(w, clip)
    else:
        w = torch.clamp(w, max=clip)
        w = w / w.mean()
    ess = float(w.sum() ** 2 / (w**2).sum()) / len(w)
    return w, ess


def bounded_weights(weights: torch.Tensor, clip: float) -> torch.Tensor:
    """``min(s * weights, clip)`` ``(n,)`` with the one scale ``s`` that makes their
    mean 1: truncated importance weights that no weight exceeds (``clip >= 1``).

    The mean of ``min(s * w, clip)`` grows with ``s``; with the weights sorted in
    decreasing order and the first ``k`` at ``clip``, ``s = (n - k clip) / (sum of the
    rest)``, and that ``s`` is the answer where it lifts the ``k``-th weight to ``clip``
    or above and leaves the next at or below it. Computed in float64. Where fewer than
    ``n / clip`` weights are above 0 (no scale reaches mean 1), those are set to
    ``clip`` and the whole normalised to mean 1, which is then above ``clip``."""
    n = len(weights)
    w = weights.double()
    if not math.isfinite(clip):  # no clip: the mean-1 weights themselves
        return (w / w.mean()).to(weights.dtype)
    ordered = torch.sort(w, descending=True).values
    rest = ordered.flip(0).cumsum(0).flip(0)  # rest[k]: the sum of ordered[k:]
    k = torch.arange(n, dtype=torch.float64)
    scale = (n - k * clip) / rest
    previous = torch.cat([ordered.new_full((1,), torch.inf), ordered[:-1]])
    tolerance = 1e-12 * clip
    fits = (rest > 0) & (scale > 0) & (scale * ordered <= clip + tolerance)
    fits &= scale * previous >= clip - tolerance
    if not bool(fits.any()):
        out = torch.where(w > 0, torch.full_like(w, clip), w)
        return (out / out.mean()).to(weights.dtype)
    first = int(torch.nonzero(fits)[0])
    return torch.clamp(w * scale[first], max=clip).to(weights.dtype)  # mean 1 to rounding


def pretrained_d1(
    demonstrations: Demonstrations,
    evolving: EvolvingData,
    action_space: spaces.Space,
    config: WeightingConfig,
    generator: torch.Generator,
    reference: EvolvingData | None = None,
) -> tuple[ExpertViewDiscriminator, dict[str, float]]:
    """D_w1 pretrained by Eq. 5 (``pretrain_steps``, or ``image_pretrain_steps`` on
    pixels), with ``reference`` data as more negatives where given, and its last
    ``d1/`` losses and accuracies."""
    d1 = ExpertViewDiscriminator(demonstrations, evolving, action_space, config.discriminator,
                                 generator, reference)  # fmt: skip
    steps = config.image_pretrain_steps if d1.image else config.pretrain_steps
    if config.early_stopping:
        stats = d1.pretrain_early_stopped(steps, demonstrations.episode_starts, config)
    else:
        stats = d1.pretrain(steps)
    return d1, {f"d1/{k}": v for k, v in stats.items()}


def _episode_split(starts: np.ndarray, share: float) -> tuple[np.ndarray, np.ndarray]:
    """Sample indices of the kept and the held-out episodes: every k-th episode is held
    out, ``round(share * n)`` of ``n`` (at least one, none if ``n < 2``)."""
    n = len(starts) - 1
    n_held = 0 if n < 2 or share <= 0 else min(n - 1, max(1, round(share * n)))
    held_episodes = set(np.linspace(n - 1, 0, n_held, endpoint=False).round().astype(int)) if (
        n_held
    ) else set()  # fmt: skip
    kept, held = [], []
    for i in range(n):
        (held if i in held_episodes else kept).append(np.arange(starts[i], starts[i + 1]))
    empty = np.zeros(0, dtype=np.int64)
    return (np.concatenate(kept) if kept else empty), (np.concatenate(held) if held else empty)


def _samples(obs: torch.Tensor, actions: np.ndarray) -> Samples:
    """Unweighted samples (every weight 1)."""
    return Samples(obs, torch.as_tensor(actions), torch.ones(len(obs)))


def joined(first: Samples, second: Samples | None) -> Samples:
    """``first`` then ``second`` (``first`` itself without a second)."""
    if second is None:
        return first
    actions = second.actions.to(first.actions.dtype)
    return Samples(torch.cat([first.obs, second.obs]), torch.cat([first.actions, actions]),
                   torch.cat([first.weights, second.weights]))  # fmt: skip


def fit_g1(
    g1: RejectionModel, d1: ExpertViewDiscriminator, negatives: Samples, steps: int
) -> dict[str, float]:
    """Fit g1 (Eq. 17) to ``d1``: the demonstrations (target 1) against ``negatives``
    (target 0, already prepared O_E views), ``steps`` minibatches; returns g1's
    numbers. Used at setup (pi_1's samples) and by the online D_w1 (the revealed
    views with pi_1's)."""
    demos = d1.demonstrations
    both = joined(demos, negatives)
    targets = torch.cat([torch.ones(len(demos)), torch.zeros(len(negatives))])
    return g1.fit(d1.logits(both.obs, both.actions), both.obs, both.actions, targets, None, steps)


def subset(samples: Samples, index: np.ndarray | torch.Tensor) -> Samples:
    """The samples at ``index`` ``(k,)``, in its order."""
    idx = torch.as_tensor(index)
    return Samples(samples.obs[idx], samples.actions[idx], samples.weights[idx])


def pi1_alpha(
    d1: ExpertViewDiscriminator, config: WeightingConfig
) -> tuple[torch.Tensor, dict[str, float]]:
    """alpha ``(n,)`` of pi_1's samples from D_w1 on their expert views, clipped by
    ``config``'s rule, and its ``alpha/`` numbers (effective sample size, largest
    weight)."""
    logits = d1.logits(d1.pi1.obs, d1.pi1.actions)
    weights, ess = importance_weights(logits, config.clip, config.clip_rule)
    return weights, {"alpha/effective_sample_size": ess, "alpha/max": float(weights.max())}
