"""Query strategies: which of a rollout's samples to buy the expert view of.

A strategy sees the rollout's candidates (oracle keys, which of them were
revealed before, the discriminators' outputs) and the budget it may spend now,
and returns the indices to query. It never sees an expert view: the method
asks the oracle for the ones it picked. A new strategy is a function of a few
lines registered under a name::

    @register("highest-d2")
    def highest_d2(c: Candidates, budget: float, generator: torch.Generator) -> np.ndarray:
        return top(c, c.d2, budget)

Shipped: ``none``, ``every`` (LBC), ``random`` (GAIL-Rand, IW-Rand), ``rejection-guided``
(IWRE, the paper's rule: ``D_w2 > 0.5`` and ``g2 > 0.5``, highest ``D_w2 * g2`` first),
``rejection-guided-fill`` (the paper's rule, then the rest of the released budget on
the other samples of highest ``D_w2 * g2``: a budget that binds),
``lowest-margin`` (``|D_w2 - 0.5|`` smallest first: the samples D_w2 is least sure
of) and ``domain-confident`` (TPIL, GAMA: samples whose domain is still recognised,
``domain > 0.5``, lowest ``D_w2`` first).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np
import torch

from hoil.errors import HoilError


class Candidates(NamedTuple):
    """A rollout's samples as a strategy sees them; arrays of shape ``(n,)``.

    Attributes:
        keys: oracle keys.
        revealed: whether each was revealed before (re-asking is free but useless).
        d2: ``D_w2(o_L, a)``, the learner-view discriminator's expert probability
            (``None`` for a method without one: LBC).
        g2: ``g2(o_L, a)``, the learner-view rejection model's acceptance, or
            ``None`` for methods without one.
        domain: how surely a domain classifier still tells that the sample comes
            from the learner's view (TPIL's on the shared features, GAMA's on the
            mapped view), or ``None``; above 0.5 it is "not confused".
    """

    keys: np.ndarray
    revealed: np.ndarray
    d2: np.ndarray | None = None
    g2: np.ndarray | None = None
    domain: np.ndarray | None = None


Strategy = Callable[[Candidates, float, torch.Generator], np.ndarray]
"""``(candidates, budget, generator) -> indices (k,)`` with ``k <= floor(budget)``."""

STRATEGIES: dict[str, Strategy] = {}


def register(name: str) -> Callable[[Strategy], Strategy]:
    def add(strategy: Strategy) -> Strategy:
        STRATEGIES[name] = strategy
        return strategy

    return add


def get_strategy(name: str) -> Strategy:
    try:
        return STRATEGIES[name]
    except KeyError:
        known = ", ".join(sorted(STRATEGIES))
        raise HoilError(f"unknown query strategy {name!r}; known: {known}") from None


def at_most(n: int, budget: float) -> int:
    """How many of ``n`` candidates a strategy may pick with ``budget`` left (``inf``: all)."""
    return n if budget >= n else max(0, int(np.floor(budget)))


def top(
    candidates: Candidates,
    score: np.ndarray,
    budget: float,
    eligible: np.ndarray | None = None,
) -> np.ndarray:
    """The unrevealed (and ``eligible``) candidates of highest ``score``, at most ``budget``."""
    mask = ~candidates.revealed if eligible is None else (~candidates.revealed & eligible)
    pool = np.flatnonzero(mask)
    k = at_most(len(pool), budget)
    if k == 0:
        return np.empty(0, dtype=np.int64)
    order = np.argsort(-score[pool], kind="stable")  # ties: the earlier sample first
    return pool[order[:k]]


@register("none")
def no_queries(candidates: Candidates, budget: float, generator: torch.Generator) -> np.ndarray:
    return np.empty(0, dtype=np.int64)


@register("random")
def random_queries(candidates: Candidates, budget: float, generator: torch.Generator) -> np.ndarray:
    """Uniformly among the unrevealed samples."""
    pool = np.flatnonzero(~candidates.revealed)
    k = at_most(len(pool), budget)
    if k == 0:
        return np.empty(0, dtype=np.int64)
    order = torch.randperm(len(pool), generator=generator).numpy()
    return pool[order[:k]]


@register("every")
def every_sample(candidates: Candidates, budget: float, generator: torch.Generator) -> np.ndarray:
    """Every unrevealed sample, in rollout order, as far as the budget goes (LBC's:
    it reads the expert view of every sample, so it runs with an unlimited budget)."""
    pool = np.flatnonzero(~candidates.revealed)
    return pool[: at_most(len(pool), budget)]


def latent_candidates(d2: np.ndarray, g2: np.ndarray) -> np.ndarray:
    """IWRE's query candidates, the predicted latent demonstrations: ``D_w2 > 0.5`` and
    ``g2 > 0.5``; ``(n,)`` scores in, an ``(n,)`` mask out."""
    return (d2 > 0.5) & (g2 > 0.5)


@register("rejection-guided")
def rejection_guided(
    candidates: Candidates, budget: float, generator: torch.Generator
) -> np.ndarray:
    """IWRE's rule: predicted latent demonstrations (D_w2 > 0.5, g2 > 0.5), highest
    ``D_w2 * g2`` first."""
    if candidates.g2 is None or candidates.d2 is None:
        raise HoilError("rejection-guided queries need D_w2 and a rejection model g2")
    eligible = latent_candidates(candidates.d2, candidates.g2)
    return top(candidates, candidates.d2 * candidates.g2, budget, eligible)


@register("rejection-guided-fill")
def rejection_guided_fill(
    candidates: Candidates, budget: float, generator: torch.Generator
) -> np.ndarray:
    """IWRE's rule, then the budget it leaves: the predicted latent demonstrations
    first (as ``rejection-guided``), then the other unrevealed samples, highest
    ``D_w2 * g2`` first, until the released budget is spent. The paper's rule asks
    only for the first group, so on Hopper it left 43-65% of a 0.25 budget unspent
    and its runs at 0.25 and 0.5 are the same; this one spends what is released."""
    first = rejection_guided(candidates, budget, generator)
    others = np.ones(len(candidates.keys), dtype=bool)
    others[first] = False
    assert candidates.d2 is not None and candidates.g2 is not None  # checked by the rule
    rest = top(candidates, candidates.d2 * candidates.g2, budget - len(first), others)
    return np.concatenate([first, rest])


REJECTION_STRATEGIES = frozenset({"rejection-guided", "rejection-guided-fill"})
"""The strategies that read the rejection model g2 (a method needs one to use them)."""


@register("lowest-margin")
def lowest_margin(candidates: Candidates, budget: float, generator: torch.Generator) -> np.ndarray:
    """Uncertainty sampling: ``|D_w2 - 0.5|`` smallest first."""
    if candidates.d2 is None:
        raise HoilError("lowest-margin queries need D_w2's output")
    return top(candidates, -np.abs(candidates.d2 - 0.5), budget)


@register("domain-confident")
def domain_confident(
    candidates: Candidates, budget: float, generator: torch.Generator
) -> np.ndarray:
    """TPIL's rule (GAMA reuses it): samples the domain classifier is not confused
    about (``domain > 0.5``), the least expert-like (lowest ``D_w2``) first."""
    if candidates.domain is None or candidates.d2 is None:
        raise HoilError("domain-confident queries need D_w2 and a domain classifier's output")
    return top(candidates, -candidates.d2, budget, candidates.domain > 0.5)


class Queried(NamedTuple):
    """What one query step bought: ``k >= 1`` samples of a rollout.

    Attributes:
        picks: ``(k,)`` their positions in the rollout.
        views: ``(k, *O_E)`` their expert views, revealed by the oracle.
        raw_obs: ``(k, *O_L)`` their learner views, un-normalised (buffers keep
            raw views and normalise them with the statistics of the time of use).
        actions: ``(k, *A)`` their actions.
    """

    picks: np.ndarray
    views: np.ndarray
    raw_obs: np.ndarray
    actions: torch.Tensor


class Querier:
    """A strategy, the oracle's access and the run's generator: a rollout in, the
    revealed samples out. Every method that queries (the adversarial loop, TPIL,
    GAMA and LBC) asks through one of these.

    Args:
        strategy: a name of :data:`STRATEGIES` (``"none"``: never asks).
        oracle: the method's :class:`~hoil.oracle.OracleAccess`.
        generator: the method's random source (random strategies draw from it).
        unnormalize: ``(n, *O_L)`` normalised -> raw, with the policy's statistics.
    """

    def __init__(
        self,
        strategy: str,
        oracle: Any,
        generator: torch.Generator,
        unnormalize: Callable[[np.ndarray], np.ndarray],
    ) -> None:
        self.name = strategy
        self.strategy = get_strategy(strategy)
        self.oracle = oracle
        self.generator = generator
        self.unnormalize = unnormalize

    @property
    def active(self) -> bool:
        """Whether this querier ever asks (a strategy other than ``none``)."""
        return self.name != "none"

    def can_ask(self) -> bool:
        """Whether it may ask now: a strategy, and at least one query released."""
        return self.active and self.oracle.remaining >= 1

    def ask(
        self,
        batch: Any,
        d2: np.ndarray | None = None,
        g2: np.ndarray | None = None,
        domain: np.ndarray | None = None,
    ) -> Queried | None:
        """Pick samples of ``batch`` (a :class:`~hoil.algorithms.rollout.RolloutBatch`)
        by the strategy, within the budget released now, and reveal them; ``None`` if
        it picked none. ``d2``, ``g2``, ``domain``: ``(n,)`` scores (see :class:`Candidates`)."""
        candidates = Candidates(batch.keys, self.oracle.is_revealed(batch.keys), d2, g2, domain)
        picks = self.strategy(candidates, self.oracle.remaining, self.generator)
        if len(picks) == 0:
            return None
        views = self.oracle.reveal(batch.keys[picks])
        if batch.raw_obs is not None:
            raw = batch.raw_obs[picks]
        else:  # a batch without raw observations: undo the normalisation
            raw = self.unnormalize(batch.obs[picks].numpy())
        return Queried(picks, views, raw, batch.actions[picks])
