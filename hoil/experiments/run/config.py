"""A run's config: :class:`RunConfig`, everything that determines a run's numbers,
checked as it is made (one-line :class:`~hoil.errors.HoilError` for a bad value)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import torch

from hoil.algorithms.core import PPOConfig
from hoil.algorithms.registry import make_method, validate_method_options
from hoil.config import build_config
from hoil.errors import HoilError
from hoil.oracle import Budget
from hoil.splits import load_split

EVAL_SEED = 3_000_000
"""Evaluation episodes start from seeds EVAL_SEED + i (the zoo used 1e6 and 2e6)."""


@dataclass(frozen=True)
class RunConfig:
    """Everything that determines a run's numbers."""

    env: str = "Hopper"
    """Split name (``Hopper``, ``Hopper-v5``, a split file)."""
    method: str = "iwre"
    method_options: dict[str, Any] = field(default_factory=dict)
    """Overrides of the method's config (nested dicts), e.g. ``{"update_every": 1}``."""
    budget_ratio: float = 0.25
    """Queries released per learner env step (0 = none; ``inf`` = unlimited)."""
    max_queries: int | None = None
    steps: int = 1_000_000
    seed: int = 0
    demos: int = 20
    """Expert trajectories (O_E)."""
    evolving: int = 20
    """pi_1 trajectories (both views)."""
    expert: str = "expert"
    """Zoo expert of the demonstrations: ``expert`` or ``paper`` (the paper's strength)."""
    pi1: str = "pi1"
    segment_steps: int = 50_000
    """Env steps between evaluations and checkpoints (rounded up to whole rollouts)."""
    eval_episodes: int = 10
    eval_max_steps: int | None = None
    """Cap on an evaluation episode's steps (``None``: the env's own limit)."""
    diagnostics: bool = False
    """Log IWRE's H/O/N curves (privileged: evaluation harness only, see
    :mod:`hoil.experiments.diagnostics`)."""
    ppo: PPOConfig = field(default_factory=PPOConfig)
    device: str = "cpu"

    def __post_init__(self) -> None:
        Budget(self.budget_ratio, self.max_queries)  # one-line errors for bad budgets
        validate_method_options(self.method, self.method_options)  # and bad methods, options
        if self.diagnostics and not make_method(self.method, self.method_options).offers_hon_labels(
            self.budget
        ):
            raise HoilError(
                f"--diagnostics reads H/O/N labels from D_w1, which {self.method} does not have "
                "at this budget (methods with importance weights, rejection or queries do)"
            )
        check_ppo_config(self.ppo)
        for name in ("steps", "demos", "evolving", "segment_steps", "eval_episodes"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise HoilError(f"{name} must be a positive integer, got {value!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise HoilError(f"seed must be an integer >= 0, got {self.seed!r}")
        try:
            torch.device(self.device)
        except (RuntimeError, TypeError):
            raise HoilError(f"device must be cpu, cuda or cuda:N, got {self.device!r}") from None

    @property
    def budget(self) -> Budget:
        return Budget(self.budget_ratio, self.max_queries)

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
    if not isinstance(ppo.normalize_observations, bool):
        refuse("normalize_observations", "true or false")
