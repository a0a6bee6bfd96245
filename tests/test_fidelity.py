"""The evaluation's fidelity metrics: lengths, forward and target distance,
expert-action error."""

from __future__ import annotations

import numpy as np
import pytest

from hoil.envs.views import make_paired_env
from hoil.experiments.fidelity import evaluate_fidelity
from hoil.splits import load_split
from hoil.zoo.acting import evaluate_episodes
from hoil.zoo.policy import ZooPolicy
from hoil.zoo.shipped import policy_path


def _zero_actor(obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    return np.zeros((len(obs), 3), dtype=np.float32)


def test_returns_and_lengths_are_those_of_evaluate_episodes() -> None:
    def act(obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        return rng.uniform(-1, 1, size=(len(obs), 3)).astype(np.float32)

    row = evaluate_fidelity(act, "Hopper", 3, 123, max_steps=200)
    returns, lengths = evaluate_episodes(act, "Hopper", "learner", 3, 123, 200)
    assert row["eval/return_mean"] == pytest.approx(returns.mean(), rel=0, abs=0)
    assert row["eval/length_mean"] == lengths.mean()


def test_the_expert_against_itself_has_no_action_error_and_moves_forward() -> None:
    """Hopper's learner view is the expert's state less some indices, so an actor on it
    cannot be the expert; a paired env under the same seeds gives the expert its state,
    which is what the harness compares with: the expert's own actions score 0."""
    expert = ZooPolicy.load(policy_path("Hopper-v5", "expert"))
    # The actor reads the state of a shadow env stepped in lockstep under the same seed.
    env = make_paired_env(load_split("Hopper"), include_state=True)
    state = [env.reset(seed=7)[0]["state"]]

    def lockstep(obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        action = expert.act(state[0][None], deterministic=True)
        state[0] = env.step(action[0])[0]["state"]
        return action

    row = evaluate_fidelity(lockstep, "Hopper", 1, 7, max_steps=300, expert=expert)
    env.close()
    assert row["eval/expert_action_error"] == 0.0
    assert row["eval/length_mean"] == 300
    assert row["eval/forward_distance"] > 1.0  # the expert hops forward (about 2.4 m/s)

    still = evaluate_fidelity(_zero_actor, "Hopper", 1, 7, max_steps=300, expert=expert)
    assert still["eval/expert_action_error"] > 0.01
    assert abs(still["eval/forward_distance"]) < 0.5  # zero torques: it falls where it stands


def test_reacher_has_no_forward_distance_and_discrete_actions_count_disagreements() -> None:
    reacher = evaluate_fidelity(
        lambda obs, rng: np.zeros((len(obs), 2), np.float32), "Reacher", 1, 0, max_steps=20
    )
    assert "eval/forward_distance" not in reacher and "eval/expert_action_error" not in reacher
    expert = ZooPolicy.load(policy_path("Qbert-v5", "expert"))
    row = evaluate_fidelity(
        lambda obs, rng: np.zeros(len(obs), np.int64), "Qbert", 1, 0, max_steps=50, expert=expert
    )
    assert 0.0 <= row["eval/expert_action_error"] <= 1.0
    assert "eval/forward_distance" not in row and "eval/target_distance" not in row


def test_the_target_distance_is_the_one_reachers_observation_and_reward_use() -> None:
    """The privileged measure agrees with what the env itself shows and pays: its
    observation's fingertip-target offset (``obs[8:10]``; the bodies share a height)
    and its distance reward (weight 1)."""
    import gymnasium as gym

    from hoil.zoo.acting import is_locomotion, is_reaching, target_distance

    env = gym.make("Reacher-v5")
    obs, _ = env.reset(seed=3)
    assert is_reaching(env) and not is_locomotion(env)
    assert target_distance(env) == pytest.approx(float(np.linalg.norm(obs[8:10])), abs=1e-12)
    for _ in range(5):
        obs, _, _, _, info = env.step(np.array([0.5, -0.3], np.float32))
        assert target_distance(env) == pytest.approx(-info["reward_dist"], abs=1e-12)
    env.close()
    hopper = gym.make("Hopper-v5")
    assert not is_reaching(hopper) and is_locomotion(hopper)
    hopper.close()


def test_the_evaluations_target_distance_is_the_episodes_last() -> None:
    """``eval/target_distance`` is the mean over episodes of the distance after each
    episode's last step: a hand-run rollout under the same seeds and actions pays
    ``-distance`` on its last step, and it differs from the start's."""
    import gymnasium as gym

    push = np.array([0.8, -0.6], np.float32)
    row = evaluate_fidelity(lambda obs, rng: np.tile(push, (len(obs), 1)), "Reacher", 2, 11)
    ends, starts = [], []
    for i in range(2):
        env = gym.make("Reacher-v5")
        obs, _ = env.reset(seed=11 + i)
        starts.append(float(np.linalg.norm(obs[8:10])))
        done = False
        while not done:
            _, _, terminated, truncated, info = env.step(push)
            done = terminated or truncated
        ends.append(-info["reward_dist"])
        env.close()
    assert row["eval/target_distance"] == pytest.approx(np.mean(ends), abs=1e-9)
    assert abs(row["eval/target_distance"] - np.mean(starts)) > 0.01


def test_standing_still_ends_where_it_started_and_the_expert_at_the_target() -> None:
    """Reacher's stand-still reference keeps the start's distance to the target (so
    the target distance tells it from reaching), and the card's expert ends far nearer
    than it and than pi_1: what the normalised return blurs (0.83, 1, 0.38)."""
    from hoil.zoo.references import stand_still_episodes
    from hoil.zoo.shipped import read_card

    card = read_card("Reacher-v5")
    gains = tuple(card["references"]["stand_still"]["gains"].values())
    e = stand_still_episodes("Reacher", 3, card["eval_seed"], gains)  # type: ignore[arg-type]
    for i in range(3):
        env = make_paired_env(load_split("Reacher"), include_state=True)
        obs, _ = env.reset(seed=card["eval_seed"] + i)
        assert e["target_distances"][i] == pytest.approx(
            np.linalg.norm(obs["state"][8:10]), abs=2e-3
        )
        env.close()
    policies = card["policies"]
    still = card["references"]["stand_still"]["target_distance_mean"]
    assert policies["expert"]["target_distance_mean"] < 0.25 * still
    assert policies["pi1"]["target_distance_mean"] > 2 * policies["expert"]["target_distance_mean"]


def test_stands_still_is_survival_without_distance() -> None:
    from hoil.experiments.fidelity import stands_still

    # Hopper's card: standing lasts 1,000 steps; the expert hops 19.5 m
    assert stands_still("Hopper-v5", 1000, 0.23) is True  # GAIL-Rand's standing runs
    assert stands_still("Hopper-v5", 840, 0.38) is True  # nearly all of it, nowhere
    assert stands_still("Hopper-v5", 1000, 2.61) is False  # survives, and moves
    assert stands_still("Hopper-v5", 160, 0.2) is False  # falls
    assert stands_still("Reacher-v5", 50, None) is None  # not locomotion
    assert stands_still("Hopper-v5", float("nan"), 0.1) is None
