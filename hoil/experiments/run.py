"""One run: a config in, a run folder out; killed at any point, it resumes to the same numbers.

A run is cut into *segments* of ``segment_steps`` env steps. Each segment starts
by resetting every sub-env from seeds derived from (run seed, segment index),
trains, evaluates the policy on the true env in the learner view, and ends
with a checkpoint. Because a segment's start state is fully determined by the
checkpoint (weights, optimisers, normaliser, oracle, method state, random
generators) and by fresh seeded resets, a run resumed from a checkpoint
continues exactly as the uninterrupted run did. The cost is an episode cut
every segment (bootstrapped like a time-out), the same in both.

Run folder::

    config.json       the resolved config, versions, command
    metrics.csv       one row per segment: step, evaluation, oracle, method numbers
    sb3/              SB3's logger output (progress.csv; TensorBoard if installed)
    checkpoint/       the latest complete checkpoint; state.json is written last
    policy.zip        the final policy (``stable_baselines3.PPO.load`` reads it)
    vecnormalize.pkl  its observation normaliser (``VecNormalize.load``)
"""

from __future__ import annotations

import csv
import io
import json
import pickle
import random
import sys
import time
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.callbacks import BaseCallback

from hoil.algorithms.core import PPOConfig, build_learner
from hoil.algorithms.registry import make_method
from hoil.data.datasets import load_demonstrations, load_evolving
from hoil.errors import HoilError
from hoil.io import atomic_write, atomic_write_text
from hoil.oracle import Budget
from hoil.splits import load_split
from hoil.versions import versions
from hoil.zoo.acting import evaluate_episodes

