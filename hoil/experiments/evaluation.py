"""A run folder's saved policy, evaluated again (``hoil eval``) and filmed.

A run saves its final policy as ``policy.zip`` (a plain SB3 PPO) and the
observation normaliser it acts through as ``vecnormalize.pkl``. Both are needed:
the policy was trained on normalised learner views, and the same weights acting
on raw observations earn something else entirely (a user who forgot the
normaliser saw 32.9 for a policy of 101.3). :func:`load_saved_run` therefore
refuses a folder without it.

:func:`evaluate_saved_run` runs the evaluation a run runs after every segment
(:func:`~hoil.experiments.fidelity.evaluate_fidelity`: true reward, learner view,
seeds from ``EVAL_SEED``), so with the run's own episode count and deterministic
actions it repeats the last row of the run's ``metrics.csv`` (on the machine and
thread count that trained it). :func:`record_video` films one such episode.
The frames are the env's rendering (on Atari, the expert view's pixels): for a
person to watch, never fed to the learner, which acts on ``O_L`` only.
"""

from __future__ import annotations

import json
import os
import pickle
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hoil.errors import HoilError
from hoil.experiments.run.config import EVAL_SEED, RunConfig


@dataclass
class SavedRun:
    """A run folder's config, final policy and observation normaliser."""

    folder: Path
    config: RunConfig
    model: Any
    """The ``stable_baselines3.PPO`` of ``policy.zip``."""
    normalizer: Any
    """The ``VecNormalize`` of ``vecnormalize.pkl`` (statistics only, no env)."""

    def greedy(self, deterministic: bool | None = None) -> bool:
        """Whether to act greedily: ``deterministic`` where given, else as the run's own
        evaluation did (``evaluation.deterministic``: greedy on MuJoCo, sampled on Atari)."""
        return self.config.evaluation.deterministic if deterministic is None else deterministic

    def act(self, obs: np.ndarray, deterministic: bool = True) -> np.ndarray:
        """Actions ``(n, *A)`` for raw learner views ``(n, *O_L)``."""
        actions, _ = self.model.predict(
            self.normalizer.normalize_obs(obs), deterministic=deterministic
        )
        return actions


def _config(folder: Path) -> RunConfig:
    path = folder / "config.json"
    if not path.is_file():
        raise HoilError(f"{folder}: no config.json: not a run folder (hoil train writes one)")
    try:
        raw = json.loads(path.read_text())["config"]
    except (OSError, UnicodeError, ValueError, KeyError, TypeError) as err:
        raise HoilError(f"{path}: unreadable run config ({type(err).__name__}: {err})") from None
    return RunConfig.from_dict(raw, str(path))


def load_saved_run(folder: str | Path) -> SavedRun:
    """The saved policy of a finished run folder, with its normaliser."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    folder = Path(folder)
    config = _config(folder)
    policy, stats = folder / "policy.zip", folder / "vecnormalize.pkl"
    if not policy.is_file():
        if (folder / "done.json").is_file():  # a sweep cell archived without its policy
            raise HoilError(
                f"{folder}: no policy.zip: the run finished, but its policy was not kept "
                "(hoil archive --policies keeps it)"
            )
        raise HoilError(f"{folder}: no policy.zip: the run has not finished (hoil train --resume)")
    if not stats.is_file():
        raise HoilError(
            f"{folder}: no vecnormalize.pkl beside policy.zip: the policy acts on normalised "
            "observations and its numbers are wrong without them"
        )
    try:
        with stats.open("rb") as file:
            normalizer = pickle.load(file)  # VecNormalize pickles itself without its env
        model = PPO.load(policy, device="cpu")
    except Exception as err:  # a truncated or foreign file: pickle and zip raise anything
        raise HoilError(f"{folder}: unreadable policy ({type(err).__name__}: {err})") from None
    if not isinstance(normalizer, VecNormalize):
        raise HoilError(f"{stats}: holds a {type(normalizer).__name__}, not a VecNormalize")
    normalizer.training = False  # evaluation never moves the statistics
    return SavedRun(folder, config, model, normalizer)


def evaluate_saved_run(
    saved: SavedRun,
    episodes: int | None = None,
    deterministic: bool | None = None,
    max_steps: int | None = None,
) -> dict[str, float]:
    """The run's evaluation of its saved policy: the ``eval/`` numbers of a metrics
    row (return mean and std, length, forward distance or target distance,
    expert-action error, normalised return). ``episodes``, ``deterministic`` (greedy
    or sampled actions) and ``max_steps`` default to the run's."""
    import torch

    from hoil.data.datasets import load_zoo_policy
    from hoil.experiments.fidelity import evaluate_fidelity, normalised_return
    from hoil.splits import load_split
    from hoil.zoo.shipped import reference_returns

    c = saved.config
    split = load_split(c.env)
    deterministic = saved.greedy(deterministic)
    torch.manual_seed(EVAL_SEED)  # sampled actions (deterministic=False) repeat too
    expert = load_zoo_policy(split, c.data.expert)[0]
    row = evaluate_fidelity(
        lambda obs, rng: saved.act(obs, deterministic),
        split,
        episodes or c.evaluation.episodes,
        EVAL_SEED,
        max_steps if max_steps is not None else c.evaluation.max_steps,
        expert,
    )
    references = reference_returns(split.name, c.data.expert)
    normalised = normalised_return(row["eval/return_mean"], references)
    if normalised is not None:
        row["eval/normalised"] = normalised
    return row


