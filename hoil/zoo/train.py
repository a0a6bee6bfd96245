"""Train a zoo expert with SB3 (PPO, or SAC): resumable, checkpointed, every checkpoint
evaluated.

A run folder holds::

    config.json          the recipe, seed, and every invocation (command, versions)
    state.json           the latest complete checkpoint (written last, atomically)
    checkpoints/step_N/  model.zip + vecnormalize.pkl of that checkpoint (the two latest),
                         and SAC's replay_buffer.pkl (an off-policy learner resumes
                         with its data, or it would restart from an empty buffer)
    candidates/step_N.npz  the actor of every checkpoint (:class:`ZooPolicy`)
    evaluations.json     the evaluation of every checkpoint (true return, fixed seeds)
    progress-N.csv       SB3's training log of the segment that started at step N

Kill the process at any moment and run the same command again: it continues from
the checkpoint ``state.json`` names. (The continuation is a valid PPO run with the
same recipe, not a bit-exact replay of the uninterrupted one: the rollout under
way when the process died is collected again.) :mod:`hoil.zoo.export` then picks
the expert, pi_1 and the paper-strength checkpoint from ``candidates/``.
"""

from __future__ import annotations

import json
import shutil
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from hoil.errors import HoilError
from hoil.io import atomic_write_text
from hoil.schedules import LinearSchedule  # also the name older checkpoints pickled
from hoil.splits import AtariSplit, load_split
from hoil.versions import versions
from hoil.zoo.acting import evaluate, make_acting_env
from hoil.zoo.policy import PolicyHeader, ZooPolicy
from hoil.zoo.recipes import PRECISIONS, Recipe, recipe_for

EVAL_SEED = 1_000_000
"""Evaluation episodes start from seeds EVAL_SEED + i: disjoint from training's."""


@dataclass(frozen=True)
class TrainRun:
    """One expert training run."""

    split: str
    """Split name (``"Hopper"``, ``"Hopper-v5"``); the recipe is its family's."""
    seed: int
    out_dir: Path
    total_steps: int | None = None
    """Override of the recipe's ``total_steps`` (short runs, tests)."""
    checkpoint_every: int | None = None
    """Override of the recipe's ``checkpoint_every``."""
    until_step: int | None = None
    """Stop at the first checkpoint at or after this step (``None``: train to the end).
    The learning-rate schedule stays that of the whole run, so the checkpoints up
    to here are those of an uninterrupted run (on one machine, the same numbers): a
    card's expert is re-trained to its step without the rest of the run, and the
    run goes on when trained again without it."""
    threads: int = 1
    """torch threads; 1 lets two runs share two cores without contention."""
    variant: str = "default"
    """Which of the family's recipes (:data:`hoil.zoo.recipes.VARIANTS`)."""
    precision: str = "float32"
    """The CNN's arithmetic: ``float32``, or ``bfloat16`` (autocast of the NatureCNN's
    layers, weights and heads in float32) on a CPU with bfloat16 units, where a PPO
    update of the pixel recipes takes 2.4-2.8 times less time. A setting of the
    machine, not of the recipe: each invocation records its own, so a run may
    change it on resume (see :func:`use_precision`)."""

    def __post_init__(self) -> None:
        if self.precision not in PRECISIONS:
            raise HoilError(
                f"precision must be one of {', '.join(PRECISIONS)}, got {self.precision!r}"
            )

    def recipe(self) -> Recipe:
        return recipe_for(load_split(self.split).family, self.variant)


REPLAY_BUFFER = "replay_buffer.pkl"


def check_precision(recipe: Recipe, precision: str) -> None:
    """One-line error unless ``precision`` can serve ``recipe``: bfloat16 only for a CNN
    recipe (an MLP gains nothing) on a CPU with bfloat16 units (elsewhere autocast is
    slower than float32)."""
    if precision == "float32":
        return
    if recipe.policy != "cnn":
        raise HoilError("precision bfloat16 speeds up the CNN recipes only (--recipe pixels)")
    if not torch.ops.mkldnn._is_mkldnn_bf16_supported():
        raise HoilError("precision bfloat16 needs a CPU with bfloat16 units; use float32")