EVAL_SEED = 3_000_000
"""Evaluation episodes start from seeds EVAL_SEED + i (the zoo used 1e6 and 2e6)."""
EVAL_MAX_STEPS: int | None = None
"""Cap on an evaluation episode's steps (``None``: the env's own limit)."""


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
    diagnostics: bool = False
    """Log IWRE's H/O/N curves (privileged: evaluation harness only, see
    :mod:`hoil.experiments.diagnostics`)."""
    ppo: PPOConfig = field(default_factory=PPOConfig)
    device: str = "cpu"

    def __post_init__(self) -> None:
        Budget(self.budget_ratio, self.max_queries)  # one-line errors for bad budgets
        make_method(self.method, self.method_options)  # and for bad methods or options
        for name in ("steps", "demos", "evolving", "segment_steps", "eval_episodes"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise HoilError(f"{name} must be a positive integer, got {value!r}")
        if self.seed < 0:
            raise HoilError(f"seed must be >= 0, got {self.seed}")

    @property
    def budget(self) -> Budget:
        return Budget(self.budget_ratio, self.max_queries)

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["env"] = load_split(self.env).name
        out["ppo"]["net_arch"] = list(self.ppo.net_arch)
        return out

    @classmethod
    def from_dict(cls, raw: dict[str, Any]) -> RunConfig:
        raw = dict(raw)
        ppo = dict(raw.pop("ppo", {}))
        if "net_arch" in ppo:
            ppo["net_arch"] = tuple(ppo["net_arch"])
        known = {f.name for f in fields(cls)}
        unknown = set(raw) - known
        if unknown:
            raise HoilError(f"unknown run config keys: {', '.join(sorted(unknown))}")
        return cls(**raw, ppo=PPOConfig(**ppo))


_NOT_SAVED = ["rollout_buffer_class", "rollout_buffer_kwargs"]
"""The hook (and the env it reads keys from) stay out of saved models: a saved
policy is a plain PPO that ``PPO.load`` reads without hoil's method objects."""


def _reference_returns(split_name: str) -> tuple[float, float] | None:
    """(random, expert) returns of the zoo's card, for normalised scores."""
    from hoil.splits.registry import base_split_name
    from hoil.zoo.shipped import read_card

    try:
        policies = read_card(base_split_name(split_name))["policies"]
    except HoilError:
        return None
    return policies["random"]["return_mean"], policies["expert"]["return_mean"]


def _rng_state(generator: torch.Generator) -> dict[str, Any]:
    return {
        "torch": torch.get_rng_state(),
        "numpy": np.random.get_state(),
        "python": random.getstate(),
        "method": generator.get_state(),
    }


def _set_rng_state(state: dict[str, Any], generator: torch.Generator) -> None:
    torch.set_rng_state(state["torch"])
    np.random.set_state(state["numpy"])
    random.setstate(state["python"])
    generator.set_state(state["method"])


def _torch_bytes(obj: Any) -> bytes:
    buffer = io.BytesIO()
    torch.save(obj, buffer)
    return buffer.getvalue()


class _RunCallback(BaseCallback):
    """SB3 callback of a run: the progress bar, and the method's and the oracle's
    numbers into SB3's logger (CSV, TensorBoard) after every rollout."""

    def __init__(self, run: Run) -> None:
        super().__init__()
        self.run = run

    def _on_step(self) -> bool:
        if self.run.progress is not None:
            self.run.progress.update(self.training_env.num_envs)
        return True

    def _on_rollout_end(self) -> None:
        numbers = {**self.run.method.metrics(), **self.run.context.oracle.metrics()}
        for key, value in numbers.items():
            self.logger.record(key, value)


class Run:
    """A run folder and the learner it trains."""

    def __init__(
        self, config: RunConfig, out_dir: Path, log: Any = print, progress: bool = False
    ) -> None:
        self.config = config
        self.out = Path(out_dir)
        self.log = log
        self.progress = None
        self._show_progress = progress
        self.split = load_split(config.env)

    # ------------------------------------------------------------------ setup

    def _check_or_write_config(self) -> None:
        path = self.out / "config.json"
        mine = self.config.to_dict()
        if path.exists():
            try:
                theirs = json.loads(path.read_text())["config"]
            except (OSError, ValueError, KeyError) as err:
                raise HoilError(f"{path}: unreadable run config ({err})") from None
            mine_json = json.loads(json.dumps(mine))
            changed = sorted(
                k for k in mine_json if k != "steps" and theirs.get(k) != mine_json[k]
            )  # a run may be extended to more steps, nothing else may change
            if changed:
                raise HoilError(
                    f"{self.out}: holds a run with another config ({', '.join(changed)}); "
                    "use another --out or the same settings"
                )
            return
        self.out.mkdir(parents=True, exist_ok=True)
        record = {"config": mine, "command": " ".join(sys.argv), "versions": versions()}
        atomic_write_text(path, json.dumps(record, indent=2))

    def _build(self) -> None:
        c = self.config
        demos = load_demonstrations(self.split, c.demos, c.seed, c.expert)
        evolving = load_evolving(self.split, c.evolving, c.seed, c.pi1)
        torch.manual_seed(c.seed)
        self.method = make_method(c.method, c.method_options)
        self.model, self.context = build_learner(
            self.split, self.method, demos, evolving, c.budget, c.ppo, c.seed, c.device
        )
        from stable_baselines3.common.logger import configure

        formats = ["csv"]
        try:
            import tensorboard  # noqa: F401

            formats.append("tensorboard")
        except ImportError:
            pass
        self.model.set_logger(configure(str(self.out / "sb3"), formats))
        self.rollout = c.ppo.n_steps * c.ppo.n_envs
        self.segment = -(-c.segment_steps // self.rollout) * self.rollout
        self.n_segments = -(-c.steps // self.segment)

    # ------------------------------------------------------------ checkpoints

    def _save_checkpoint(self, segment: int, rows: list[dict[str, Any]]) -> None:
        ckpt = self.out / "checkpoint"
        ckpt.mkdir(exist_ok=True)
        venv = self.model.get_env()
        tag = f"{segment:05d}"
        files = {
            f"model-{tag}.zip": None,
            f"normalizer-{tag}.pkl": pickle.dumps((venv.obs_rms, venv.ret_rms)),
            f"method-{tag}.pt": _torch_bytes(self.method.state_dict()),
            f"rng-{tag}.pt": _torch_bytes(_rng_state(self.context.generator)),
        }
        buffer = io.BytesIO()
        self.model.save(buffer, exclude=_NOT_SAVED)
        files[f"model-{tag}.zip"] = buffer.getvalue()
        for name, data in files.items():
            atomic_write(ckpt / name, lambda handle, data=data: handle.write(data))
        self.context.oracle.save(ckpt / f"oracle-{tag}.npz")
        state = {"segment": segment, "step": self.model.num_timesteps, "tag": tag, "rows": rows}
        atomic_write_text(ckpt / "state.json", json.dumps(state, indent=1))
        for old in ckpt.iterdir():  # the previous checkpoint's files
            if old.name != "state.json" and tag not in old.name:
                old.unlink(missing_ok=True)

    def _load_checkpoint(self) -> tuple[int, list[dict[str, Any]]]:
        path = self.out / "checkpoint" / "state.json"
        if not path.exists():
            return 0, []
        try:
            state = json.loads(path.read_text())
            ckpt, tag = self.out / "checkpoint", state["tag"]
            self.model.set_parameters(str(ckpt / f"model-{tag}.zip"), exact_match=True)
            self.model.num_timesteps = state["step"]
            venv = self.model.get_env()
            venv.obs_rms, venv.ret_rms = pickle.loads((ckpt / f"normalizer-{tag}.pkl").read_bytes())
            self.method.load_state_dict(torch.load(ckpt / f"method-{tag}.pt", weights_only=False))
            self.context.oracle.load(ckpt / f"oracle-{tag}.npz")
            rng = torch.load(ckpt / f"rng-{tag}.pt", weights_only=False)
        except (OSError, ValueError, KeyError, pickle.UnpicklingError, RuntimeError) as err:
            raise HoilError(f"{path.parent}: unreadable checkpoint ({err})") from None
        _set_rng_state(rng, self.context.generator)
        self.log(f"{self.out}: resuming after segment {state['segment']} (step {state['step']:,})")
        return state["segment"] + 1, state["rows"]

    # --------------------------------------------------------------- training

    def _start_segment(self, segment: int) -> None:
        """Reset every sub-env from seeds of (run seed, segment): see the module docstring."""
        venv = self.model.get_env()
        venv.seed(self.config.seed * 100_003 + segment * 1_009)
        self.model._last_obs = venv.reset()
        self.model._last_episode_starts = np.ones(venv.num_envs, dtype=bool)

    def _evaluate(self) -> dict[str, float]:
        venv = self.model.get_env()
        policy = self.model.policy

        def act(obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
            actions, _ = policy.predict(venv.normalize_obs(obs), deterministic=True)
            return actions

        returns, lengths = evaluate_episodes(
            act, self.split, "learner", self.config.eval_episodes, EVAL_SEED, EVAL_MAX_STEPS
        )
        row = {
            "eval/return_mean": float(returns.mean()),
            "eval/return_std": float(returns.std()),
            "eval/length_mean": float(lengths.mean()),
        }
        reference = _reference_returns(self.split.name)
        if reference is not None:
            low, high = reference
            row["eval/normalised"] = (row["eval/return_mean"] - low) / (high - low)
        if self.config.diagnostics and getattr(self.method, "d1", None) is not None:
            from hoil.experiments.diagnostics import iwre_hon, rollout_both_views

            views = rollout_both_views(self.split, act, 2, EVAL_SEED, EVAL_MAX_STEPS)
            row.update(iwre_hon(self.method, venv.normalize_obs, views))
        return row

    def _write_metrics(self, rows: list[dict[str, Any]]) -> None:
        columns = list(dict.fromkeys(k for row in rows for k in row))
        text = io.StringIO()
        writer = csv.DictWriter(text, fieldnames=columns)
        writer.writeheader()
        writer.writerows(rows)
        atomic_write_text(self.out / "metrics.csv", text.getvalue())
        self._plot(rows)

    def _plot(self, rows: list[dict[str, Any]]) -> None:
        """``learning_curve.png`` (and ``hon.png`` with diagnostics), redrawn with the
        metrics so that an interrupted run has figures up to its last evaluation."""
        from hoil.experiments.plots import has_hon, plot_hon, plot_learning_curve

        c = self.config
        title = f"{c.method} on {self.split.name}, budget {c.budget_ratio:g}, seed {c.seed}"
        reference = _reference_returns(self.split.name)
        references = None if reference is None else {"expert": reference[1],
                                                     "random": reference[0]}  # fmt: skip
        plot_learning_curve(rows, self.out / "learning_curve.png", title, references)
        if has_hon(rows):
            plot_hon(rows, self.out / "hon.png", title)

    def _train_offline(self) -> list[dict[str, Any]]:
        """BC: fit the policy on the data (normaliser from pi_1's O_L), evaluate once."""
        started = time.monotonic()
        venv = self.model.get_env()
        data = self.context.evolving.learner_observations
        venv.obs_rms.mean, venv.obs_rms.var = data.mean(0), data.var(0)
        venv.obs_rms.count = float(len(data))
        self.method.fit_policy(self.model.policy, self.context)  # type: ignore[attr-defined]
        row = {
            "step": 0,
            **self._evaluate(),
            **self.context.oracle.metrics(),
            **self.method.metrics(),
            "time/wall_s": round(time.monotonic() - started, 1),
        }
        self._write_metrics([row])
        self._save_policy()
        self.log(f"{self.config.method} {self.split.name}: return {row['eval/return_mean']:.1f}")
        return [row]

    def train(self, resume: bool = False) -> list[dict[str, Any]]:
        """Train to ``config.steps``; returns the metric rows.

        A folder that holds a checkpoint is continued only with ``resume=True``
        (so that a second run cannot silently mix into a first one).
        """
        has_checkpoint = (self.out / "checkpoint" / "state.json").exists()
        if has_checkpoint and not resume:
            raise HoilError(f"{self.out}: holds a run; pass --resume to continue it")
        self._check_or_write_config()
        self._build()
        if self.method.offline:
            return self._train_offline()
        start, rows = self._load_checkpoint()
        if self._show_progress:
            from tqdm import tqdm

            self.progress = tqdm(
                total=self.n_segments * self.segment,
                initial=start * self.segment,
                unit="step",
                desc=f"{self.config.method} {self.split.name}",
                dynamic_ncols=True,
            )
        started = time.monotonic()
        wall_before = rows[-1]["time/wall_s"] if rows else 0.0
        for segment in range(start, self.n_segments):
            self._start_segment(segment)
            self.model.learn(self.segment, callback=_RunCallback(self), reset_num_timesteps=False)
            row = {
                "step": self.model.num_timesteps,
                **self._evaluate(),
                **self.context.oracle.metrics(),
                **self.method.metrics(),
                "time/wall_s": round(wall_before + time.monotonic() - started, 1),
            }
            rows.append(row)
            self._write_metrics(rows)
            self._save_checkpoint(segment, rows)
            self.log(
                f"{self.config.method} {self.split.name} seed {self.config.seed}: "
                f"step {row['step']:>9,}  return {row['eval/return_mean']:9.1f}  "
                f"queries {row['oracle/queries_used']:,}"
            )
        if self.progress is not None:
            self.progress.close()
        self._save_policy()
        return rows

    def _save_policy(self) -> None:
        """The final policy (a plain SB3 PPO zip) and its observation normaliser."""
        self.model.save(self.out / "policy.zip", exclude=_NOT_SAVED)
        self.model.get_env().save(str(self.out / "vecnormalize.pkl"))
