"""Single-view envs report only allow-listed info keys; every printed gymnasium id exists.

A learner-view env that passed the underlying env's infos through would hand the
learner expert-view features (Reacher's ``reward_dist``, Swimmer's
``distance_from_origin``, Hopper's ``reward_forward``) as soon as a user plugs
``hoil/<Family>-LearnerView-v5`` into another library.
"""

from __future__ import annotations

import re

import gymnasium as gym
import numpy as np
import pytest

import hoil.envs  # noqa: F401  (registers the hoil/ ids)
from hoil.cli import main
from hoil.envs import make_paired_env, make_view_env, view_env_id
from hoil.envs.views import DEFAULT_INFO_KEYS
from hoil.splits import IndexSplit, list_splits
from hoil.testing import SENTINEL, sentinel_hopper_split

FAMILIES = ("Hopper", "Walker2d", "Swimmer", "Reacher", "Humanoid", "Qbert")


def _info_keys_over_steps(env: gym.Env, steps: int, seed: int = 0) -> tuple[set[str], int]:
    """Every info key ``env`` reports over ``steps`` random steps (resetting at an
    episode end), and the number of episode ends seen."""
    _, info = env.reset(seed=seed)
    env.action_space.seed(seed)
    keys, ends = set(info), 0
    for _ in range(steps):
        _, _, terminated, truncated, info = env.step(env.action_space.sample())
        keys |= set(info)
        if terminated or truncated:
            ends += 1
            _, info = env.reset()
            keys |= set(info)
    return keys, ends


@pytest.mark.parametrize("view", ["learner", "expert"])
@pytest.mark.parametrize("family", FAMILIES)
def test_registered_single_view_ids_report_only_allowed_info_keys(family, view):
    env = gym.make(view_env_id(f"{family}-v5", view), max_episode_steps=3)
    keys, ends = _info_keys_over_steps(env, steps=7)
    env.close()
    assert ends >= 2  # through episode ends, not only the first steps
    leaked = keys - DEFAULT_INFO_KEYS
    assert not leaked, f"{family} {view} view leaks {sorted(leaked)}"


@pytest.mark.parametrize("view", ["learner", "expert"])
def test_make_view_env_reports_only_allowed_info_keys(view):
    env = make_view_env("Reacher", view)
    keys, _ = _info_keys_over_steps(env, steps=3)
    assert keys <= DEFAULT_INFO_KEYS


def test_a_careless_env_cannot_leak_the_expert_view_through_infos():
    env = make_view_env(sentinel_hopper_split(), "learner")
    obs, info = env.reset(seed=0)
    assert info == {}
    for _ in range(5):
        obs, _, _, _, info = env.step(env.action_space.sample())
        assert info == {}
        assert not np.isin(SENTINEL, obs)


def test_episode_statistics_wrapped_outside_still_arrive():
    env = gym.wrappers.RecordEpisodeStatistics(
        gym.make("hoil/Reacher-LearnerView-v5", max_episode_steps=2)
    )
    env.reset(seed=0)
    env.step(env.action_space.sample())
    _, _, _, truncated, info = env.step(env.action_space.sample())
    assert truncated and set(info) == {"episode"} and info["episode"]["l"] == 2


def test_the_paired_env_keeps_its_infos_for_the_harness():
    """The paired env holds the expert view anyway; TwoViewVecEnv filters its infos."""
    env = make_paired_env("Reacher")
    env.reset(seed=0)
    *_, info = env.step(env.action_space.sample())
    assert "reward_dist" in info


def _printed_ids(capsys, name: str) -> list[str]:
    assert main(["splits", "show", name]) == 0
    line = next(line for line in capsys.readouterr().out.splitlines() if "gymnasium ids:" in line)
    return re.findall(r"hoil/\S+?-v\d+", line)


def _every_builtin_split_name() -> list[str]:
    names = [s.name for s in list_splits()]
    full = [s.name.replace("-v", ".full-v") for s in list_splits() if isinstance(s, IndexSplit)]
    return names + full + ["Hopper.full"]


def test_every_id_printed_by_splits_show_can_be_made(capsys):
    for name in _every_builtin_split_name():
        ids = _printed_ids(capsys, name)
        assert len(ids) == 3, (name, ids)
        for env_id in ids:
            assert env_id in gym.registry, f"splits show {name} prints unregistered {env_id}"
            gym.make(env_id).close()


def test_the_full_learner_view_is_the_full_observation():
    env = gym.make("hoil/Hopper.full-LearnerView-v5")
    obs, info = env.reset(seed=0)
    assert obs.shape == (11,) and info == {}
    np.testing.assert_array_equal(obs, gym.make("Hopper-v5").reset(seed=0)[0])
