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

A resume keeps every log whole: SB3's ``progress.csv`` is cut back to the rows of
the checkpoint it resumes (the rows a killed run wrote after it are dropped) and
appended to, and the logger's pending numbers, episode buffers and update count
are part of the checkpoint, so the resumed run's log equals the uninterrupted
run's row for row (but for the wall-time columns :data:`SB3_WALL_TIME`).

Nothing is written before everything is checked: the config, the data, the
learner, and on a resume the whole checkpoint (each file against its checksum
in ``state.json``) and the thread count. A refused command changes no file. A
folder without a checkpoint holds no run yet: a command with another config
starts afresh there (a run that failed before its first checkpoint does not
refuse the corrected command).
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import pickle
import random
import sys
import time
from collections import deque
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import (
    Figure,
    FormatUnsupportedError,
    HParam,
    Image,
    KVWriter,
    Logger,
    TensorBoardOutputFormat,
    Video,
    filter_excluded_keys,
)

from hoil.algorithms.core import PPOConfig, build_learner
from hoil.algorithms.registry import make_method, validate_method_options
from hoil.config import build_config
from hoil.data.datasets import load_demonstrations, load_evolving
from hoil.errors import HoilError
from hoil.io import atomic_write, atomic_write_text
from hoil.oracle import Budget, QueryOracle
from hoil.splits import load_split
from hoil.versions import runtime, versions
from hoil.zoo.acting import evaluate_episodes

EVAL_SEED = 3_000_000
"""Evaluation episodes start from seeds EVAL_SEED + i (the zoo used 1e6 and 2e6)."""
SB3_WALL_TIME = ("time/fps", "time/time_elapsed")
"""The columns of ``sb3/progress.csv`` that measure wall time (the others repeat)."""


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


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _state_checksum(state: dict[str, Any]) -> str:
    """The checksum of ``state.json``'s own content (every key but ``checksum``)."""
    content = {k: v for k, v in state.items() if k != "checksum"}
    return _sha256(json.dumps(content, sort_keys=True).encode("utf-8"))


def _one_line(err: BaseException) -> str:
    lines = str(err).strip().splitlines()
    first = lines[0].strip() if lines else ""
    first = first if len(first) <= 200 else first[:197] + "..."
    return f"{type(err).__name__}: {first}" if first else type(err).__name__


class _ProgressCSV(KVWriter):
    """SB3's CSV log (``CSVOutputFormat``'s format), but resumable.

    It opens ``path`` keeping its header and first ``keep_rows`` rows (``None``:
    all; ``0``: a new file) and appends; a row with new keys rewrites the file
    whole, atomically, with the new columns at the end (in the order the keys
    were recorded, so two runs of one config write the same header). ``rows``
    counts the rows the file holds: a checkpoint records it.
    """

    separator = ","
    quotechar = '"'

    def __init__(self, path: Path, keep_rows: int | None) -> None:
        self.path = Path(path)
        self.keys: list[str] = []
        self.rows = 0
        if keep_rows == 0 or not self.path.exists():
            self.file = open(self.path, "w")  # noqa: SIM115 (closed by close())
            return
        text = self.path.read_text()
        lines = text.split("\n")[:-1]  # whole lines only: a killed write leaves a part
        header, data = lines[:1], lines[1:]
        if keep_rows is not None:
            data = data[:keep_rows]
        self.keys = header[0].split(self.separator) if header and header[0] else []
        self.rows = len(data)
        kept = "".join(line + "\n" for line in header + data)
        if kept != text:
            atomic_write_text(self.path, kept)
        self.file = open(self.path, "a")  # noqa: SIM115

    def write(
        self, key_values: dict[str, Any], key_excluded: dict[str, tuple[str, ...]], step: int = 0
    ) -> None:
        key_values = filter_excluded_keys(key_values, key_excluded, "csv")
        extra = [key for key in key_values if key not in self.keys]
        if extra:
            self.file.close()
            lines = self.path.read_text().split("\n")[:-1]
            self.keys.extend(extra)
            padding = self.separator * len(extra)
            text = "".join(
                line + "\n"
                for line in [self.separator.join(self.keys)] + [row + padding for row in lines[1:]]
            )
            atomic_write_text(self.path, text)
            self.file = open(self.path, "a")  # noqa: SIM115
        cells = (self._cell(key_values.get(key)) for key in self.keys)
        self.file.write(self.separator.join(cells) + "\n")
        self.file.flush()
        self.rows += 1

    def _cell(self, value: Any) -> str:
        for kind, name in ((Video, "video"), (Figure, "figure"), (Image, "image"),
                           (HParam, "hparam")):  # fmt: skip
            if isinstance(value, kind):
                raise FormatUnsupportedError(["csv"], name)
        if isinstance(value, str):
            escaped = value.replace(self.quotechar, self.quotechar * 2)
            return self.quotechar + escaped + self.quotechar
        return "" if value is None else str(value)

    def close(self) -> None:
        self.file.close()


