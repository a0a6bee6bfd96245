"""The Run: one run folder and the learner it trains, segment by segment.

See :mod:`hoil.experiments.run` for the run folder, segments and exact resume;
:mod:`~hoil.experiments.run.checkpoint` saves and reads the checkpoints,
:mod:`~hoil.experiments.run.logs` keeps SB3's logs whole across a resume.
"""

from __future__ import annotations

import csv
import io
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.callbacks import BaseCallback

from hoil.algorithms.core import build_learner
from hoil.algorithms.registry import make_method
from hoil.data.datasets import (
    evolving_policy,
    load_demonstrations,
    load_evolving,
    load_reference,
    load_zoo_policy,
)
from hoil.errors import HoilError
from hoil.experiments.fidelity import evaluate_fidelity, normalised_return
from hoil.experiments.run.checkpoint import (
    load_checkpoint,
    one_line,
    read_state,
    save_checkpoint,
    write_offline_state,
)
from hoil.experiments.run.config import (
    EVAL_SEED,
    RunConfig,
    as_recorded,
    changed_fields,
    with_later_defaults,
)
from hoil.experiments.run.logs import (
    configure_logger,
    log_evaluation,
    logger_state,
    restore_logger_state,
)
from hoil.io import atomic_write_text
from hoil.oracle import QueryOracle
from hoil.splits import load_split
from hoil.versions import runtime, versions
from hoil.zoo.shipped import reference_returns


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
        self.model: Any = None
        """The learner (an SB3 PPO), once :meth:`train` has built it."""
        self.rows: list[dict[str, Any]] = []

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
                raise HoilError(f"{path}: unreadable run config ({one_line(err)})") from None
            return None
        mine = as_recorded(self.config)
        # a run may be extended to more steps, nothing else may change
        changed = [k for k in changed_fields(mine, _with_defaults(theirs)) if k != "schedule.steps"]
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
        from hoil.experiments.plots import figure_paths

        for name in ("metrics.csv", "policy.zip", "vecnormalize.pkl", "sb3/progress.csv"):
            (self.out / name).unlink(missing_ok=True)
        for figure in ("learning_curve.png", "hon.png"):  # and their .pdf and .svg
            for path in figure_paths(self.out / figure):
                path.unlink(missing_ok=True)
        if (self.out / "sb3").is_dir():
            for events in (self.out / "sb3").glob("events.out.tfevents.*"):
                events.unlink(missing_ok=True)
        record = {
            "config": self.config.to_dict(),
            "schedule": self._schedule_record(),
            "command": " ".join(sys.argv),
            "versions": versions(),
            "runtime": runtime(),
            "datasets": self.datasets,
        }
        atomic_write_text(self.out / "config.json", json.dumps(record, indent=2))

    def _check_datasets(self, trained: int) -> None:
        """On a resume: if the datasets are not those config.json names (regenerated on
        another machine, say, whose floating point took an episode elsewhere), say so
        and append the change to config.json's ``data_changed`` list: the run goes on
        (its checkpoint holds what it learned), but it is no longer one run on one
        set of data, and its record says from which step. A record from before
        hoil kept ``datasets`` is left as it is."""
        path = self.out / "config.json"
        record = json.loads(path.read_text())
        recorded = record.get("datasets")
        if recorded is None or recorded == self.datasets:
            return
        change = {
            "after_step": trained,
            "was": [d for d in recorded if d not in self.datasets],
            "now": [d for d in self.datasets if d not in recorded],
            "hoil_revision": versions().get("hoil_revision"),
            "date": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        }
        updated = {**record, "datasets": self.datasets,
                   "data_changed": [*record.get("data_changed", []), change]}  # fmt: skip
        atomic_write_text(path, json.dumps(updated, indent=2))
        self.log(
            f"warning: {self.out}: its datasets are not those it trained on before step "
            f"{trained:,} ({', '.join(change['now'])} differ); it goes on from its "
            "checkpoint on these (config.json's data_changed records it)"
        )

    def _schedule_record(self) -> dict[str, int]:
        """What the config's schedule becomes in whole rollouts (config.json's record)."""
        return {
            "trained_steps": self.trained_steps,
            "segment_steps": 0 if self.method.offline else self.segment,
            "segments": 0 if self.method.offline else self.n_segments,
        }

    def _extend(self, record: dict[str, Any], trained_segments: int) -> None:
        """A resumed run whose ``schedule.steps`` differs from its config.json's: more
        segments extend it (config.json rewritten, the extension appended to its
        ``extended`` list), fewer than it has trained are refused (a run is never cut:
        its metrics would not be those of its config)."""
        before = (record["config"].get("schedule") or {}).get("steps")
        after = self.config.schedule.steps
        if before == after:
            return
        trained = trained_segments * self.segment
        if self.n_segments < trained_segments:
            raise HoilError(
                f"{self.out}: has trained {trained:,} steps, more than schedule.steps "
                f"{after:,} asks for (a run is extended, never cut)"
            )
        extension = {
            "from_steps": before,
            "to_steps": after,
            "after_step": trained,
            "command": " ".join(sys.argv),
            "hoil_revision": versions().get("hoil_revision"),
            "date": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        }
        updated = {
            **record,
            "config": self.config.to_dict(),
            "schedule": self._schedule_record(),
            "extended": [*record.get("extended", []), extension],
        }
        atomic_write_text(self.out / "config.json", json.dumps(updated, indent=2))
        self.log(f"{self.out}: extended from {before:,} to {after:,} steps after step {trained:,}")
        if self.config.ppo.learning_rate_schedule == "linear":
            self.log(
                "note: the linear learning rate now decays to 0 at the new end: from here "
                f"on the run is not one trained for {after:,} steps from the start"
            )

    def build(self) -> None:
        """Data, method, oracle, learner: everything but files (nothing is written)."""
        c = self.config
        demos = load_demonstrations(self.split, c.data.demos, c.seed, c.data.expert,
                                    sampled=c.data.sampled_actions)  # fmt: skip
        # the expert whose actions the evaluation compares with (privileged: harness only)
        self.expert = load_zoo_policy(self.split, c.data.expert)[0]
        self.references = reference_returns(self.split.name, c.data.expert)  # the card's
        self._off_support: dict[str, float] | None = None  # D_w1 is fixed: measured once
        pi1 = evolving_policy(c.data.pi1, c.data.expert)  # a mixture mixes the run's expert
        evolving = load_evolving(self.split, c.data.evolving, c.seed, pi1,
                                 sampled=c.data.sampled_actions)  # fmt: skip
        reference = load_reference(self.split, c.data.reference, c.seed) if (
            c.data.reference
        ) else None  # fmt: skip
        self.datasets = [*demos.sources, *evolving.sources,
                         *(reference.sources if reference is not None else ())]  # fmt: skip
        """What the run learns from: :func:`~hoil.data.datasets.dataset_source` of each
        dataset (config.json's ``datasets``)."""
        torch.manual_seed(c.seed)
        self.method = make_method(c.method, c.method_options)
        # The run owns the oracle (its checkpoint is the run's); the method sees
        # only its query access (context.oracle).
        self.oracle = QueryOracle(c.budget)
        self.rollout = c.ppo.n_steps * c.ppo.n_envs
        self.segment, self.n_segments = c.segments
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
            schedule_steps=self.trained_steps or None,
            reference=reference,
        )
        rounding = self.schedule_rounding()
        if rounding and not self.method.offline:
            self.log(f"note: {rounding}")
        self._pending_log: dict[str, Any] = {}

    @property
    def trained_steps(self) -> int:
        """The env steps the run trains: ``schedule.steps`` rounded up to whole
        segments of whole rollouts (0 for an offline method)."""
        return 0 if self.method.offline else self.n_segments * self.segment

    def schedule_rounding(self) -> str:
        """What the rounding of the schedule changed, in words ("" if nothing)."""
        c = self.config.schedule
        parts = []
        if self.segment != c.segment_steps:
            parts.append(f"segments of {self.segment:,} steps (schedule.segment_steps "
                         f"{c.segment_steps:,})")  # fmt: skip
        if self.trained_steps != c.steps:
            parts.append(f"{self.trained_steps:,} steps in all (schedule.steps {c.steps:,})")
        if not parts:
            return ""
        return (
            f"training {' and '.join(parts)}: whole segments of whole rollouts of "
            f"{self.rollout:,} steps (ppo.n_envs {self.config.ppo.n_envs} x ppo.n_steps "
            f"{self.config.ppo.n_steps})"
        )

    def _configure_logger(self, state: dict[str, Any] | None) -> None:
        """SB3's logger into ``sb3/`` (see :func:`~hoil.experiments.run.logs.configure_logger`)."""
        self._csv = configure_logger(self.model, self.out / "sb3", state, self._pending_log)

    # ------------------------------------------------------------ checkpoints

    def _save_checkpoint(self, segment: int, rows: list[dict[str, Any]]) -> None:
        save_checkpoint(
            self.out,
            segment,
            rows,
            self.model,
            self.method,
            self.oracle,
            self.context.generator,
            logger_state(self.model),
            self._csv.rows,
        )

    def _load_checkpoint(self, state: dict[str, Any]) -> tuple[int, list[dict[str, Any]]]:
        """Restore the learner, its random generators and SB3's logger state from the
        checkpoint of ``state`` (see :mod:`hoil.experiments.run.checkpoint`)."""
        start, rows, log = load_checkpoint(
            self.out, state, self.model, self.method, self.oracle, self.context.generator
        )
        if log is not None:
            restore_logger_state(self.model, log)
            self._pending_log = log
        return start, rows

    # --------------------------------------------------------------- training

    def _start_segment(self, segment: int) -> None:
        """Reset every sub-env from seeds of (run seed, segment): see the module docstring."""
        venv = self.model.get_env()
        venv.seed(self.config.seed * 100_003 + segment * 1_009)
        self.model._last_obs = venv.reset()
        self.model._last_episode_starts = np.ones(venv.num_envs, dtype=bool)

    def _evaluate(self) -> dict[str, float]:
        # sampled actions (evaluation.deterministic false) draw from torch's global
        # generator (the learner's device's, on a GPU), which training draws from too:
        # evaluate on a fork of it, seeded, so that training's stream (and so an exact
        # resume) is the same either way
        device = self.model.device
        cuda = [device.index or 0] if device.type == "cuda" else []
        with torch.random.fork_rng(devices=cuda):
            torch.manual_seed(EVAL_SEED)
            return self._evaluate_policy()

    def _evaluate_policy(self) -> dict[str, float]:
        venv = self.model.get_env()
        policy = self.model.policy
        greedy = self.config.evaluation.deterministic

        def act(obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
            actions, _ = policy.predict(venv.normalize_obs(obs), deterministic=greedy)
            return actions

        row = evaluate_fidelity(
            act,
            self.split,
            self.config.evaluation.episodes,
            EVAL_SEED,
            self.config.evaluation.max_steps,
            self.expert,
        )
        normalised = normalised_return(row["eval/return_mean"], self.references)
        if normalised is not None:
            row["eval/normalised"] = normalised
        if self.config.evaluation.diagnostics:
            from hoil.experiments.diagnostics import (
                iwre_hon,
                off_support_expert_rates,
                rollout_both_views,
            )

            max_steps = self.config.evaluation.max_steps
            views = rollout_both_views(self.split, act, 2, EVAL_SEED, max_steps)
            row.update(iwre_hon(self.method, venv.normalize_obs, views))
            if self._off_support is None:  # D_w1 does not change after setup
                self._off_support = off_support_expert_rates(
                    self.method, self.split, EVAL_SEED, max_steps
                )
            row.update(self._off_support)
        return row

    def _policy_entropy(self) -> dict[str, float]:
        """``policy/entropy``: the entropy of pi_2's action distribution in nats, as the
        segment's last PPO update measured it on its minibatches (SB3's pending
        ``train/entropy_loss`` is minus it, and a checkpoint keeps it, so a resumed run
        writes the same). How much the learner still explores: a warm-started policy
        starts with less of it than a fresh one. Empty before any update."""
        loss = self.model.logger.name_to_value.get("train/entropy_loss")
        return {} if loss is None else {"policy/entropy": -float(loss)}

    def _write_metrics(self, rows: list[dict[str, Any]]) -> None:
        columns = list(dict.fromkeys(k for row in rows for k in row))
        text = io.StringIO()
        writer = csv.DictWriter(text, fieldnames=columns)
        writer.writeheader()
        writer.writerows(rows)
        atomic_write_text(self.out / "metrics.csv", text.getvalue())
        self._plot(rows)

    def _plot(self, rows: list[dict[str, Any]]) -> None:
        """``learning_curve.png`` (and ``discriminator.png`` where the method has D_w2,
        ``hon.png`` with diagnostics), redrawn with the metrics so that an interrupted
        run has figures up to its last evaluation."""
        from hoil.experiments.plots import (
            has_discriminator,
            has_hon,
            plot_discriminator,
            plot_hon,
            plot_learning_curve,
        )

        title = self.config.title
        plot_learning_curve(
            rows, self.out / "learning_curve.png", title, self.references or None,
            method=self.config.method,
        )  # fmt: skip
        if has_discriminator(rows):
            plot_discriminator(rows, self.out / "discriminator.png", title)
        if has_hon(rows):
            plot_hon(rows, self.out / "hon.png", title)

    def _train_offline(self) -> list[dict[str, Any]]:
        """BC: fit the policy on the data (the normaliser holds pi_1's O_L statistics:
        :attr:`~hoil.algorithms.core.PPOConfig.normalizer_from_pi1`), evaluate once;
        a ``state.json`` of its one row marks the run finished."""
        started = time.monotonic()
        self.method.fit_policy(self.model.policy, self.context)  # type: ignore[attr-defined]
        row = {
            "step": 0,
            **self._evaluate(),
            **self.context.oracle.metrics(),
            **self.method.metrics(),
            "time/wall_s": round(time.monotonic() - started, 1),
        }
        self._write_metrics([row])
        log_evaluation(self.model, row)
        self.model.logger.close()
        self._save_policy()
        write_offline_state(self.out, row)
        self.log(f"{self.config.method} {self.split.name}: return {row['eval/return_mean']:.1f}")
        return [row]

    def train(self, resume: bool = False) -> list[dict[str, Any]]:
        """Train to ``config.schedule.steps``; returns the metric rows (also kept as
        :attr:`rows`; :attr:`model` is the learner, an SB3 PPO).

        A folder that holds a checkpoint is continued only with ``resume=True``
        (so that a second run cannot silently mix into a first one). Everything is
        checked before anything is written (see the module docstring); a resume of
        a finished run writes nothing.
        """
        self.rows = self._train(resume)
        return self.rows

    def _train(self, resume: bool) -> list[dict[str, Any]]:
        has_checkpoint = (self.out / "checkpoint" / "state.json").exists()
        if has_checkpoint and not resume:
            raise HoilError(f"{self.out}: holds a run; pass --resume to continue it")
        record = self._check_config(has_checkpoint)
        if record is not None and has_checkpoint:
            self._check_threads(record)
        self.build()
        # a config.json of this config without a checkpoint: a try that died before its
        # first checkpoint (in pretraining, say), which starts afresh
        state = read_state(self.out, self.method.offline) if has_checkpoint else None
        if self.method.offline:
            if state is not None:  # finished: an offline run is one step
                return state["rows"]
            self._start_afresh()
            self._configure_logger(None)
            return self._train_offline()
        start, rows = (0, []) if state is None else self._load_checkpoint(state)
        if state is not None and record is not None:
            self._extend(record, start)
        if start >= self.n_segments:  # finished (killed, at worst, before its policy)
            if not all((self.out / name).exists() for name in ("policy.zip", "vecnormalize.pkl")):
                self._save_policy()
            return rows
        if state is None:
            self._start_afresh()
        else:
            self.log(f"{self.out}: resuming after segment {state['segment']} "
                     f"(step {state['step']:,})")  # fmt: skip
            self._check_datasets(state["step"])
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
                **self._policy_entropy(),
                **self.context.oracle.metrics(),
                **self.method.metrics(),
                "time/wall_s": round(wall_before + time.monotonic() - started, 1),
            }
            rows.append(row)
            self._write_metrics(rows)
            log_evaluation(self.model, row)
            self._save_checkpoint(segment, rows)
            self._say(
                f"{self.config.method} {self.split.name} seed {self.config.seed}: "
                f"step {row['step']:>9,}  return {row['eval/return_mean']:9.1f}  "
                f"queries {row['oracle/queries_used']:,}"
            )
        if self.progress is not None:
            self.progress.close()
        self.model.logger.close()
        self._save_policy()
        return rows

    def _say(self, line: str) -> None:
        """A line of progress: above the bar while one shows (``tqdm.write``, so that
        the line does not land on it), else to :attr:`log`."""
        if self.progress is not None and self.log is print:
            self.progress.write(line)
        else:
            self.log(line)

    def _save_policy(self) -> None:
        """The final policy (a plain SB3 PPO zip) and its observation normaliser."""
        self.model.save(self.out / "policy.zip")
        self.model.get_env().save(str(self.out / "vecnormalize.pkl"))


def default_run_folder(config: RunConfig) -> Path:
    """``<cache>/runs/<config.name>``: where ``hoil train`` (and :func:`hoil.train`)
    put a run without an explicit folder."""
    from hoil.paths import cache_dir

    return cache_dir() / "runs" / config.name


def _with_defaults(recorded: dict[str, Any]) -> dict[str, Any]:
    """:func:`with_later_defaults` of a recorded config, as the sweep's reuse and
    done-cell checks read it; as recorded where it does not parse (so that a field
    this version does not know counts as changed)."""
    try:
        return with_later_defaults(recorded)
    except (HoilError, ValueError, TypeError, KeyError):
        return recorded
