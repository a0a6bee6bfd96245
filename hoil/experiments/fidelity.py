"""What a policy does, beside what it earns: the run's evaluation episodes, measured.

A return alone cannot tell imitation from survival: on Hopper a policy that
stands still for 1,000 steps earns about 1,000 from the alive bonus. So every
evaluation reports, beside the true return (learner view, seeds from
``EVAL_SEED``):

- ``eval/length_mean``: steps per episode;
- ``eval/forward_distance``: the x distance the body travelled per episode
  (the locomotion envs, those whose reward has a forward term; absent for
  Reacher and Atari);
- ``eval/target_distance``: the fingertip's distance to the target at the
  episode's end (Reacher: holding still keeps the start's distance, about
  0.23 m, and earns 0.83 of the expert's normalised score, paying almost none
  of the squared-action cost that Reacher-v5 charges at weight 1, so the return
  alone cannot say whether a policy reaches);
- ``eval/expert_action_error``: on the learner's own visited states, how far
  its action is from the expert's action there, the expert acting on what it
  was trained on (the full state on MuJoCo): the mean over steps and action
  dimensions of ``(a_learner - a_expert)^2`` for Box actions, the share of
  steps where the two differ for discrete ones.

The episodes run in a paired env that the evaluation harness owns, so the
forward and target distances (read from the simulator) and the expert's input
are privileged: nothing here is
charged to the oracle, read by the learner, or fed back into learning. The
episodes are those of :func:`hoil.zoo.acting.evaluate_episodes` (same env,
seeds and per-episode generators), so the returns are the same numbers.
"""

from __future__ import annotations

from collections.abc import Callable

import gymnasium as gym
import numpy as np

from hoil.envs.views import LEARNER, make_paired_env
from hoil.errors import HoilError
from hoil.splits import IndexSplit, Split, load_split
from hoil.zoo.acting import BEHAVIOUR_KEYS, BehaviourRecord, behaviour_probe
from hoil.zoo.policy import ZooPolicy

Actor = Callable[[np.ndarray, np.random.Generator], np.ndarray]
"""``(raw O_L observations (n, *O_L), rng) -> actions (n, *A)``."""

BEHAVIOUR_METRICS = {
    name: "eval/" + key.removesuffix("_mean") for name, key in BEHAVIOUR_KEYS.items()
}
""":func:`~hoil.zoo.acting.behaviour_probe`'s measures, and the row keys of their means
(``eval/forward_distance``, ``eval/target_distance``)."""


def _action_error(learner: np.ndarray, expert: np.ndarray, discrete: bool) -> float:
    if discrete:
        return float(np.asarray(learner).reshape(-1)[0] != np.asarray(expert).reshape(-1)[0])
    return float(np.mean((np.asarray(learner, np.float64) - np.asarray(expert, np.float64)) ** 2))


def normalised_return(value: float, references: dict[str, float]) -> float | None:
    """``value`` on the card's scale: random 0, the run's expert 1 (``None`` without a card)."""
    if not references:
        return None
    low, high = references["random"], references["expert"]
    return (value - low) / (high - low)


def evaluate_fidelity(
    act: Actor,
    split: str | Split,
    episodes: int,
    seed: int,
    max_steps: int | None = None,
    expert: ZooPolicy | None = None,
) -> dict[str, float]:
    """Returns, lengths, behaviour measures and the expert-action error of ``episodes``
    episodes of ``act``; the ``eval/`` metrics of a run's row (see the module docstring).

    ``expert``: the policy whose action each visited state is compared with
    (``None``: no ``eval/expert_action_error``).
    """
    split = load_split(split)
    if episodes < 1:
        raise HoilError(f"episodes must be >= 1, got {episodes}")
    include_state = isinstance(split, IndexSplit)
    returns = np.zeros(episodes)
    lengths = np.zeros(episodes, dtype=np.int64)
    behaviour = BehaviourRecord(episodes)
    errors: list[float] = []
    for i in range(episodes):
        env = make_paired_env(split, include_state=include_state)  # one per episode, as
        try:  # evaluate_episodes does: an episode's numbers do not depend on the others
            discrete = isinstance(env.action_space, gym.spaces.Discrete)
            box = env.action_space if isinstance(env.action_space, gym.spaces.Box) else None
            rng = np.random.default_rng(seed + i)
            env.action_space.seed(seed + i)
            obs, _ = env.reset(seed=seed + i)
            probe = behaviour_probe(env)
            done = False
            while not done:
                action = act(obs[LEARNER][None], rng)[0]
                if expert is not None:
                    # the paired env's keys are the zoo's acts_on names: state, expert, learner
                    seen = obs[expert.acts_on][None]
                    expert_action = expert.act(seen, deterministic=True)[0]
                    mine = action if box is None else np.clip(action, box.low, box.high)
                    errors.append(_action_error(mine, expert_action, discrete))
                obs, reward, terminated, truncated, _ = env.step(action)
                returns[i] += float(reward)
                lengths[i] += 1
                done = (
                    terminated or truncated or (max_steps is not None and lengths[i] >= max_steps)
                )
            behaviour.add(i, probe())
        finally:
            env.close()
    row: dict[str, float] = {
        "eval/return_mean": float(returns.mean()),
        "eval/return_std": float(returns.std()),
        "eval/length_mean": float(lengths.mean()),
    }
    for name, key in BEHAVIOUR_METRICS.items():
        if name in behaviour.arrays:
            row[key] = float(behaviour.arrays[name].mean())
    if expert is not None:
        row["eval/expert_action_error"] = float(np.mean(errors))
    return row


SURVIVAL_SHARE = 0.8
"""A policy "stands still" if it lasts at least this share of the stand-still
reference's episode length ..."""
DISTANCE_SHARE = 0.1
"""... and travels less than this share of the strong expert's distance."""


def stands_still(env: str, length: float | None, distance: float | None) -> bool | None:
    """Whether a policy that lasts ``length`` steps and travels ``distance`` metres per
    episode earns its score by surviving: at least :data:`SURVIVAL_SHARE` of the card's
    stand-still length, less than :data:`DISTANCE_SHARE` of its expert's distance.
    ``None`` where it cannot be told: not a locomotion env, or no card or numbers.
    On Hopper: 800 steps and under 1.95 m (the expert hops 19.5 m in 1,000 steps).
    Reacher's episodes all last 50 steps: there ``eval/target_distance`` beside the
    card's stand-still one (the start's distance) says whether a policy reached."""
    from hoil.errors import HoilError
    from hoil.splits.registry import base_split_name
    from hoil.zoo.shipped import read_card

    if length is None or distance is None or np.isnan(length) or np.isnan(distance):
        return None
    try:
        card = read_card(base_split_name(env))
    except HoilError:
        return None
    still = card.get("references", {}).get("stand_still", {})
    expert = card["policies"]["expert"].get("forward_distance_mean")
    if "length_mean" not in still or expert is None:
        return None
    return bool(
        length >= SURVIVAL_SHARE * still["length_mean"] and abs(distance) < DISTANCE_SHARE * expert
    )
