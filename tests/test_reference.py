"""Reference data (random and no-op episodes in both views): D_w1's extra negatives."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch
from gymnasium import spaces

from hoil.algorithms.weighting import WeightingConfig, pi1_alpha, pretrained_d1
from hoil.data.containers import Demonstrations, EvolvingData
from hoil.errors import HoilError


def _one_dimensional(centre: float, n_episodes: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """``n_episodes`` of 40 steps around ``centre`` (1-D views) and their offsets."""
    rng = np.random.default_rng(seed)
    views = centre + 0.1 * rng.standard_normal((40 * n_episodes, 1))
    return views, np.arange(0, 40 * n_episodes + 1, 40)


def _data(centre: float, seed: int) -> EvolvingData:
    views, starts = _one_dimensional(centre, 5, seed)
    n = len(views)
    return EvolvingData("Line-v0", views, views.copy(), np.zeros(n, np.int64), starts,
                        np.zeros(5))  # fmt: skip


def test_reference_negatives_teach_d_w1_that_the_far_side_is_not_the_expert() -> None:
    """The expert at +1, pi_1 at -1: D_w1 alone extrapolates "expert" to +3, where a
    policy of neither kind goes; with that policy's samples as negatives it does not,
    and still tells the expert from pi_1. alpha stays pi_1's alone."""
    views, starts = _one_dimensional(1.0, 5, 0)
    demos = Demonstrations("Line-v0", views, np.zeros(len(views), np.int64), starts, np.zeros(5))
    pi1, reference = _data(-1.0, 1), _data(3.0, 2)
    far, expert_side = np.array([[3.0]]), np.array([[1.0]])
    config = WeightingConfig(pretrain_steps=400)
    space = spaces.Discrete(2)
    probabilities = {}
    for name, extra in (("alone", None), ("with reference", reference)):
        d1, stats = pretrained_d1(demos, pi1, space, config, torch.Generator().manual_seed(0),
                                  extra)  # fmt: skip
        probabilities[name] = [float(d1.prob(v, np.zeros(1, np.int64))) for v in (far, expert_side)]
        assert float(d1.prob(np.array([[-1.0]]), np.zeros(1, np.int64))) < 0.5
        weights, _ = pi1_alpha(d1, config)
        assert len(weights) == len(pi1) and len(d1.pi1.obs) == len(pi1)
        assert ("d1/heldout_accuracy_reference" in stats) == (extra is not None)
        if extra is None:  # the paper's D_w1: its negatives are pi_1's
            assert torch.equal(d1.negatives().obs, d1.pi1.obs)
    assert probabilities["alone"][0] > 0.5  # the far side looks like the expert's
    assert probabilities["with reference"][0] < 0.5
    assert probabilities["with reference"][1] > 0.5


def test_evolving_data_concatenate_keeps_every_episode() -> None:
    a, b = _data(-1.0, 1), _data(3.0, 2)
    both = EvolvingData.concatenate([a, b])
    assert len(both) == len(a) + len(b) and both.n_episodes == a.n_episodes + b.n_episodes
    np.testing.assert_array_equal(both.episode_starts[a.n_episodes :] - len(a), b.episode_starts)
    np.testing.assert_array_equal(both.expert_observations[len(a) :], b.expert_observations)
    other = EvolvingData("Other-v0", a.expert_observations, a.learner_observations, a.actions,
                         a.episode_starts, a.returns)  # fmt: skip
    with pytest.raises(HoilError, match="one split"):
        EvolvingData.concatenate([a, other])


def test_load_reference_records_random_then_no_op_episodes(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from hoil.data.datasets import REFERENCE_EPISODE_STEPS, load_reference

    monkeypatch.setenv("HOIL_CACHE", str(tmp_path))
    reference = load_reference("Hopper", 2, seed=5)
    assert reference.n_episodes == 4 and reference.split == "Hopper-v5"
    random_part = reference.actions[: reference.episode_starts[2]]
    no_op_part = reference.actions[reference.episode_starts[2] :]
    assert np.abs(random_part).min(axis=1).max() > 0  # uniform actions
    assert not no_op_part.any()  # the zero action, standing still
    assert np.diff(reference.episode_starts).max() <= REFERENCE_EPISODE_STEPS
    again = load_reference("Hopper", 2, seed=5)  # found and verified, not made again
    np.testing.assert_array_equal(again.expert_observations, reference.expert_observations)


def test_data_reference_is_checked_and_reaches_d_w1_in_a_run(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from hoil.experiments.run import DataConfig, Run
    from hoil.testing import random_zoo_policy, tiny_run_config

    for bad in (-1, 1.5, True, "2"):
        with pytest.raises(HoilError, match=r"data\.reference must be an integer >= 0"):
            DataConfig(reference=bad)  # type: ignore[arg-type]
    monkeypatch.setenv("HOIL_CACHE", str(tmp_path))
    policy = tmp_path / "p.npz"
    random_zoo_policy("Hopper-v5", "state", seed=1).save(policy)
    config = tiny_run_config("iw-rand", policy, steps=512, budget_ratio=0.1,
                             method_options={"weighting": {"pretrain_steps": 20}})  # fmt: skip
    config = replace(config, data=replace(config.data, reference=1))
    rows = Run(config, tmp_path / "run", log=lambda _: None).train()
    assert 0.0 <= rows[0]["d1/heldout_accuracy_reference"] <= 1.0
    recorded = (tmp_path / "run" / "config.json").read_text()
    assert '"reference": 1' in recorded
