"""Trivial reference policies, beside random and expert: what a score is worth.

A score that a policy doing nothing reaches measures nothing. On Hopper a body
that holds its pose for 1,000 steps earns about 1,000 from the alive bonus
(0.29 of the expert, normalised) without moving. So every card records a
**stand-still** reference beside random and expert, and the figures and
reports draw it:

- MuJoCo: a PD controller that holds the actuated joints at the pose the
  episode started in, ``a = clip(kp (q0 - q) - kd qdot)``, reading the
  simulator's joint state (a scripted policy: it needs no training and sees
  nothing a learner would). Its gains are the pair of :data:`GAINS` that keeps
  the body up longest (then earns most) on :data:`TUNING_SEED`'s episodes, and
  the card records them.
- Atari: the no-op action every step (doing nothing).

Its episodes are the card's (``eval_seed + i``), so the numbers sit beside the
zoo policies' on the same starts.
"""

from __future__ import annotations

import itertools
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from hoil.errors import HoilError
from hoil.io import atomic_write_text
from hoil.splits import AtariSplit, Split, load_split
from hoil.zoo.acting import (
    BehaviourRecord,
    behaviour_keys,
    behaviour_probe,
    fidelity_entry,
    make_acting_env,
    run_episodes,
)

GAINS = tuple(itertools.product((0.0, 0.5, 1.0, 2.0, 5.0, 10.0), (0.0, 0.05, 0.1, 0.5)))
"""``(kp, kd)`` pairs tried, in action units per radian and per radian/s."""
TUNING_SEED = 4_000_000
"""Seeds of the gain-choosing episodes (not the card's evaluation seeds)."""
TUNING_EPISODES = 3


def stand_still_episodes(
    split: str | Split,
    episodes: int,
    seed: int,
    gains: tuple[float, float] = (0.0, 0.0),
    max_steps: int | None = None,
) -> dict[str, np.ndarray]:
    """``episodes`` episodes of the stand-still policy (see the module docstring):
    ``returns``, ``lengths`` and the env's behaviour arrays (``distances`` on
    locomotion envs, ``target_distances`` on reaching ones; see
    :func:`~hoil.zoo.acting.behaviour_probe`), each ``(episodes,)``. Episode ``i``
    resets with ``seed + i``."""
    split = load_split(split)
    kp, kd = gains
    out = {"returns": np.zeros(episodes), "lengths": np.zeros(episodes, dtype=np.int64)}
    behaviour = BehaviourRecord(episodes)
    for i in range(episodes):
        env = make_acting_env(split, "learner")
        try:
            env.action_space.seed(seed + i)
            env.reset(seed=seed + i)
            act = _no_op(env) if isinstance(split, AtariSplit) else _pose_holder(env, kp, kd)
            probe = behaviour_probe(env)
            done = False
            while not done:
                _, reward, terminated, truncated, _ = env.step(act())
                out["returns"][i] += float(reward)
                out["lengths"][i] += 1
                done = (
                    terminated
                    or truncated
                    or (max_steps is not None and out["lengths"][i] >= max_steps)
                )
            behaviour.add(i, probe())
        finally:
            env.close()
    return {**out, **behaviour.arrays}


def _no_op(env: gym.Env) -> Any:
    return lambda: 0


def _pose_holder(env: gym.Env, kp: float, kd: float) -> Any:
    """PD control of the actuated joints to their pose at reset."""
    model, data = env.unwrapped.model, env.unwrapped.data  # type: ignore[attr-defined]
    joints = model.actuator_trnid[:, 0]
    qpos, qvel = model.jnt_qposadr[joints], model.jnt_dofadr[joints]
    target = data.qpos[qpos].copy()
    low, high = env.action_space.low, env.action_space.high  # type: ignore[attr-defined]

    def act() -> np.ndarray:
        torque = kp * (target - data.qpos[qpos]) - kd * data.qvel[qvel]
        return np.clip(torque, low, high).astype(np.float32)

    return act


def choose_gains(split: str | Split) -> tuple[float, float]:
    """The :data:`GAINS` pair that keeps the body up longest on the tuning episodes,
    then earns most (Atari: no gains, ``(0, 0)``)."""
    split = load_split(split)
    if isinstance(split, AtariSplit):
        return 0.0, 0.0

    def score(gains: tuple[float, float]) -> tuple[float, float]:
        e = stand_still_episodes(split, TUNING_EPISODES, TUNING_SEED, gains)
        return float(e["lengths"].mean()), float(e["returns"].mean())

    return max(GAINS, key=score)