def use_precision(policy: Any, precision: str) -> None:
    """Run ``policy``'s NatureCNN feature extractors under bfloat16 autocast when
    ``precision`` is ``bfloat16``; their features come back as float32, so the heads,
    the losses and the optimiser stay in float32 (checked by :func:`check_precision`)."""
    if precision == "float32":
        return
    from stable_baselines3.common.torch_layers import NatureCNN

    for extractor in {id(m): m for m in policy.modules() if isinstance(m, NatureCNN)}.values():
        extractor.forward = _autocast(extractor.forward)


def _autocast(forward: Any) -> Any:
    def autocast_forward(observations: torch.Tensor) -> torch.Tensor:
        with torch.autocast("cpu", dtype=torch.bfloat16):
            return forward(observations).float()

    return autocast_forward


def run_folder_name(split_name: str, seed: int, variant: str = "default") -> str:
    """The default run folder's name: ``Qbert-v5-seed0``, ``Qbert-v5-pixels-seed0``."""
    middle = "" if variant == "default" else f"-{variant}"
    return f"{split_name}{middle}-seed{seed}"


def _header(run: TrainRun, recipe: Recipe, action_kind: str, step: int) -> PolicyHeader:
    split = load_split(run.split)
    return PolicyHeader(
        env_id=split.env_id,
        split=split.name,
        acts_on=recipe.acts_on,
        action=action_kind,
        activation=recipe.activation,
        deterministic=recipe.deterministic,
        obs_clip=10.0,
        obs_epsilon=1e-8,
        step=step,
        squash=recipe.algorithm == "SAC",
    )


def _make_vec_env(run: TrainRun, recipe: Recipe, seed: int) -> Any:
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    split = load_split(run.split)

    def make() -> Any:
        env = make_acting_env(split, recipe.acts_on)
        if recipe.obs_scale is not None:
            env = _scaled(env, recipe.obs_scale)
        env = Monitor(env)  # inside: its episodes (SB3's ep_rew_mean) are whole games
        if recipe.climb_bonus:  # outside Monitor: its returns stay the game's
            from hoil.zoo.shaping import ClimbBonus

            env = ClimbBonus(env, recipe.family, recipe.climb_bonus, recipe.ladder_bonus)
        if recipe.episodic_life:
            from stable_baselines3.common.atari_wrappers import EpisodicLifeEnv

            env = EpisodicLifeEnv(env)
        return env

    venv = DummyVecEnv([make for _ in range(recipe.n_envs)])
    venv.seed(seed)
    return venv


def _scaled(env: Any, scale: float) -> Any:
    """Observations times ``scale``, as float32 (the recipe's ``obs_scale``)."""
    import gymnasium as gym

    space = env.observation_space
    box = gym.spaces.Box(
        (space.low * scale).astype(np.float32), (space.high * scale).astype(np.float32)
    )
    return gym.wrappers.TransformObservation(
        env, lambda obs: np.asarray(obs, dtype=np.float32) * np.float32(scale), box
    )


class _FixedScale:
    """Stands in for VecNormalize's statistics when a recipe scales instead: the
    policy file's normaliser ``(obs - 0) / sqrt(var + eps)`` then equals ``obs * scale``."""

    def __init__(self, shape: tuple[int, ...], scale: float, epsilon: float) -> None:
        self.mean = np.zeros(shape)
        self.var = np.full(shape, (1.0 / scale) ** 2 - epsilon)


def _identity(config: dict[str, Any]) -> dict[str, Any]:
    """The parts of a run's config that must not change on resume (its length may)."""
    recipe = {k: v for k, v in config.get("recipe", {}).items() if k != "total_steps"}
    keep = ("split", "seed", "checkpoint_every")
    return {**{k: config.get(k) for k in keep}, "recipe": recipe}


def _read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError) as err:
        raise HoilError(f"{path}: unreadable ({err})") from None


