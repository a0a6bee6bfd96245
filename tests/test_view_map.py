"""The expert-to-learner view map and the mapped demonstrations among D_w2's positives."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from hoil.algorithms.adversarial import PRESETS, Adversarial, AdversarialConfig
from hoil.algorithms.core import PPOConfig, build_learner
from hoil.algorithms.rewards import terminal_weight
from hoil.algorithms.view_map import ViewMap, ViewMapConfig, r_squared, windowed
from hoil.data.datasets import load_demonstrations, load_evolving
from hoil.errors import HoilError, OptionError
from hoil.oracle import Budget
from hoil.testing import random_zoo_policy


def test_windows_look_back_within_each_episode_only() -> None:
    views = np.arange(5, dtype=np.float32)[:, None]  # steps 0..4; episodes [0, 3) and [3, 5)
    actions = 10 + np.arange(5, dtype=np.float32)
    out = windowed(views, actions, np.array([0, 3, 5]), window=3)
    assert out.shape == (5, 6)  # (view, action) newest first, 3 steps
    np.testing.assert_array_equal(
        out[:, 0::2], [[0, 0, 0], [1, 0, 0], [2, 1, 0], [3, 3, 3], [4, 3, 3]]
    )
    np.testing.assert_array_equal(out[:, 1::2], out[:, 0::2] + 10)


def _paired(episodes: int, length: int, seed: int) -> tuple[np.ndarray, ...]:
    """Positions as the expert view, their step-to-step change as the learner view:
    a map needs two steps of the expert view to tell it."""
    rng = np.random.default_rng(seed)
    positions = np.cumsum(rng.normal(size=(episodes, length, 2)), axis=1).reshape(-1, 2)
    starts = np.arange(0, episodes * length + 1, length)
    change = (
        positions
        - positions[np.maximum(np.arange(len(positions)) - 1, np.repeat(starts[:-1], length))]
    )
    actions = rng.normal(size=(len(positions), 1)).astype(np.float32)
    return positions.astype(np.float32), actions, starts, change.astype(np.float32)


def test_the_map_recovers_a_learner_view_that_needs_its_window() -> None:
    """o_L = o_E(t) - o_E(t - 1): a window of 2 steps predicts it on new episodes, one
    step cannot."""
    train, test = _paired(40, 50, seed=0), _paired(10, 50, seed=1)
    scores = {}
    for window in (1, 2):
        view_map = ViewMap(
            ViewMapConfig(window=window, hidden=64, steps=800), torch.Generator().manual_seed(0)
        )
        stats = view_map.fit(*train)
        assert np.isfinite(stats["view_map/loss"])
        scores[window] = r_squared(view_map(*test[:3]), test[3]).mean()
    assert scores[2] > 0.9
    assert scores[1] < 0.5


def test_the_map_refuses_to_apply_before_it_is_fitted() -> None:
    with pytest.raises(RuntimeError, match="fit"):
        ViewMap(ViewMapConfig(), torch.Generator())(*_paired(1, 5, 0)[:3])


PPO = PPOConfig(n_envs=2, n_steps=128, batch_size=64, n_epochs=2)


def test_mapped_demonstrations_carry_their_share_of_d_w2s_positives(tmp_path: Path) -> None:
    """The demonstrations join D_w2's positives after pi_1's, each the same weight,
    together the set share; pi_1's weights are those of the run without the option."""
    expert, weak = tmp_path / "expert.npz", tmp_path / "weak.npz"
    random_zoo_policy("Hopper-v5", "state", seed=1).save(expert)
    random_zoo_policy("Hopper-v5", "state", seed=2).save(weak)
    demos = load_demonstrations("Hopper", 3, policy=str(expert), cache=tmp_path)
    evolving = load_evolving("Hopper", 3, policy=str(weak), cache=tmp_path)
    fast = ViewMapConfig(steps=200)
    weights, rates = {}, {}
    for share in (None, 0.3):
        method = Adversarial(
            replace(PRESETS["gail"], mapped_demonstrations=share, view_map=fast), "gail"
        )
        torch.manual_seed(0)
        build_learner("Hopper", method, demos, evolving, Budget(0.0), PPO, seed=5)
        weights[share] = method.positives().weights
        rates[share] = method.absorbing.positive_rate
        if share is not None:
            assert "view_map/r2_fitted" in method.metrics()
            mapped_obs = method.positives().obs[len(evolving) :]
            assert mapped_obs.shape == (len(demos), len(method.context.split.learner_indices))
            assert torch.isfinite(mapped_obs).all()
    n = len(evolving)
    assert len(weights[None]) == n
    assert len(weights[0.3]) == n + len(demos)
    torch.testing.assert_close(weights[0.3][:n], weights[None])
    mapped = weights[0.3][n:]
    assert torch.all(mapped == mapped[0])
    assert abs(float(mapped.sum() / weights[0.3].sum()) - 0.3) < 1e-6
    # the absorbing state's positive side counts the demonstrations' terminations too
    assert demos.terminated is not None and demos.terminated.any()  # a random "expert" falls
    ends = terminal_weight(evolving.episode_starts, evolving.terminated, weights[None].numpy())
    assert rates[None] == pytest.approx(ends / float(weights[None].sum()))
    ends += terminal_weight(demos.episode_starts, demos.terminated, mapped.numpy())
    assert rates[0.3] == pytest.approx(ends / float(weights[0.3].sum()))


@pytest.mark.parametrize("share", [0, 1, 1.5, -0.2, True, "half"])
def test_a_mapped_share_outside_the_open_unit_interval_is_refused(share: object) -> None:
    with pytest.raises(OptionError, match="mapped_demonstrations"):
        AdversarialConfig(mapped_demonstrations=share)  # type: ignore[arg-type]


def test_mapped_demonstrations_are_refused_for_homogeneous_gail_and_pixel_views() -> None:
    with pytest.raises(OptionError, match="mapped demonstrations"):
        replace(PRESETS["gail-homogeneous"], mapped_demonstrations=0.5)
    method = Adversarial(replace(PRESETS["iwre"], mapped_demonstrations=0.5), "iwre")
    pixels = SimpleNamespace(observations=np.zeros((2, 4, 84, 84), np.uint8))
    context = SimpleNamespace(demonstrations=pixels, evolving=None,
                              split=SimpleNamespace(name="Qbert-v5"))  # fmt: skip
    with pytest.raises(HoilError, match="vector expert views"):
        method._mapped_demonstrations(context)  # type: ignore[arg-type]
