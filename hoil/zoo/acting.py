"""The env a zoo policy acts in, and the evaluation of a policy by its true return.

An expert reads ``acts_on`` (see :mod:`hoil.zoo.recipes`): the full observation
(``"state"``) or one view of its split. Whatever it reads, the env is the
split's env with the split's wrappers (Atari: no-op starts, frame skip 4), so an
expert trained here behaves the same when the data module records its views.
"""

from __future__ import annotations

from collections.abc import Callable

import gymnasium as gym
import numpy as np

from hoil.envs.views import make_paired_env, make_view_env
from hoil.errors import HoilError
from hoil.splits import AtariSplit, Split, load_split

Actor = Callable[[np.ndarray, np.random.Generator], np.ndarray]
"""``(observations (n, *shape), rng) -> actions (n, *action_shape)``."""


def make_acting_env(split: str | Split, acts_on: str) -> gym.Env:
    """One env whose observation is what a policy that ``acts_on`` reads."""
    split = load_split(split)
    if acts_on == "state":
        if isinstance(split, AtariSplit):
            raise HoilError(f"{split.name}: an Atari expert acts on a view, not on 'state'")
        make_paired_env(split).close()  # the same version and layout checks
        return gym.make(split.env_id)
    if acts_on in ("expert", "learner"):
        return make_view_env(split, acts_on)
    raise HoilError(f"acts_on must be 'state', 'expert' or 'learner', got {acts_on!r}")


def is_locomotion(env: gym.Env) -> bool:
    """Whether ``env`` rewards forward motion (Hopper, Walker2d, Humanoid, Swimmer;
    not Reacher or Atari): its x position is then a measure of what a policy did."""
    return hasattr(env.unwrapped, "_forward_reward_weight")


def x_position(env: gym.Env) -> float:
    """The x coordinate of a MuJoCo body's root (``qpos[0]``; locomotion envs only)."""
    return float(env.unwrapped.data.qpos[0])  # type: ignore[attr-defined]


def evaluate(
    actor: Actor,
    split: str | Split,
    acts_on: str,
    episodes: int,
    seed: int,
    max_steps: int | None = None,
) -> np.ndarray:
    """True returns of ``episodes`` episodes, shape ``(episodes,)``.

    Episode ``i`` resets with ``seed + i`` and draws its random actions from its
    own generator seeded ``seed + i``, so its return does not depend on how many
    episodes run beside it: the first k of 50 re-measure exactly. ``max_steps``
    truncates an episode (``None``: the env's own time limit).
    """
    return run_episodes(actor, split, acts_on, episodes, seed, max_steps)["returns"]


def evaluate_episodes(
    actor: Actor,
    split: str | Split,
    acts_on: str,
    episodes: int,
    seed: int,
    max_steps: int | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`evaluate`'s returns and the episodes' lengths, each ``(episodes,)``.

    Lengths tell apart returns that look alike: on Hopper a policy that stands
    still for 1,000 steps earns ~1,000 from the alive bonus alone."""
    e = run_episodes(actor, split, acts_on, episodes, seed, max_steps)
    return e["returns"], e["lengths"]


def run_episodes(
    actor: Actor,
    split: str | Split,
    acts_on: str,
    episodes: int,
    seed: int,
    max_steps: int | None = None,
) -> dict[str, np.ndarray]:
    """:func:`evaluate`'s episodes: ``returns``, ``lengths`` and, on locomotion envs,
    ``distances`` (the x distance travelled), each ``(episodes,)``: what a policy
    does, beside what it earns."""
    if episodes < 1:
        raise HoilError(f"episodes must be >= 1, got {episodes}")
    returns = np.zeros(episodes)
    lengths = np.zeros(episodes, dtype=np.int64)
    distances = np.zeros(episodes)
    locomotion = False
    for i in range(episodes):
        env = make_acting_env(split, acts_on)
        rng = np.random.default_rng(seed + i)
        try:
            locomotion = is_locomotion(env)
            env.action_space.seed(seed + i)
            obs, _ = env.reset(seed=seed + i)
            start = x_position(env) if locomotion else 0.0
            done = False
            while not done:
                obs, reward, terminated, truncated, _ = env.step(actor(obs[None], rng)[0])
                returns[i] += float(reward)
                lengths[i] += 1
                done = (
                    terminated or truncated or (max_steps is not None and lengths[i] >= max_steps)
                )
            if locomotion:
                distances[i] = x_position(env) - start
        finally:
            env.close()
    out = {"returns": returns, "lengths": lengths}
    if locomotion:
        out["distances"] = distances
    return out


def fidelity_entry(episodes: dict[str, np.ndarray]) -> dict[str, float]:
    """A card's ``length_mean`` and (locomotion) ``forward_distance_mean`` from
    :func:`run_episodes`' output."""
    entry = {"length_mean": float(episodes["lengths"].mean())}
    if "distances" in episodes:
        entry["forward_distance_mean"] = float(episodes["distances"].mean())
    return entry


def random_actor(split: str | Split, acts_on: str) -> Actor:
    """A uniformly random policy over the env's action space (the 0 of normalised scores)."""
    env = make_acting_env(split, acts_on)
    space = env.action_space
    env.close()

    def act(observations: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        n = len(observations)
        if isinstance(space, gym.spaces.Discrete):
            return rng.integers(space.n, size=n)
        assert isinstance(space, gym.spaces.Box)
        return rng.uniform(space.low, space.high, size=(n, *space.shape)).astype(space.dtype)

    return act


def no_op_actor(split: str | Split, acts_on: str = "learner") -> Actor:
    """A policy that imitates nobody by doing nothing: Atari's action 0 (NOOP), MuJoCo's
    zero action (standing still, where the body can)."""
    env = make_acting_env(split, acts_on)
    space = env.action_space
    env.close()

    def act(observations: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        if isinstance(space, gym.spaces.Discrete):
            return np.zeros(len(observations), dtype=np.int64)
        assert isinstance(space, gym.spaces.Box)
        return np.zeros((len(observations), *space.shape), dtype=space.dtype)

    return act