def _offscreen_rendering() -> None:
    """MuJoCo renders through GLFW by default, which needs a display; without one,
    use EGL (set before ``mujoco`` is imported; a user's ``MUJOCO_GL`` wins)."""
    if not os.environ.get("DISPLAY"):
        os.environ.setdefault("MUJOCO_GL", "egl")


def record_video(
    saved: SavedRun,
    folder: Path,
    deterministic: bool | None = None,
    max_steps: int | None = None,
) -> Path:
    """An ``.mp4`` of the first evaluation episode (seed ``EVAL_SEED``) in ``folder``;
    returns its path. ``deterministic`` defaults to the run's evaluation's. Needs the
    ``video`` extra (moviepy, Gymnasium's encoder)."""
    import torch

    deterministic = saved.greedy(deterministic)
    _offscreen_rendering()
    try:
        import moviepy  # noqa: F401  (Gymnasium's RecordVideo encodes with it)
    except ImportError:
        raise HoilError("--video needs the video extra: pip install 'hoil[video]'") from None
    from gymnasium.wrappers import RecordVideo

    from hoil.envs.views import LEARNER, make_paired_env
    from hoil.splits import load_split

    split = load_split(saved.config.env)
    limit = max_steps if max_steps is not None else saved.config.evaluation.max_steps
    name = f"{saved.config.method}-{split.name}-seed{saved.config.seed}"
    folder.mkdir(parents=True, exist_ok=True)
    for old in folder.glob(f"{name}-episode-*.mp4"):
        old.unlink()  # a second recording replaces the first
    try:
        with warnings.catch_warnings():  # "overwriting existing videos": it is ours
            warnings.simplefilter("ignore")
            env = RecordVideo(
                make_paired_env(split, render_mode="rgb_array"),
                str(folder),
                episode_trigger=lambda episode: episode == 0,
                name_prefix=name,
                disable_logger=True,
            )
        obs, _ = env.reset(seed=EVAL_SEED)
        torch.manual_seed(EVAL_SEED)  # sampled actions: the evaluation's first episode's
        steps, done = 0, False
        while not done:
            action = saved.act(obs[LEARNER][None], deterministic)[0]  # O_L only
            obs, _, terminated, truncated, _ = env.step(action)
            steps += 1
            done = terminated or truncated or (limit is not None and steps >= limit)
        env.close()
    except Exception as err:  # no OpenGL context, no encoder: say so in one line
        if isinstance(err, HoilError):
            raise
        first = str(err).splitlines()[0] if str(err) else ""
        raise HoilError(
            f"recording failed ({type(err).__name__}: {first}); MuJoCo needs an "
            "offscreen OpenGL (MUJOCO_GL=egl or osmesa)"
        ) from None
    videos = sorted(folder.glob(f"{name}-episode-*.mp4"))
    if not videos:
        raise HoilError(f"recording wrote no video into {folder}")
    return videos[0]
