"""Two-view envs: shapes, the very same step, gym ids, vectorisation, and no leaks."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

import hoil.envs  # noqa: F401  (registers the hoil/ ids)
from hoil.envs import make_paired_env, make_two_view_vec_env, make_view_env, view_env_id
from hoil.errors import BudgetExceededError, EnvVersionError, HoilError, SplitError
from hoil.oracle import Budget, QueryOracle
from hoil.splits import IndexSplit, load_split
from hoil.testing import SENTINEL, counter_split, sentinel_hopper_split

MUJOCO_V5 = ("Hopper-v5", "Swimmer-v5", "Reacher-v5", "Walker2d-v5", "Humanoid-v5")
ATARI = ("Qbert-v5", "ChopperCommand-v5", "Kangaroo-v5")


@pytest.mark.parametrize("name", (*MUJOCO_V5, "Hopper-v4", "Reacher-v4"))
def test_mujoco_views_are_the_split_indices_of_the_same_step(name):
    split = load_split(name)
    paired, base = make_paired_env(split), gym.make(split.env_id)
    obs, _ = paired.reset(seed=3)
    full, _ = base.reset(seed=3)
    paired.action_space.seed(0)
    for _ in range(20):
        np.testing.assert_array_equal(obs["expert"], full[list(split.expert_indices)])
        np.testing.assert_array_equal(obs["learner"], full[list(split.learner_indices)])
        action = paired.action_space.sample()
        obs, *_ = paired.step(action)
        full, *_ = base.step(action)
    assert paired.observation_space["expert"].shape == split.expert_shape
    assert paired.observation_space["learner"].shape == split.learner_shape


@pytest.mark.parametrize("name", ATARI)
def test_atari_views_are_frames_and_ram_of_the_same_step(name):
    split = load_split(name)
    paired = make_paired_env(split)
    frames = gym.wrappers.FrameStackObservation(
        gym.wrappers.AtariPreprocessing(
            gym.make(split.env_id, **split.ale_kwargs),
            noop_max=30,
            frame_skip=4,
            screen_size=84,
            terminal_on_life_loss=False,
            grayscale_obs=True,
        ),
        4,
    )
    obs, _ = paired.reset(seed=5)
    ref, _ = frames.reset(seed=5)
    paired.action_space.seed(1)
    for _ in range(30):
        assert obs["expert"].shape == (4, 84, 84) and obs["expert"].dtype == np.uint8
        assert obs["learner"].shape == (128,) and obs["learner"].dtype == np.uint8
        np.testing.assert_array_equal(obs["expert"], ref)
        np.testing.assert_array_equal(obs["learner"], frames.unwrapped.ale.getRAM())
        action = paired.action_space.sample()
        obs, *_ = paired.step(action)
        ref, *_ = frames.step(action)
    assert paired.unwrapped.ale.getFloat("repeat_action_probability") == 0.0
    assert paired.action_space.n == len(paired.unwrapped.ale.getMinimalActionSet())


@pytest.mark.parametrize("view", ["expert", "learner", "paired"])
def test_registered_view_ids(view):
    env = gym.make(view_env_id("Walker2d-v5", view))
    obs, _ = env.reset(seed=0)
    if view == "paired":
        assert set(obs) == {"expert", "learner"}
    else:
        assert obs.shape == {"expert": (8,), "learner": (9,)}[view]
    assert gym.make("hoil/Qbert-LearnerView-v5").observation_space.shape == (128,)


def test_split_observation_size_must_match_the_env():
    split = load_split("Reacher-v4")
    wrong = IndexSplit(
        "Reacher-v5",
        "Reacher-v5",
        11,
        split.expert_indices,
        split.learner_indices,
        origin="mine.json",
    )
    with pytest.raises(
        SplitError,
        match=r"mine\.json: Reacher-v5: split expects observation_size 11, but Reacher-v5 observes",
    ):
        make_paired_env(wrong)


def test_env_id_must_match_the_split_version():
    with pytest.raises(EnvVersionError, match="addresses Hopper-v4, not Hopper-v5"):
        make_paired_env("Hopper-v4", env_id="Hopper-v5")


def test_an_unknown_env_version_is_one_clear_error():
    split = load_split("Hopper-v5")
    future = IndexSplit(
        "Hopper-v9",
        "Hopper-v9",
        11,
        split.expert_indices,
        split.learner_indices,
        origin="mine.json",
    )
    with pytest.raises(EnvVersionError, match=r"mine\.json: Hopper-v9: cannot make Hopper-v9"):
        make_paired_env(future)


def test_atari_under_subprocesses_gives_ram_and_hides_frames():
    oracle = QueryOracle(Budget(0.5))
    env = make_two_view_vec_env("Qbert", 2, oracle, seed=0, subprocess=True)
    obs = env.reset()
    for _ in range(6):
        obs, _, _, infos = env.step(np.array([1, 2]))
    assert obs.shape == (2, 128) and obs.dtype == np.uint8
    assert all(not isinstance(v, np.ndarray) or v.size <= 128 for i in infos for v in i.values())
    frames = oracle.reveal(env.obs_keys)
    assert frames.shape == (2, 4, 84, 84) and frames.dtype == np.uint8 and frames.any()
    env.close()


def test_single_view_env_needs_a_known_view():
    with pytest.raises(Exception, match="view must be"):
        make_view_env("Hopper", view="both")


# ------------------------------------------------------------ the learner's env


def _walk(value: Any, path: str = ""):
    """Yield (path, leaf) for every leaf of nested dicts, lists, tuples and arrays."""
    if isinstance(value, dict):
        for key, item in value.items():
            yield from _walk(item, f"{path}.{key}")
    elif isinstance(value, list | tuple):
        for i, item in enumerate(value):
            yield from _walk(item, f"{path}[{i}]")
    else:
        yield path, value


def _contains_sentinel(value: Any) -> list[str]:
    hits = []
    for path, leaf in _walk(value):
        array = np.asarray(leaf) if isinstance(leaf, np.ndarray | float | int) else None
        if array is not None and array.dtype.kind == "f" and np.any(array == SENTINEL):
            hits.append(path)
    return hits


@pytest.mark.parametrize("subprocess", [False, True])
def test_sentinel_expert_views_never_reach_the_learner(subprocess):
    oracle = QueryOracle(Budget(0.5))
    env = make_two_view_vec_env(sentinel_hopper_split(), 2, oracle, seed=0, subprocess=subprocess)
    seen: list[Any] = [
        env.reset(),
        env.reset_infos,
        env.observation_space.low,
        env.observation_space.high,
    ]
    env.action_space.seed(0)
    episodes = 0
    for _ in range(120):  # the sentinel env's episodes last at most 50 steps
        obs, rewards, dones, infos = env.step(np.stack([env.action_space.sample()] * 2))
        seen += [obs, rewards, dones, infos, env.reset_infos, env.obs_keys]
        episodes += int(dones.sum())
    assert episodes >= 4
    assert any(
        "terminal_observation" in info
        for step in seen
        if isinstance(step, list)
        for info in step
        if isinstance(info, dict)
    )
    leaks = _contains_sentinel(seen)
    assert not leaks, f"expert view reached the learner at {leaks[:3]}"
    # Positive control: the sentinel is really there, behind the oracle.
    revealed = oracle.reveal(env.obs_keys)
    assert np.all(revealed == SENTINEL)
    env.close()


@pytest.mark.filterwarnings("ignore:The environment is already wrapped with a `Monitor`")
@pytest.mark.parametrize("subprocess", [False, True])
def test_no_door_to_the_inner_envs(subprocess):
    """Attribute forwarding, sub-env methods and rendering cannot reach expert views,
    also through SB3 wrappers stacked on top."""
    env = make_two_view_vec_env(
        sentinel_hopper_split(), 2, QueryOracle(Budget(0.1)), subprocess=subprocess
    )
    outer = VecNormalize(VecMonitor(env))
    outer.reset()
    for wrapped in (env, outer, outer.venv):
        for name in ("buf_obs", "envs", "remotes", "processes"):
            with pytest.raises(AttributeError):
                getattr(wrapped, name)
    assert not hasattr(env, "venv")  # the wrapper chain ends at the learner's env
    assert env.unwrapped is env and outer.unwrapped is env and outer.venv.venv is env
    with pytest.raises(HoilError, match="does not call sub-env methods"):
        outer.env_method("step", np.zeros(3))
    with pytest.raises(HoilError, match="does not expose sub-env attribute 'env'"):
        env.get_attr("env")
    with pytest.raises(HoilError, match="does not let sub-env attributes be set"):
        env.set_attr("x", 1)
    with pytest.raises(HoilError, match="does not render"):
        env.get_images()
    assert env.get_attr("render_mode") == [None, None] and env.num_envs == 2
    assert env.env_is_wrapped(Monitor) == [True, True]
    env.close()


def test_sb3_wrappers_and_seeding_work_on_top():
    a = make_two_view_vec_env("Hopper", 2, QueryOracle(Budget(0.1)), seed=4)
    b = make_two_view_vec_env("Hopper", 2, QueryOracle(Budget(0.1)), seed=4)
    np.testing.assert_array_equal(a.reset(), b.reset())
    a.seed(9)
    assert not np.array_equal(a.reset(), b.reset())
    normalized = VecNormalize(a)
    obs, *_ = normalized.step(np.zeros((2, 3)))
    assert obs.shape == (2, 5)


def test_gymnasium_major_version_is_checked(monkeypatch):
    monkeypatch.setattr(gym, "__version__", "0.29.1")
    with pytest.raises(EnvVersionError, match=r"needs gymnasium 1\.x, found 0\.29\.1"):
        make_paired_env("Hopper")


def test_the_sentinel_check_itself_detects_a_leak():
    assert _contains_sentinel([{"a": {"b": np.array([1.0, SENTINEL])}}]) == ["[0].a.b"]


def test_terminal_observations_keep_their_own_key():
    oracle = QueryOracle(Budget(1.0))
    env = make_two_view_vec_env(counter_split(), 1, oracle, seed=0)
    obs = env.reset()
    assert obs.tolist() == [[1000.0, 3000.0]]
    for _ in range(7):  # the counter episode lasts 7 steps
        obs, _, dones, infos = env.step(np.array([0]))
    assert dones.tolist() == [True]
    terminal_key = infos[0]["terminal_observation_key"]
    assert infos[0]["terminal_observation"].tolist() == [1007.0, 3007.0]
    assert oracle.reveal(np.array([terminal_key])).tolist() == [[7.0, 2007.0]]
    assert obs.tolist() == [[1000.0, 3000.0]]
    assert oracle.reveal(env.obs_keys).tolist() == [[0.0, 2000.0]]
    assert env.obs_keys[0] == terminal_key + 1


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    n_envs=st.integers(1, 4),
    ratio=st.sampled_from([0.0, 0.1, 0.25, 0.5, 1.0]),
    rounds=st.lists(
        st.tuples(st.integers(1, 9), st.lists(st.integers(0, 999), max_size=12)),
        min_size=1,
        max_size=6,
    ),
)
def test_random_queries_across_vectorised_envs_stay_within_budget(n_envs, ratio, rounds):
    """Step a vectorised env, ask for random samples of what it returned; every reveal
    is the expert half of the very observation the key was issued with."""
    oracle = QueryOracle(Budget(ratio))
    env = make_two_view_vec_env(counter_split(), n_envs, oracle, seed=0)
    learner = {}  # key -> learner view the learner received with it
    obs = env.reset()
    learner.update(zip(env.obs_keys.tolist(), obs.tolist(), strict=True))
    revealed: set[int] = set()
    steps = 0
    for n_steps, picks in rounds:
        for _ in range(n_steps):
            obs, _, _, infos = env.step(np.zeros(n_envs, dtype=np.int64))
            steps += n_envs
            learner.update(zip(env.obs_keys.tolist(), obs.tolist(), strict=True))
            for info in infos:
                if "terminal_observation_key" in info:
                    learner[info["terminal_observation_key"]] = info[
                        "terminal_observation"
                    ].tolist()
        keys = sorted(learner)
        chosen = np.array([keys[p % len(keys)] for p in picks], dtype=np.int64)
        try:
            views = oracle.reveal(chosen)
        except BudgetExceededError:
            assert len(set(chosen.tolist()) - revealed) > oracle.remaining
            continue
        revealed |= set(chosen.tolist())
        for key, view in zip(chosen.tolist(), views.tolist(), strict=True):
            t = learner[key][0] - 1000.0  # learner view is [1000 + t, 3000 + t]
            assert view == [t, 2000.0 + t]
        assert oracle.used == len(revealed) <= Budget(ratio).allowed(steps)
    assert oracle.steps == steps
    env.close()
