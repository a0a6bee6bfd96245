"""The learned reward: survival earns nothing by itself under the default (DAC's
absorbing states); the paper's form is kept and pays for every step."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from hoil.algorithms.rewards import (
    PAPER_REWARD_CAP,
    AbsorbingState,
    learned_reward,
    terminal_weight,
)


def _episode_return(length: int, terminated: bool, form: str, absorbing_logit: float = 0.0,
                    gamma: float = 0.99) -> float:  # fmt: skip
    """The discounted learned return of one episode under D = 0.5 everywhere."""
    logits = torch.zeros(length)  # D = 0.5: the discriminator knows nothing
    ends = torch.zeros(length, dtype=torch.bool)
    ends[-1] = terminated
    rewards = learned_reward(logits, ends, absorbing_logit, form, gamma).numpy()
    return float(np.sum(rewards * gamma ** np.arange(length)))


@pytest.mark.parametrize("terminated", [True, False])
def test_an_uninformative_discriminator_pays_nothing_for_surviving(terminated: bool) -> None:
    returns = [_episode_return(n, terminated, "absorbing-logit") for n in (10, 100, 1000)]
    assert returns == [0.0, 0.0, 0.0]
    # the paper's form pays log(2) / cap for every step: a longer episode earns more
    paper = [_episode_return(n, terminated, "paper") for n in (10, 100, 1000)]
    assert paper[0] < paper[1] < paper[2]


def test_the_absorbing_tail_is_the_discounted_sum_of_its_reward_for_ever() -> None:
    gamma, clip = 0.9, 10.0
    logits = torch.tensor([2.0, -3.0])
    ends = torch.tensor([False, True])
    rewards = learned_reward(logits, ends, -5.0, "absorbing-logit", gamma, clip)
    tail = sum((-5.0 / clip) * gamma**k for k in range(1, 2000))  # after the terminal step
    assert rewards[0].item() == pytest.approx(0.2)
    assert rewards[1].item() == pytest.approx(-0.3 + tail, rel=1e-6)
    # clipped: a logit of 50 pays what 10 pays
    assert learned_reward(torch.tensor([50.0]), None, 0.0, "absorbing-logit").item() == 1.0


def test_the_paper_form_is_the_capped_minus_log_one_minus_d_in_zero_one() -> None:
    logits = torch.logit(torch.linspace(0, 1, 101), eps=1e-7)
    r = learned_reward(logits, None, 0.0, "paper")
    assert r.min() < 1e-6 and r.max() == 1 and torch.all(r[1:] >= r[:-1])
    half = learned_reward(torch.zeros(1), torch.ones(1, dtype=torch.bool), 9.0, "paper")
    assert half.item() == pytest.approx(np.log(2) / PAPER_REWARD_CAP)  # no absorbing state
    with pytest.raises(ValueError, match="reward form"):
        learned_reward(torch.zeros(1), form="survival")


def test_the_absorbing_logit_is_the_optimal_discriminator_of_the_point() -> None:
    """Positives terminate once per 330 steps (pi_1), the learner once per 20: falling
    is learner-like, so the absorbing state's logit is negative; as the learner's rate
    falls to the positives', it goes to 0; positives that never end keep it negative."""
    starts = np.array([0, 330, 660, 1000])
    weights = np.ones(1000)
    terminal = terminal_weight(starts, np.array([True, True, False]), weights)
    assert terminal == 2.0
    state = AbsorbingState(terminal, weights.sum())
    assert state.logit == pytest.approx(0.0, abs=1e-6) or state.negative_rate == 0
    state.observe(np.arange(200) % 20 == 0)  # one termination per 20 steps
    assert state.logit == pytest.approx(np.log((0.002 + 1e-4) / (0.05 + 1e-4)))
    state.observe(np.arange(1000) % 500 == 0)  # the learner now ends as rarely as pi_1
    assert state.logit == pytest.approx(0.0, abs=1e-6)
    never = AbsorbingState(terminal_weight(starts, np.zeros(3, bool), weights), 1000.0)
    never.observe(np.arange(1000) % 500 == 0)
    assert never.logit < -2
    # alpha-weighted positives: a terminal sample of weight 0 counts for nothing
    low = weights.copy()
    low[[329, 659]] = 0.0
    assert terminal_weight(starts, np.array([True, True, False]), low) == 0.0


def test_a_termination_memory_pools_the_learners_rate_over_rollouts() -> None:
    """``reward.termination_memory``: rollouts of 2,048 samples with 2 and then 7
    terminations (ChopperCommand's range). Alone, the second rollout's rate flips the
    logit's sign against pi_1's rate of 1/500; pooled with decay 0.5 it is
    (0.5 * 2 + 7) / (0.5 * 2048 + 2048). The pool survives a checkpoint, and a
    checkpoint of before the pool resumes with its last rate."""
    pi1 = AbsorbingState(4.0, 2000.0)  # 1/500
    two, seven = np.arange(2048) % 1024 == 0, np.arange(2048) % 293 == 0
    assert two.sum() == 2 and seven.sum() == 7
    alone = AbsorbingState(4.0, 2000.0, memory=0.0)
    pooled = AbsorbingState(4.0, 2000.0, memory=0.5)
    for state in (alone, pooled):
        state.observe(two)
    assert alone.logit > 0 and pooled.logit == pytest.approx(alone.logit)
    for state in (alone, pooled):
        state.observe(seven)
    assert alone.negative_rate == pytest.approx(7 / 2048)
    assert pooled.negative_rate == pytest.approx(8 / 3072)
    assert alone.logit < pooled.logit < 0
    resumed = AbsorbingState(4.0, 2000.0, memory=0.5)
    resumed.load_state_dict(pooled.state_dict())
    resumed.observe(two)
    pooled.observe(two)
    assert resumed.negative_rate == pooled.negative_rate
    older = AbsorbingState(4.0, 2000.0)
    older.load_state_dict({"negative_rate": 7 / 2048})
    assert older.logit == alone.logit and pi1.negative_rate == 0.0


def test_the_rollout_marks_terminations_but_not_time_limits() -> None:
    """HiddenRewardVecEnv tells a fall (done, not truncated) from a time limit."""
    from hoil.algorithms.rollout import HiddenRewardVecEnv

    class Steps:  # a VecEnv's step_wait: env 0 falls, env 1 hits its time limit, env 2 goes on
        num_envs, observation_space, action_space = 3, None, None
        obs_keys = np.zeros(3, np.int64)

        def step_wait(self):
            infos = [{}, {"TimeLimit.truncated": True}, {}]
            return np.zeros((3, 1)), np.ones(3), np.array([True, True, False]), infos

    env = HiddenRewardVecEnv.__new__(HiddenRewardVecEnv)
    env.venv = Steps()  # type: ignore[assignment]
    env.terminated = np.zeros(3, bool)
    _, rewards, _, _ = env.step_wait()
    assert env.terminated.tolist() == [True, False, False]
    assert rewards.tolist() == [0, 0, 0]  # PPO never sees the true reward