def train(run: TrainRun, log: Any = print) -> dict[str, Any]:
    """Train (or continue) ``run``; returns the final state (step, wall time, last eval)."""
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.vec_env import VecNormalize

    torch.set_num_threads(run.threads)
    recipe = run.recipe()
    check_precision(recipe, run.precision)
    total = run.total_steps or recipe.total_steps
    every = run.checkpoint_every or recipe.checkpoint_every
    out = Path(run.out_dir)
    config = {
        "split": load_split(run.split).name,
        "seed": run.seed,
        "total_steps": total,
        "checkpoint_every": every,
        "recipe": recipe.to_dict(),
    }
    config_path = out / "config.json"
    state_path = out / "state.json"
    state = _read_json(state_path) if state_path.exists() else {"step": 0, "wall_s": 0.0}
    # Every invocation is recorded: where it started, what it asked for, with what.
    segment = {
        "from_step": state["step"],
        "total_steps": total,
        "until_step": run.until_step,
        "precision": run.precision,
        "command": " ".join(sys.argv),
        "versions": versions(),
    }
    if config_path.exists():
        previous = _read_json(config_path)
        if _identity(previous) != _identity(config):
            raise HoilError(
                f"{out}: holds a run with another configuration; use a new --out folder"
            )
        segments = [*previous.get("segments", []), segment]
    else:
        out.mkdir(parents=True, exist_ok=True)
        segments = [segment]
    atomic_write_text(config_path, json.dumps({**config, "segments": segments}, indent=2))

    evaluations = (
        [e for e in _read_json(out / "evaluations.json") if e["step"] <= state["step"]]
        if state["step"]
        else []
    )
    stop_at = min(total, run.until_step or total)
    if state["step"] >= stop_at:
        log(f"{out}: already trained to {state['step']} steps")
        return state

    venv = _make_vec_env(run, recipe, seed=run.seed + state["step"])
    if state["step"]:
        ckpt = out / state["checkpoint"]
        venv = VecNormalize.load(str(ckpt / "vecnormalize.pkl"), venv)
        model = _load_model(recipe, ckpt, venv)
        log(f"{out}: resuming at step {state['step']}")
    else:
        venv = VecNormalize(
            venv, norm_obs=recipe.obs_scale is None, norm_reward=recipe.normalize_reward
        )
        model = _new_model(recipe, venv, run.seed)
    use_precision(model.policy, run.precision)
    model.set_logger(configure(str(out / f"progress-{state['step']}"), ["csv"]))
    action_kind = "discrete" if hasattr(venv.action_space, "n") else "box"
    split = load_split(run.split)
    max_eval_steps = 27_000 if isinstance(split, AtariSplit) else None
    started = time.monotonic()
    wall_before = float(state["wall_s"])

    def checkpoint(step: int) -> None:
        nonlocal state
        header = _header(run, recipe, action_kind, step)
        if recipe.obs_scale is not None:
            shape = venv.observation_space.shape
            stats: Any = _FixedScale(shape, recipe.obs_scale, header.obs_epsilon)
        else:
            stats = venv.obs_rms
        actor = ZooPolicy.from_sb3(model, stats, header)
        (out / "candidates").mkdir(exist_ok=True)
        actor.save(out / "candidates" / f"step_{step}.npz")
        returns = evaluate(
            actor.act, split, recipe.acts_on, recipe.eval_episodes, EVAL_SEED, max_eval_steps
        )
        name = f"checkpoints/step_{step}"
        ckpt = out / name
        if ckpt.exists():
            shutil.rmtree(ckpt)
        ckpt.mkdir(parents=True)
        model.save(ckpt / "model.zip")
        venv.save(str(ckpt / "vecnormalize.pkl"))
        if recipe.algorithm == "SAC":
            model.save_replay_buffer(ckpt / REPLAY_BUFFER)
        wall = wall_before + time.monotonic() - started
        evaluations.append(
            {
                "step": step,
                "mean": float(returns.mean()),
                "std": float(returns.std()),
                "returns": returns.tolist(),
                "wall_s": round(wall, 1),
            }
        )
        atomic_write_text(out / "evaluations.json", json.dumps(evaluations, indent=1))
        previous = state.get("checkpoint")
        state = {"step": step, "wall_s": round(wall, 1), "checkpoint": name}
        atomic_write_text(state_path, json.dumps(state, indent=2))
        if previous and previous != name:  # keep this and the one before it
            for old in (out / "checkpoints").iterdir():
                if old.name not in (Path(name).name, Path(previous).name):
                    shutil.rmtree(old, ignore_errors=True)
        log(
            f"{split.name} seed {run.seed}: step {step:>9,}  return "
            f"{returns.mean():9.2f} +- {returns.std():7.2f}  wall {wall / 60:6.1f} min"
        )

    def next_checkpoint(step: int) -> int:
        """The first scheduled checkpoint after ``step`` (regular or dense)."""
        regular = (step // every + 1) * every
        dense = (step // recipe.dense_every + 1) * recipe.dense_every
        return min(regular, dense) if dense <= recipe.dense_until else regular

    class Checkpoints(BaseCallback):
        """Checkpoint after the update that crosses each scheduled step."""

        def __init__(self) -> None:
            super().__init__()
            self.next = next_checkpoint(state["step"])
            self.stopped = False

        def _on_step(self) -> bool:
            return not self.stopped

        def _on_rollout_start(self) -> None:
            # Called after the previous update: the policy and normaliser agree.
            if self.num_timesteps >= self.next:
                checkpoint(self.num_timesteps)
                self.next = next_checkpoint(self.num_timesteps)
                # learn() ends at the next env step, before any further update
                self.stopped = self.num_timesteps >= stop_at

    if state["step"] == 0:
        checkpoint(0)  # the untrained policy is a candidate too (pi_1 floor)
    callback = Checkpoints()
    model.learn(
        total_timesteps=total - state["step"],
        callback=callback,
        reset_num_timesteps=False,
        progress_bar=False,
    )
    if not callback.stopped and model.num_timesteps > state["step"]:
        checkpoint(model.num_timesteps)
    venv.close()
    return {**state, "evaluation": evaluations[-1]}


def _new_model(recipe: Recipe, venv: Any, seed: int) -> Any:
    """A fresh SB3 learner of the recipe's algorithm on ``venv``."""
    from stable_baselines3 import PPO, SAC

    activation = {"tanh": nn.Tanh, "relu": nn.ReLU}[recipe.activation]
    if recipe.algorithm == "SAC":
        return SAC(
            "MlpPolicy",
            venv,
            seed=seed,
            device="cpu",
            policy_kwargs={"net_arch": list(recipe.net_arch), "activation_fn": activation},
            **recipe.sac,
        )
    ppo = dict(recipe.ppo)
    # a CNN's images come scaled by the recipe's obs_scale, so SB3 must not divide again
    images = {"normalize_images": False} if recipe.policy == "cnn" else {}
    return PPO(
        "CnnPolicy" if recipe.policy == "cnn" else "MlpPolicy",
        venv,
        learning_rate=LinearSchedule(ppo.pop("learning_rate")),
        seed=seed,
        device="cpu",
        policy_kwargs={
            "net_arch": {"pi": list(recipe.net_arch), "vf": list(recipe.net_arch)},
            "activation_fn": activation,
            "log_std_init": recipe.log_std_init,
            **images,
        },
        **ppo,
    )


def _load_model(recipe: Recipe, ckpt: Path, venv: Any) -> Any:
    """The learner of checkpoint ``ckpt``, with SAC's replay buffer; one-line error if
    the checkpoint lacks a part."""
    from stable_baselines3 import PPO, SAC

    needed = ["model.zip"] + ([REPLAY_BUFFER] if recipe.algorithm == "SAC" else [])
    missing = [name for name in needed if not (ckpt / name).is_file()]
    if missing:
        raise HoilError(f"{ckpt}: checkpoint lacks {', '.join(missing)}; cannot resume")
    if recipe.algorithm == "SAC":
        model = SAC.load(ckpt / "model.zip", env=venv, device="cpu")
        model.load_replay_buffer(ckpt / REPLAY_BUFFER)
        return model
    return PPO.load(ckpt / "model.zip", env=venv, device="cpu")


def evaluations_of(run_dir: Path) -> list[dict[str, Any]]:
    """The evaluation rows of a run folder (one per checkpoint)."""
    path = Path(run_dir) / "evaluations.json"
    if not path.exists():
        raise HoilError(f"{run_dir}: no evaluations.json; is it a zoo training run?")
    rows = _read_json(path)
    number = (int, float)
    if not isinstance(rows, list) or not all(
        isinstance(row, dict)
        and isinstance(row.get("step"), int)
        and isinstance(row.get("mean"), number)
        and not isinstance(row.get("step"), bool)
        for row in rows
    ):
        raise HoilError(f"{path}: expected a list of {{step, mean, ...}} evaluation rows")
    return sorted(rows, key=lambda row: row["step"])
