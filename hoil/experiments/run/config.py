"""A run's config: :class:`RunConfig`, everything that determines a run's numbers,
checked as it is made (one-line :class:`~hoil.errors.HoilError` for a bad value)."""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from typing import Any

import torch

from hoil.algorithms.core import ACTIVATIONS, LEARNING_RATE_SCHEDULES, PPOConfig
from hoil.algorithms.registry import make_method, validate_method_options
from hoil.config import build_config
from hoil.errors import HoilError
from hoil.oracle import Budget
from hoil.splits import load_split

EVAL_SEED = 3_000_000
"""Evaluation episodes start from seeds EVAL_SEED + i (the zoo used 1e6 and 2e6)."""


def _positive(owner: str, name: str, value: Any) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise HoilError(f"{owner}{name} must be a positive integer, got {value!r}")


def _name(owner: str, name: str, value: Any) -> None:
    if not isinstance(value, str) or not value:
        raise HoilError(f"{owner}{name} must be a name, got {value!r}")


@dataclass(frozen=True)
class DataConfig:
    """What the method learns from: the expert's demonstrations (O_E), pi_1's evolving
    data (both views) and, where ``reference`` says, the reference data of policies
    that imitate nobody (both views); each generated on first use if missing."""

    demos: int = 20
    """Expert trajectories (O_E)."""
    evolving: int = 20
    """pi_1 trajectories (both views)."""
    expert: str = "expert"
    """Zoo expert of the demonstrations: ``expert``, ``paper`` (the paper's
    strength) or a policy ``.npz``."""
    pi1: str = "pi1"
    """pi_1: ``pi1``, ``paper-pi1``, ``mixture:DELTA`` or a policy ``.npz``."""
    sampled_actions: bool = False
    """Both data sets from the zoo policies' sampled actions, not their deterministic
    ones (stochastic demonstrations and evolving data; see ``hoil data make --sampled``)."""
    reference: int = 0
    """Episodes of each of two policies that imitate nobody (uniformly random actions,
    the no-op action), recorded in both views beside pi_1's: D_w1's negatives beside
    pi_1's, for every method with a D_w1 (``hoil.data.datasets.load_reference``).
    0: none, the paper's D_w1 (expert against pi_1 alone)."""

    def __post_init__(self) -> None:
        for name in ("demos", "evolving"):
            _positive("data.", name, getattr(self, name))
        reference = self.reference
        if isinstance(reference, bool) or not isinstance(reference, int) or reference < 0:
            raise HoilError(f"data.reference must be an integer >= 0, got {reference!r}")
        for name in ("expert", "pi1"):
            _name("data.", name, getattr(self, name))
        if not isinstance(self.sampled_actions, bool):
            raise HoilError(
                f"data.sampled_actions must be true or false, got {self.sampled_actions!r}"
            )


@dataclass(frozen=True)
class ScheduleConfig:
    """How long a run trains, and how it is cut into segments."""

    steps: int = 1_000_000
    """Env steps of the run (a finished run may be extended to more)."""
    segment_steps: int = 50_000
    """Env steps between evaluations and checkpoints (rounded up to whole rollouts)."""

    def __post_init__(self) -> None:
        for name in ("steps", "segment_steps"):
            _positive("schedule.", name, getattr(self, name))


@dataclass(frozen=True)
class EvaluationConfig:
    """The evaluation after every segment: true reward, learner view, seeds from
    :data:`EVAL_SEED`."""

    episodes: int = 10
    max_steps: int | None = None
    """Cap on an evaluation episode's steps (``None``: the env's own limit)."""
    diagnostics: bool = False
    """Log H/O/N curves from the method's D_w1 (privileged: evaluation harness only,
    see :mod:`hoil.experiments.diagnostics`)."""
    deterministic: bool = True
    """The policy's greedy action (MuJoCo: the Gaussian's mean); ``False``: actions
    sampled from it, seeded from :data:`EVAL_SEED` apart from training's random
    stream. Atari runs sample (the kind's setting): a greedy Atari policy can loop
    without acting (a Qbert IWRE learner scored 150 in every greedy episode, at
    every segment), and the zoo's Atari cards, which normalise the score, are
    measured sampled."""

    def __post_init__(self) -> None:
        _positive("evaluation.", "episodes", self.episodes)
        if self.max_steps is not None:
            _positive("evaluation.", "max_steps", self.max_steps)
        for name in ("diagnostics", "deterministic"):
            if not isinstance(getattr(self, name), bool):
                raise HoilError(
                    f"evaluation.{name} must be true or false, got {getattr(self, name)!r}"
                )