def stand_still_reference(
    split: str | Split, episodes: int, seed: int, max_steps: int | None = None
) -> dict[str, Any]:
    """The card's ``references.stand_still`` entry: gains chosen, then ``episodes``
    episodes from ``seed`` (the card's evaluation seed), each at most ``max_steps``."""
    split = load_split(split)
    gains = choose_gains(split)
    e = stand_still_episodes(split, episodes, seed, gains, max_steps)
    entry: dict[str, Any] = {
        "policy": "no-op action" if isinstance(split, AtariSplit) else "PD hold of the start pose",
        "gains": {"kp": gains[0], "kd": gains[1]},
        "episodes": episodes,
        "eval_seed": seed,
        "return_mean": float(e["returns"].mean()),
        "return_std": float(e["returns"].std()),
        "returns": [round(float(r), 6) for r in e["returns"]],
        **fidelity_entry(e),
    }
    return entry


ENV_PACKAGES = ("gymnasium", "mujoco", "ale-py")
"""The packages whose versions decide an env's dynamics, hence a reference's episodes."""


def reusable_reference(
    previous: dict[str, Any] | None, card: dict[str, Any], required: Sequence[str] = ()
) -> dict | None:
    """``previous`` card's stand-still entry where it was measured on ``card``'s terms
    (the env, the episodes and their seed, the env packages' versions) and holds every
    key in ``required`` (the env's behaviour means), else ``None``.

    The reference depends on the env alone, not on the card's policies: a new
    export of a card takes it over instead of measuring it again (ChopperCommand's
    no-op helicopter never dies, so its 50 episodes run to the 27,000-step cap:
    25 of the export's 40 minutes)."""
    entry = (previous or {}).get("references", {}).get("stand_still")
    if not entry or previous is None:
        return None
    same_env = previous.get("env_id") == card["env_id"]
    same_episodes = (entry.get("episodes"), entry.get("eval_seed")) == (
        card.get("episodes"),
        card.get("eval_seed"),
    )
    was, now = previous.get("versions", {}), card.get("versions", {})
    same_versions = all(was.get(name) == now.get(name) for name in ENV_PACKAGES)
    complete = all(key in entry for key in required)
    if not (same_env and same_episodes and same_versions and complete):
        return None
    return {**entry, "measured_on": entry.get("measured_on", previous.get("date"))}


def add_references(
    split: str | Split, zoo: Path | None = None, previous: dict[str, Any] | None = None
) -> dict[str, Any]:
    """Measure the references of a shipped card and write them into it (atomically);
    returns the card. The card's own episodes, seed and evaluation cap are used.
    ``previous`` (the card this one replaces) lends its stand-still entry where
    :func:`reusable_reference` allows; the normalised score is recomputed on the new
    card's scale. The policies' lengths and behaviour means are measured where the
    card lacks them (an export records them as it measures the returns)."""
    from hoil.zoo.export import ATARI_EVAL_MAX_STEPS, EXPORT_SEED
    from hoil.zoo.shipped import zoo_dir

    split = load_split(split)
    path = (zoo or zoo_dir()) / split.name / "card.json"
    try:
        card = json.loads(path.read_text())
    except (OSError, ValueError) as err:
        raise HoilError(f"{path}: no readable zoo card ({err})") from None
    max_steps = ATARI_EVAL_MAX_STEPS if isinstance(split, AtariSplit) else None
    episodes, seed = int(card.get("episodes", 50)), int(card.get("eval_seed", EXPORT_SEED))
    required = behaviour_keys(split)
    entry = reusable_reference(previous, card, required) or stand_still_reference(
        split, episodes, seed, max_steps
    )
    policies = card["policies"]
    low, high = policies["random"]["return_mean"], policies["expert"]["return_mean"]
    entry["normalised"] = round((entry["return_mean"] - low) / (high - low), 4)
    card["references"] = {**card.get("references", {}), "stand_still": entry}
    found = _policy_fidelity(split, card, path.parent, episodes, seed, max_steps, required)
    for role, measured in found:
        policies[role].update(measured)
    atomic_write_text(path, json.dumps(card, indent=2) + "\n")
    return card


def _policy_fidelity(
    split: Split, card: dict[str, Any], folder: Path, episodes: int, seed: int,
    max_steps: int | None, required: Sequence[str] = (),
) -> list[tuple[str, dict[str, float]]]:  # fmt: skip
    """Each card policy's episode length and behaviour means on the card's episodes
    (``random`` and every role with its ``.npz`` in ``folder``) where its entry lacks
    the length or a key in ``required``, acting as the card's returns were measured:
    what the expert's 1 and pi_1's score look like."""
    from hoil.zoo.export import role_actor

    measured = []
    for role, entry in card["policies"].items():
        shipped = role == "random" or (folder / f"{role}.npz").is_file()
        complete = all(key in entry for key in ("length_mean", *required))
        if complete or not shipped:
            continue
        actor, acts_on = role_actor(split, folder, role)
        measured.append(
            (role, fidelity_entry(run_episodes(actor, split, acts_on, episodes, seed, max_steps)))
        )
    return measured
