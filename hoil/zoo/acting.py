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


REACHING_BODIES = ("fingertip", "target")
"""The two bodies whose distance a reaching env's reward pays for (Reacher)."""


def is_reaching(env: gym.Env) -> bool:
    """Whether ``env`` pays a fingertip for its closeness to a target (Reacher): the
    fingertip's distance to the target at an episode's end then says whether a policy
    reached it, which its return alone does not: Reacher-v5 charges the squared
    action at weight 1, so holding still earns 0.83 of its expert, normalised, and a
    policy's return says as much about the size of its actions as about reaching."""
    model = getattr(env.unwrapped, "model", None)
    if model is None or not hasattr(env.unwrapped, "_reward_dist_weight"):
        return False
    try:
        for body in REACHING_BODIES:
            model.body(body)
    except KeyError:
        return False
    return True


def target_distance(env: gym.Env) -> float:
    """The fingertip's distance to the target now (metres; reaching envs only): the
    norm Reacher's distance reward is the negative of."""
    unwrapped = env.unwrapped
    fingertip, target = (unwrapped.get_body_com(b) for b in REACHING_BODIES)  # type: ignore[attr-defined]
    return float(np.linalg.norm(fingertip - target))


BEHAVIOUR_KEYS = {"distances": "forward_distance_mean", "target_distances": "target_distance_mean"}
""":func:`run_episodes`' behaviour arrays, and the card entries that hold their means."""


def behaviour_probe(env: gym.Env) -> Callable[[], dict[str, float]]:
    """Call right after ``env``'s reset; the function it returns, called when the
    episode ends, gives what the policy did in it, beside its return: ``distances``
    (the x distance travelled, on locomotion envs) and ``target_distances`` (the
    fingertip's distance to the target at the end, on reaching envs); ``{}`` on the
    others (Atari). Reads the simulator, never a view: privileged, for measuring."""
    measures: dict[str, Callable[[], float]] = {}
    if is_locomotion(env):
        start = x_position(env)
        measures["distances"] = lambda: x_position(env) - start
    if is_reaching(env):
        measures["target_distances"] = lambda: target_distance(env)
    return lambda: {name: measure() for name, measure in measures.items()}


def behaviour_keys(split: str | Split) -> list[str]:
    """The card keys of the behaviour means that ``split``'s env measures
    (:data:`BEHAVIOUR_KEYS`' values): what a card entry must hold to be complete."""
    env = make_acting_env(split, "learner")
    try:
        has = {"distances": is_locomotion(env), "target_distances": is_reaching(env)}
    finally:
        env.close()
    return [key for name, key in BEHAVIOUR_KEYS.items() if has[name]]


class BehaviourRecord:
    """Per-episode :func:`behaviour_probe` measures of ``episodes`` episodes, each
    array ``(episodes,)``, holding only the measures the env has."""

    def __init__(self, episodes: int) -> None:
        self.episodes = episodes
        self.arrays: dict[str, np.ndarray] = {}

    def add(self, episode: int, measured: dict[str, float]) -> None:
        for name, value in measured.items():
            # nan, not 0, for an episode whose probe lacked the measure
            self.arrays.setdefault(name, np.full(self.episodes, np.nan))[episode] = value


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
    """:func:`evaluate`'s episodes: ``returns``, ``lengths`` and the
    :func:`behaviour_probe` arrays the env has (``distances``, ``target_distances``),
    each ``(episodes,)``: what a policy does, beside what it earns."""
    if episodes < 1:
        raise HoilError(f"episodes must be >= 1, got {episodes}")
    returns = np.zeros(episodes)
    lengths = np.zeros(episodes, dtype=np.int64)
    behaviour = BehaviourRecord(episodes)
    for i in range(episodes):
        env = make_acting_env(split, acts_on)
        rng = np.random.default_rng(seed + i)
        try:
            env.action_space.seed(seed + i)
            obs, _ = env.reset(seed=seed + i)
            probe = behaviour_probe(env)
            done = False
            while not done:
                obs, reward, terminated, truncated, _ = env.step(actor(obs[None], rng)[0])
                returns[i] += float(reward)
                lengths[i] += 1
                done = (
                    terminated or truncated or (max_steps is not None and lengths[i] >= max_steps)
                )
            behaviour.add(i, probe())
        finally:
            env.close()
    return {"returns": returns, "lengths": lengths, **behaviour.arrays}


def fidelity_entry(episodes: dict[str, np.ndarray]) -> dict[str, float]:
    """A card's ``length_mean`` and behaviour means (``forward_distance_mean`` on
    locomotion envs, ``target_distance_mean`` on reaching ones) from
    :func:`run_episodes`' output."""
    entry = {"length_mean": float(episodes["lengths"].mean())}
    for name, key in BEHAVIOUR_KEYS.items():
        if name in episodes:
            entry[key] = float(episodes[name].mean())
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