class _TensorBoard(TensorBoardOutputFormat):
    """SB3's TensorBoard log; a resumed one purges the events a killed run wrote
    after its checkpoint (TensorBoard hides earlier files' events from
    ``purge_step`` on)."""

    def __init__(self, folder: str, purge_step: int | None) -> None:
        from torch.utils.tensorboard import SummaryWriter

        self.writer = SummaryWriter(log_dir=folder, purge_step=purge_step)
        self._is_closed = False


def _tensorboard_installed() -> bool:
    try:
        import tensorboard  # noqa: F401
    except ImportError:
        return False
    return True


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

    def _check_config(self, has_checkpoint: bool) -> dict[str, Any] | None:
        """The record of ``config.json`` if this folder holds a run of this config;
        ``None`` if it holds no run yet (no checkpoint: whatever config it names, the
        run starts afresh). Raises if it holds a run of another config."""
        path = self.out / "config.json"
        if not path.exists():
            if has_checkpoint:
                raise HoilError(f"{path}: missing beside a checkpoint (whose run is it?)")
            return None
        try:
            record = json.loads(path.read_text())
            theirs = record["config"]
            if not isinstance(theirs, dict):
                raise ValueError("config is not a JSON object")
        except (OSError, UnicodeError, ValueError, KeyError, TypeError) as err:
            if has_checkpoint:
                raise HoilError(f"{path}: unreadable run config ({_one_line(err)})") from None
            return None
        mine = json.loads(json.dumps(self.config.to_dict()))
        changed = sorted(
            k for k in mine if k != "steps" and theirs.get(k) != mine[k]
        )  # a run may be extended to more steps, nothing else may change
        if changed and has_checkpoint:
            raise HoilError(
                f"{self.out}: holds a run with another config ({', '.join(changed)}); "
                "use another --out or the same settings"
            )
        if changed:
            self.log(
                f"{self.out}: its run of another config ({', '.join(changed)}) stopped "
                "before its first checkpoint; starting this one afresh"
            )
            return None
        return record

    def _check_threads(self, record: dict[str, Any]) -> None:
        """Refuse to resume under another torch thread count (its sums round otherwise)."""
        recorded = (record.get("runtime") or {}).get("torch_threads")
        now = torch.get_num_threads()
        if recorded is not None and recorded != now:
            raise HoilError(
                f"{self.out}: the run was trained with {recorded} torch thread(s), this "
                f"process has {now}; resume it with --threads {recorded} (the same thread "
                "count keeps a resumed run's numbers exact)"
            )

    def _start_afresh(self) -> None:
        """Write ``config.json``; remove what an earlier try (of a run that never
        reached its first checkpoint) left, so that nothing stale sits beside it."""
        self.out.mkdir(parents=True, exist_ok=True)
        for name in ("metrics.csv", "learning_curve.png", "hon.png", "policy.zip",
                     "vecnormalize.pkl", "sb3/progress.csv"):  # fmt: skip
            (self.out / name).unlink(missing_ok=True)
        if (self.out / "sb3").is_dir():
            for events in (self.out / "sb3").glob("events.out.tfevents.*"):
                events.unlink(missing_ok=True)
        record = {
            "config": self.config.to_dict(),
            "command": " ".join(sys.argv),
            "versions": versions(),
            "runtime": runtime(),
        }
        atomic_write_text(self.out / "config.json", json.dumps(record, indent=2))

    def _build(self) -> None:
        """Data, method, oracle, learner: everything but files (nothing is written)."""
        c = self.config
        demos = load_demonstrations(self.split, c.demos, c.seed, c.expert)
        evolving = load_evolving(self.split, c.evolving, c.seed, c.pi1)
        torch.manual_seed(c.seed)
        self.method = make_method(c.method, c.method_options)
        # The run owns the oracle (its checkpoint is the run's); the method sees
        # only its query access (context.oracle).
        self.oracle = QueryOracle(c.budget)
        self.model, self.context = build_learner(
            self.split,
            self.method,
            demos,
            evolving,
            c.budget,
            c.ppo,
            c.seed,
            c.device,
            oracle=self.oracle,
        )
        self.rollout = c.ppo.n_steps * c.ppo.n_envs
        self.segment = -(-c.segment_steps // self.rollout) * self.rollout
        self.n_segments = -(-c.steps // self.segment)
        self._pending_log: dict[str, Any] = {}

    def _configure_logger(self, state: dict[str, Any] | None) -> None:
        """SB3's logger into ``sb3/``: a new log, or (resuming ``state``) the log cut
        back to the checkpoint's rows, with the numbers it had not written yet."""
        folder = self.out / "sb3"
        folder.mkdir(parents=True, exist_ok=True)
        keep = 0 if state is None else state.get("sb3_rows")  # None: a checkpoint of old
        self._csv = _ProgressCSV(folder / "progress.csv", keep)
        formats: list[KVWriter] = [self._csv]
        if _tensorboard_installed():
            formats.append(_TensorBoard(str(folder), None if state is None else state["step"] + 1))
        logger = Logger(folder=str(folder), output_formats=formats)
        for name in ("name_to_value", "name_to_count", "name_to_excluded"):
            getattr(logger, name).update(self._pending_log.get(name, {}))
        self.model.set_logger(logger)

    # ------------------------------------------------------------ checkpoints

    def _log_state(self) -> dict[str, Any]:
        """What SB3's log needs to go on as if uninterrupted: the numbers recorded
        but not written yet (the last update's ``train/``), the episode buffers
        behind ``rollout/ep_rew_mean``, the update count."""
        logger, model = self.model.logger, self.model
        return {
            "name_to_value": dict(logger.name_to_value),
            "name_to_count": dict(logger.name_to_count),
            "name_to_excluded": dict(logger.name_to_excluded),
            "ep_info_buffer": list(model.ep_info_buffer or []),
            "ep_success_buffer": list(model.ep_success_buffer or []),
            "n_updates": model._n_updates,
        }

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
            f"sb3-{tag}.pkl": pickle.dumps(self._log_state()),
        }
        buffer = io.BytesIO()
        self.model.save(buffer, exclude=_NOT_SAVED)
        files[f"model-{tag}.zip"] = buffer.getvalue()
        for name, data in files.items():
            atomic_write(ckpt / name, lambda handle, data=data: handle.write(data))
        self.oracle.save(ckpt / f"oracle-{tag}.npz")
        checksums = {name: _sha256(data) for name, data in files.items()}
        checksums[f"oracle-{tag}.npz"] = _sha256((ckpt / f"oracle-{tag}.npz").read_bytes())
        state = {
            "segment": segment,
            "step": self.model.num_timesteps,
            "tag": tag,
            "rows": rows,
            "sb3_rows": self._csv.rows,
            "files": checksums,
        }
        state["checksum"] = _state_checksum(state)
        atomic_write_text(ckpt / "state.json", json.dumps(state, indent=1))
        for old in ckpt.iterdir():  # the previous checkpoint's files
            if old.name != "state.json" and tag not in old.name:
                old.unlink(missing_ok=True)

    def _read_state(self) -> dict[str, Any]:
        """``checkpoint/state.json``, checked (one-line errors that name it)."""
        path = self.out / "checkpoint" / "state.json"
        try:
            state = json.loads(path.read_text())
            if not isinstance(state, dict):
                raise ValueError("not a JSON object")
            if "checksum" in state and state["checksum"] != _state_checksum(state):
                raise ValueError("its content does not match its checksum")
            segment, step, tag, rows = state["segment"], state["step"], state["tag"], state["rows"]
            offline = state.get("offline", False)
            if not isinstance(segment, int) or isinstance(segment, bool) or segment < 0:
                raise ValueError(f"segment {segment!r}")
            if not isinstance(step, int) or isinstance(step, bool) or step < 0:
                raise ValueError(f"step {step!r}")
            if tag != ("offline" if offline else f"{segment:05d}"):
                raise ValueError(f"tag {tag!r} of segment {segment}")
            if not isinstance(rows, list) or len(rows) != segment + 1:
                raise ValueError(f"{segment + 1} metric rows expected")
            if not all(isinstance(row, dict) for row in rows):
                raise ValueError("a metric row is not a JSON object")
            if offline != self.method.offline:
                raise ValueError("a checkpoint of an offline method" if offline else "not offline")
            if not isinstance(state.get("files", {}), dict):
                raise ValueError("files is not a JSON object")
        except Exception as err:  # whatever it is, the file is unusable
            raise HoilError(f"{path}: unreadable checkpoint ({_one_line(err)})") from None
        return state

    def _load_checkpoint(self, state: dict[str, Any]) -> tuple[int, list[dict[str, Any]]]:
        """Restore the learner from the checkpoint of ``state``: each file is checked
        against its checksum, then read; an error names the file and is one line."""
        ckpt, tag = self.out / "checkpoint", state["tag"]
        checksums = state.get("files", {})  # absent in checkpoints of old: not checked

        def read(name: str, load: Any) -> Any:
            path = ckpt / name
            try:
                data = path.read_bytes()
                if name in checksums and _sha256(data) != checksums[name]:
                    raise HoilError("its content does not match its checksum in state.json")
                return load(data, path)
            except Exception as err:  # whatever it is, the file is unusable
                reason = str(err) if isinstance(err, HoilError) else _one_line(err)
                if reason.startswith(str(path)):  # an error that names the file already
                    raise HoilError(reason.splitlines()[0]) from None
                raise HoilError(f"{path}: unreadable checkpoint ({reason})") from None

        venv = self.model.get_env()

        def load_model(data: bytes, path: Path) -> None:
            self.model.set_parameters(io.BytesIO(data), exact_match=True)

        def load_normalizer(data: bytes, path: Path) -> None:
            obs_rms, ret_rms = pickle.loads(data)
            venv.obs_rms, venv.ret_rms = obs_rms, ret_rms

        def load_method(data: bytes, path: Path) -> None:
            self.method.load_state_dict(torch.load(io.BytesIO(data), weights_only=False))

        def load_oracle(data: bytes, path: Path) -> None:
            self.oracle.load(path)

        def load_rng(data: bytes, path: Path) -> dict[str, Any]:
            rng = torch.load(io.BytesIO(data), weights_only=False)
            missing = {"torch", "numpy", "python", "method"} - set(rng)
            if missing:
                raise KeyError(", ".join(sorted(missing)))
            return rng

        def load_log(data: bytes, path: Path) -> dict[str, Any]:
            log = pickle.loads(data)
            for name in ("name_to_value", "name_to_count", "name_to_excluded"):
                if not isinstance(log[name], dict):
                    raise TypeError(f"{name} is not a dict")
            return log

        read(f"model-{tag}.zip", load_model)
        read(f"normalizer-{tag}.pkl", load_normalizer)
        read(f"method-{tag}.pt", load_method)
        read(f"oracle-{tag}.npz", load_oracle)
        rng = read(f"rng-{tag}.pt", load_rng)
        log = read(f"sb3-{tag}.pkl", load_log) if "sb3_rows" in state else None
        self.model.num_timesteps = state["step"]
        try:
            _set_rng_state(rng, self.context.generator)
        except Exception as err:
            raise HoilError(f"{ckpt / f'rng-{tag}.pt'}: unreadable checkpoint "
                            f"({_one_line(err)})") from None  # fmt: skip
        if log is not None:
            window = self.model._stats_window_size
            self.model.ep_info_buffer = deque(log["ep_info_buffer"], maxlen=window)
            self.model.ep_success_buffer = deque(log["ep_success_buffer"], maxlen=window)
            self.model._n_updates = log["n_updates"]
            self._pending_log = log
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
            act,
            self.split,
            "learner",
            self.config.eval_episodes,
            EVAL_SEED,
            self.config.eval_max_steps,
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
        if self.config.diagnostics:
            from hoil.experiments.diagnostics import iwre_hon, rollout_both_views

            views = rollout_both_views(self.split, act, 2, EVAL_SEED, self.config.eval_max_steps)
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
        """BC: fit the policy on the data (normaliser from pi_1's O_L), evaluate once;
        a ``state.json`` of its one row marks the run finished."""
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
        state = {"segment": 0, "step": 0, "tag": "offline", "rows": [row], "offline": True,
                 "files": {}}  # fmt: skip
        state["checksum"] = _state_checksum(state)
        atomic_write_text(self.out / "checkpoint" / "state.json", json.dumps(state, indent=1))
        self.log(f"{self.config.method} {self.split.name}: return {row['eval/return_mean']:.1f}")
        return [row]

    def train(self, resume: bool = False) -> list[dict[str, Any]]:
        """Train to ``config.steps``; returns the metric rows.

        A folder that holds a checkpoint is continued only with ``resume=True``
        (so that a second run cannot silently mix into a first one). Everything is
        checked before anything is written (see the module docstring); a resume of
        a finished run writes nothing.
        """
        has_checkpoint = (self.out / "checkpoint" / "state.json").exists()
        if has_checkpoint and not resume:
            raise HoilError(f"{self.out}: holds a run; pass --resume to continue it")
        record = self._check_config(has_checkpoint)
        if record is not None:
            self._check_threads(record)
        self._build()
        state = self._read_state() if record is not None else None
        if self.method.offline:
            if state is not None:  # finished: an offline run is one step
                return state["rows"]
            self._start_afresh()
            self._configure_logger(None)
            return self._train_offline()
        start, rows = (0, []) if state is None else self._load_checkpoint(state)
        if start >= self.n_segments:  # finished (killed, at worst, before its policy)
            if not all((self.out / name).exists() for name in ("policy.zip", "vecnormalize.pkl")):
                self._save_policy()
            return rows
        if state is None:
            self._start_afresh()
        else:
            self.log(f"{self.out}: resuming after segment {state['segment']} "
                     f"(step {state['step']:,})")  # fmt: skip
        self._configure_logger(state)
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
        self.model.logger.close()
        self._save_policy()
        return rows

    def _save_policy(self) -> None:
        """The final policy (a plain SB3 PPO zip) and its observation normaliser."""
        self.model.save(self.out / "policy.zip", exclude=_NOT_SAVED)
        self.model.get_env().save(str(self.out / "vecnormalize.pkl"))
