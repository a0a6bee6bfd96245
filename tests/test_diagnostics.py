"""H/O/N diagnostics: Eqs. 3-8 by hand, and the harness leaves the oracle untouched."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from hoil.experiments.diagnostics import hon_metrics


def test_hon_metrics_by_hand() -> None:
    expert = np.array([1, 1, 1, 0, 0, -1, -1, -1, -1, 0])
    learner = np.array([1, 0, 1, 0, 1, -1, 0, -1, 1, 0])
    m = hon_metrics(expert, learner)
    assert m["hon/percentage_H"] == 0.3 and m["hon/percentage_O"] == 0.3
    assert m["hon/percentage_N"] == 0.4
    assert m["hon/accuracy_H"] == pytest.approx(2 / 3)
    assert m["hon/accuracy_O"] == pytest.approx(2 / 3)
    assert m["hon/accuracy_N"] == pytest.approx(2 / 4)
    empty = hon_metrics(np.array([1, 1]), np.array([1, 0]))
    assert math.isnan(empty["hon/accuracy_N"]) and empty["hon/percentage_N"] == 0


def test_diagnostics_are_logged_and_charge_nothing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from hoil.experiments.run import Run
    from hoil.testing import random_zoo_policy, tiny_run_config

    monkeypatch.setenv("HOIL_CACHE", str(tmp_path))
    policy = tmp_path / "p.npz"
    random_zoo_policy("Hopper-v5", "state", seed=1).save(policy)
    options = {"weighting": {"pretrain_steps": 20}, "rejection_pretrain_steps": 20,
               "bc_steps": 20}  # fmt: skip
    rows = {}
    for diagnostics in (False, True):
        config = tiny_run_config("iwre", policy, method_options=options, budget_ratio=0.1,
                                 diagnostics=diagnostics)  # fmt: skip
        rows[diagnostics] = Run(config, tmp_path / str(diagnostics), log=lambda _: None).train()
    assert (tmp_path / "True" / "hon.png").exists()
    assert not (tmp_path / "False" / "hon.png").exists()
    with_hon = rows[True][-1]
    assert {"hon/accuracy_H", "hon/percentage_O"} <= set(with_hon)
    assert sum(with_hon[f"hon/percentage_{k}"] for k in "HON") == pytest.approx(1.0)
    for policy in ("zero_action", "random_action"):  # D_w1's calibration off its data
        assert 0.0 <= with_hon[f"diag/d1_expert_rate_{policy}"] <= 1.0
    assert "diag/d1_expert_rate_zero_action" not in rows[False][-1]
    # The privileged diagnostics changed nothing the learner sees or spends.
    for key in ("eval/return_mean", "oracle/queries_used", "oracle/steps", "disc/loss"):
        assert rows[True][-1][key] == rows[False][-1][key]


@pytest.mark.parametrize(
    ("method", "budget"), [("bc", 0.25), ("gail", 0.25), ("ppo-l", 0.25), ("gail-rand", 0.0)]
)
def test_diagnostics_of_a_method_without_d_w1_are_refused_before_the_run(
    method: str, budget: float
) -> None:
    """H/O/N labels need D_w1: a method that has none (at this budget) is refused when
    the config is made, not at its first evaluation."""
    from hoil.errors import HoilError
    from hoil.experiments.run import EvaluationConfig, RunConfig

    with pytest.raises(HoilError, match="--diagnostics reads H/O/N labels from D_w1"):
        RunConfig(method=method, budget_ratio=budget, evaluation=EvaluationConfig(diagnostics=True))


def test_diagnostics_of_the_rand_methods_label_with_d_w1_alone(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """IW, GAIL-Rand and IW-Rand have D_w1 and no g1: every sample is accepted (H or N)."""
    from hoil.experiments.run import Run
    from hoil.testing import random_zoo_policy, tiny_run_config

    monkeypatch.setenv("HOIL_CACHE", str(tmp_path))
    policy = tmp_path / "p.npz"
    random_zoo_policy("Hopper-v5", "state", seed=1).save(policy)
    config = tiny_run_config("gail-rand", policy, steps=512, budget_ratio=0.1,
                             method_options={"weighting": {"pretrain_steps": 20}},
                             diagnostics=True)  # fmt: skip
    last = Run(config, tmp_path / "run", log=lambda _: None).train()[-1]
    assert last["hon/percentage_O"] == 0.0  # no rejection model: nothing is rejected
    assert last["hon/percentage_H"] + last["hon/percentage_N"] == pytest.approx(1.0)


def test_labeller_profile_by_hand_and_in_chunks() -> None:
    """The labeller's shares on one policy's samples, whatever the chunk size."""
    import torch

    from hoil.experiments.diagnostics import labeller_profile

    class Labels:  # D_w1 in column 0, the three-way label in column 1
        def expert_view_verdict(
            self, views: np.ndarray, actions: object
        ) -> tuple[torch.Tensor, torch.Tensor]:
            return torch.as_tensor(views[:, 1]).long(), torch.as_tensor(views[:, 0]).float()

    views = np.array([[0.9, 1], [0.2, -1], [0.6, 0], [0.1, 0]])
    profile = labeller_profile(Labels(), views, np.zeros(4), chunk=3)
    assert profile["d1_mean"] == pytest.approx(0.45)
    assert profile["d1_expert_share"] == 0.5
    assert (profile["share_H"], profile["share_O"], profile["share_N"]) == (0.25, 0.5, 0.25)
    assert labeller_profile(Labels(), views, np.zeros(4), chunk=1) == pytest.approx(profile)


def test_paired_rollout_returns_the_true_returns_and_acts_on_any_view() -> None:
    """An actor on the full state (a MuJoCo zoo policy's view) gets the state; the
    returns are the env's own, episode by episode."""
    import gymnasium as gym

    from hoil.envs.views import STATE
    from hoil.experiments.diagnostics import paired_rollout, rollout_both_views
    from hoil.splits import load_split

    split = load_split("Hopper-v5")
    seen: list[tuple[int, ...]] = []

    def still(obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        seen.append(obs.shape)
        return np.zeros((len(obs), 3), dtype=np.float32)

    expert, learner, actions, returns = paired_rollout(split, still, STATE, 2, 7, max_steps=25)
    assert seen[0] == (1, 11) and len(expert) == len(learner) == len(actions) == 50
    env = gym.make("Hopper-v5")
    for i, value in enumerate(returns):
        env.reset(seed=7 + i)
        by_hand = sum(float(env.step(np.zeros(3, dtype=np.float32))[1]) for _ in range(25))
        assert value == pytest.approx(by_hand)
    env.close()
    views = rollout_both_views(split, lambda obs, rng: np.zeros((len(obs), 3)), 2, 7, 25)
    assert [v.shape for v in views] == [expert.shape, learner.shape, actions.shape]