@dataclass(frozen=True)
class RunConfig:
    """Everything that determines a run's numbers: a tree of settings groups, each
    field settable by ``--set group.field=value`` (see :mod:`hoil.config`)."""

    env: str = "Hopper"
    """Split name (``Hopper``, ``Hopper-v5``, a split file)."""
    method: str = "iwre"
    method_options: dict[str, Any] = field(default_factory=dict)
    """Overrides of the method's config (nested dicts), e.g. ``{"update_every": 1}``."""
    budget_ratio: float = 0.25
    """Queries released per learner env step (0 = none; ``inf`` = unlimited)."""
    max_queries: int | None = None
    seed: int = 0
    data: DataConfig = field(default_factory=DataConfig)
    schedule: ScheduleConfig = field(default_factory=ScheduleConfig)
    evaluation: EvaluationConfig = field(default_factory=EvaluationConfig)
    ppo: PPOConfig = field(default_factory=PPOConfig)
    device: str = "cpu"

    def __post_init__(self) -> None:
        Budget(self.budget_ratio, self.max_queries)  # one-line errors for bad budgets
        validate_method_options(self.method, self.method_options)  # and bad methods, options
        groups = {"data": DataConfig, "schedule": ScheduleConfig, "evaluation": EvaluationConfig}
        for name, kind in groups.items():
            if not isinstance(getattr(self, name), kind):
                raise HoilError(f"{name} must be a {kind.__name__}, got {getattr(self, name)!r}")
        if self.evaluation.diagnostics and not make_method(
            self.method, self.method_options
        ).offers_hon_labels(self.budget):
            raise HoilError(
                f"--diagnostics reads H/O/N labels from D_w1, which {self.method} does not have "
                "at this budget (methods with importance weights, rejection or queries do)"
            )
        check_ppo_config(self.ppo)
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise HoilError(f"seed must be an integer >= 0, got {self.seed!r}")
        try:
            torch.device(self.device)
        except (RuntimeError, TypeError):
            raise HoilError(f"device must be cpu, cuda or cuda:N, got {self.device!r}") from None

    @property
    def budget(self) -> Budget:
        return Budget(self.budget_ratio, self.max_queries)

    @property
    def segments(self) -> tuple[int, int]:
        """``(segment, n_segments)``: the env steps of one segment, ``schedule.segment_steps``
        rounded up to whole rollouts of ``ppo.n_steps * ppo.n_envs`` steps, and how many
        segments cover ``schedule.steps`` (the last may pass it). What a run trains, and so
        what decides whether another ``schedule.steps`` extends a run or would cut it."""
        rollout = self.ppo.n_steps * self.ppo.n_envs
        segment = -(-self.schedule.segment_steps // rollout) * rollout
        return segment, -(-self.schedule.steps // segment)

    @property
    def queries(self) -> bool:
        """Whether the method ever asks the oracle at this budget (if not, the budget
        does not apply, and the run's name and titles carry none)."""
        return make_method(self.method, self.method_options).will_query(self.budget)

    @property
    def name(self) -> str:
        """``iwre-Hopper-v5-b0.25-seed0``; ``gail-Hopper-v5-seed0`` for a method
        that never queries (the default run folder's name, and the figures' title)."""
        env = load_split(self.env).name
        if not self.queries:
            return f"{self.method}-{env}-seed{self.seed}"
        ratio = "inf" if math.isinf(self.budget_ratio) else f"{self.budget_ratio:g}"
        return f"{self.method}-{env}-b{ratio}-seed{self.seed}"

    @property
    def title(self) -> str:
        """The figures' title: method, env, budget (if it queries) and seed."""
        env = load_split(self.env).name
        budget = f", budget {self.budget_ratio:g}" if self.queries else ""
        return f"{self.method} on {env}{budget}, seed {self.seed}"

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["env"] = load_split(self.env).name
        out["ppo"]["net_arch"] = list(self.ppo.net_arch)
        return out

    @classmethod
    def from_dict(cls, raw: dict[str, Any], where: str = "run config") -> RunConfig:
        """A config from plain values (a run's ``config.json``, a file), each checked
        against its field (see :mod:`hoil.config`)."""
        return build_config(cls, raw, where)

    def overridden(self, overrides: dict[str, Any], where: str = "--set") -> RunConfig:
        """This config with the nested ``overrides`` in place (``{"ppo": {"n_envs": 4}}``)."""
        return build_config(type(self), overrides, where, base=self) if overrides else self


def check_ppo_config(ppo: PPOConfig) -> None:
    """One-line :class:`HoilError` for PPO settings that SB3 would refuse (or that
    make no sense) once the run has started."""
    if not isinstance(ppo, PPOConfig):
        raise HoilError(f"ppo must be a PPOConfig, got {ppo!r}")

    def refuse(name: str, what: str) -> None:
        raise HoilError(f"ppo.{name} must be {what}, got {getattr(ppo, name)!r}")

    def integer(value: Any) -> bool:
        return isinstance(value, int) and not isinstance(value, bool)

    for name in ("n_envs", "n_steps", "n_epochs"):
        if not integer(getattr(ppo, name)) or getattr(ppo, name) < 1:
            refuse(name, "a positive integer")
    if not integer(ppo.batch_size) or ppo.batch_size < 2:  # SB3 normalises advantages per batch
        refuse("batch_size", "an integer >= 2")
    if ppo.n_envs * ppo.n_steps < 2:
        raise HoilError(f"ppo: a rollout (n_envs x n_steps = {ppo.n_envs * ppo.n_steps}) "
                        "must hold at least 2 steps")  # fmt: skip
    checks = {
        "learning_rate": (lambda v: v >= 0, ">= 0"),
        "gamma": (lambda v: 0 <= v <= 1, "in [0, 1]"),
        "gae_lambda": (lambda v: 0 <= v <= 1, "in [0, 1]"),
        "clip_range": (lambda v: v > 0, "> 0"),
        "ent_coef": (lambda v: True, "(finite)"),
        "vf_coef": (lambda v: v >= 0, ">= 0"),
        "max_grad_norm": (lambda v: v > 0, "> 0"),
    }
    for name, (ok, what) in checks.items():
        value = getattr(ppo, name)
        number = isinstance(value, int | float) and not isinstance(value, bool)
        if not number or not math.isfinite(value) or not ok(value):
            refuse(name, f"a number {what}")
    arch = ppo.net_arch
    if not isinstance(arch, tuple | list) or not all(integer(n) and n >= 1 for n in arch):
        refuse("net_arch", "a list of positive layer widths")
    if ppo.activation not in ACTIVATIONS:
        refuse("activation", f"one of {', '.join(ACTIVATIONS)}")
    if ppo.learning_rate_schedule not in LEARNING_RATE_SCHEDULES:
        refuse("learning_rate_schedule", f"one of {', '.join(LEARNING_RATE_SCHEDULES)}")
    for name in ("normalize_observations", "normalizer_from_pi1"):
        if not isinstance(getattr(ppo, name), bool):
            refuse(name, "true or false")
    scale = ppo.observation_scale
    if scale is not None:
        number = isinstance(scale, int | float) and not isinstance(scale, bool)
        if not number or not math.isfinite(scale) or scale <= 0:
            refuse("observation_scale", "a number > 0 or none")
        if not ppo.normalize_observations:
            raise HoilError(
                "ppo.observation_scale is how observations are normalised: it needs "
                "ppo.normalize_observations = true"
            )


def flat_config(tree: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """``{"data": {"demos": 20}}`` -> ``{"data.demos": 20}`` (method options stay whole)."""
    out: dict[str, Any] = {}
    for key, value in tree.items():
        if isinstance(value, dict) and key != "method_options":
            out.update(flat_config(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def changed_fields(mine: dict[str, Any], theirs: dict[str, Any]) -> list[str]:
    """The dotted names of the fields in which two config trees (as JSON holds them)
    differ, sorted; a field only one of them has counts as changed."""
    mine, theirs = flat_config(mine), flat_config(theirs)
    return sorted(k for k in mine.keys() | theirs.keys() if mine.get(k) != theirs.get(k))


def as_recorded(config: RunConfig) -> dict[str, Any]:
    """``config`` as config.json holds it: JSON's view of its dict (tuples as lists), so
    that it compares field by field with a recorded one."""
    return json.loads(json.dumps(config.to_dict()))


def with_later_defaults(recorded: dict[str, Any]) -> dict[str, Any]:
    """A recorded run config (config.json's ``config``) as this version writes it, in
    JSON's terms: the fields added after it was recorded at their defaults, which are
    the behaviour it was trained with (a new field's default keeps the old behaviour).
    Raises (:class:`HoilError`, ``ValueError``, ``TypeError``, ``KeyError``) where it
    does not parse, a field this version does not know included."""
    return as_recorded(RunConfig.from_dict(recorded))
