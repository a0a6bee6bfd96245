"""Datasets: both views, shapes, determinism to the byte, and the corrupt/mismatch errors."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from hoil.cli import main
from hoil.data.collect import stack_frames
from hoil.data.datasets import (
    DatasetSpec,
    load_demonstrations,
    load_evolving,
    make_dataset,
    open_dataset,
)
from hoil.data.store import MANIFEST, read_episodes
from hoil.envs import make_paired_env
from hoil.errors import HoilError
from hoil.splits import load_split
from hoil.testing import random_zoo_policy


@pytest.fixture
def hopper_policy(tmp_path: Path) -> str:
    path = tmp_path / "policy.npz"
    random_zoo_policy("Hopper-v5", "state", seed=1).save(path)
    return str(path)


@pytest.fixture
def qbert_policy(tmp_path: Path) -> str:
    path = tmp_path / "ram_policy.npz"
    random_zoo_policy("Qbert-v5", "learner", seed=1, deterministic=False).save(path)
    return str(path)


def _hdf5(folder: Path) -> Path:
    return folder / "data" / "main_data.hdf5"


def test_hopper_demos_hold_only_the_expert_view(tmp_path: Path, hopper_policy: str) -> None:
    demos = load_demonstrations("Hopper", 3, seed=0, policy=hopper_policy, cache=tmp_path)
    split = load_split("Hopper-v5")
    assert demos.observations.shape == (len(demos), len(split.expert_indices))
    assert demos.actions.shape == (len(demos), 3)
    assert demos.n_episodes == 3 and demos.episode_starts[-1] == len(demos)
    # Replaying the recorded actions from the recorded reset seeds reproduces
    # the demonstrations: they are O_E of the very states the expert visited.
    env = gym.make("Hopper-v5")
    obs, _ = env.reset(seed=0)  # episode 0 of seed 0 resets with seed 0 * 1000 + 0
    for t in range(demos.episode_starts[1]):
        np.testing.assert_array_equal(demos.observations[t], obs[list(split.expert_indices)])
        obs, *_ = env.step(demos.actions[t])
    folder = DatasetSpec("Hopper-v5", "demos", 3, 0, hopper_policy).folder(tmp_path)
    episodes = read_episodes(folder)
    assert not isinstance(episodes[0].observations, dict)  # one view, no learner data
    assert np.isclose(demos.returns.sum(), sum(e.rewards.sum() for e in episodes))


def test_hopper_evolving_data_pairs_both_views_of_one_step(
    tmp_path: Path, hopper_policy: str
) -> None:
    data = load_evolving("Hopper", 2, seed=3, policy=hopper_policy, cache=tmp_path)
    split = load_split("Hopper-v5")
    assert data.expert_observations.shape == (len(data), 6)
    assert data.learner_observations.shape == (len(data), 5)
    env = gym.make("Hopper-v5")
    obs, _ = env.reset(seed=3 * 1000 + 500)
    for t in range(data.episode_starts[1]):
        np.testing.assert_array_equal(data.expert_observations[t], obs[list(split.expert_indices)])
        np.testing.assert_array_equal(
            data.learner_observations[t], obs[list(split.learner_indices)]
        )
        obs, *_ = env.step(data.actions[t])


def test_atari_frames_are_stored_once_and_stacks_rebuilt_exactly(
    tmp_path: Path, qbert_policy: str
) -> None:
    spec = DatasetSpec("Qbert-v5", "evolving", 2, 0, qbert_policy, max_episode_steps=40)
    data = load_evolving("Qbert", 2, 0, qbert_policy, tmp_path, max_episode_steps=40)
    assert data.expert_observations.shape == (80, 4, 84, 84)
    assert data.expert_observations.dtype == np.uint8
    assert data.learner_observations.shape == (80, 128)
    folder = spec.folder(tmp_path)
    stored = read_episodes(folder)[0].observations["expert"]
    assert stored.shape == (41, 84, 84)  # one frame per step, plus the final one
    # Replay episode 0 in the paired env: the rebuilt stacks and the RAM match.
    env = make_paired_env("Qbert-v5")
    obs, _ = env.reset(seed=500)
    for t in range(40):
        np.testing.assert_array_equal(data.expert_observations[t], obs["expert"])
        np.testing.assert_array_equal(data.learner_observations[t], obs["learner"])
        obs, *_ = env.step(data.actions[t])


def test_stack_frames_pads_each_episode_with_its_first_frame() -> None:
    frames = np.arange(5)[:, None, None] * np.ones((1, 2, 2), np.uint8)
    stacks = stack_frames(frames, np.array([0, 3, 5]), 3)
    assert stacks[:, :, 0, 0].tolist() == [[0, 0, 0], [0, 0, 1], [0, 1, 2], [3, 3, 3], [3, 3, 4]]


def test_same_seed_same_bytes_other_seed_other_data(tmp_path: Path, hopper_policy: str) -> None:
    spec = DatasetSpec("Hopper-v5", "evolving", 2, 0, hopper_policy)
    first = make_dataset(spec, tmp_path / "a")
    second = make_dataset(spec, tmp_path / "b")
    for name in ("data/main_data.hdf5", "data/metadata.json"):
        assert (first / name).read_bytes() == (second / name).read_bytes()
    other = make_dataset(DatasetSpec("Hopper-v5", "evolving", 2, 1, hopper_policy), tmp_path)
    assert _hdf5(other).read_bytes() != _hdf5(first).read_bytes()


def test_missing_dataset_is_generated_once_then_reused(tmp_path: Path, hopper_policy: str) -> None:
    spec = DatasetSpec("Hopper-v5", "demos", 1, 0, hopper_policy)
    with pytest.raises(HoilError, match="no such dataset; run: hoil data make"):
        open_dataset(spec, tmp_path, generate=False)
    folder, _, _ = open_dataset(spec, tmp_path)
    stamp = _hdf5(folder).stat().st_mtime_ns
    open_dataset(spec, tmp_path)
    assert _hdf5(folder).stat().st_mtime_ns == stamp


def test_corrupt_dataset_is_a_clear_error(tmp_path: Path, hopper_policy: str) -> None:
    spec = DatasetSpec("Hopper-v5", "demos", 1, 0, hopper_policy)
    folder = make_dataset(spec, tmp_path)
    data = bytearray(_hdf5(folder).read_bytes())
    data[len(data) // 2] ^= 0xFF
    _hdf5(folder).write_bytes(bytes(data))
    with pytest.raises(HoilError, match=r"corrupt dataset: data/main_data.hdf5 does not match"):
        open_dataset(spec, tmp_path)
    _hdf5(folder).unlink()
    with pytest.raises(HoilError, match=r"main_data\.hdf5 is missing"):
        open_dataset(spec, tmp_path)
    (folder / MANIFEST).write_text("{not json")
    with pytest.raises(HoilError, match="corrupt manifest"):
        open_dataset(spec, tmp_path)
    (folder / MANIFEST).unlink()
    with pytest.raises(HoilError, match="not a hoil dataset"):
        open_dataset(spec, tmp_path)


def test_mismatched_dataset_is_refused(tmp_path: Path, hopper_policy: str) -> None:
    spec = DatasetSpec("Hopper-v5", "demos", 1, 0, hopper_policy)
    folder = make_dataset(spec, tmp_path)
    # Another policy file at the same path: the dataset no longer matches it.
    random_zoo_policy("Hopper-v5", "state", seed=2).save(Path(hopper_policy))
    with pytest.raises(HoilError, match=r"does not match the request: policy"):
        open_dataset(spec, tmp_path)
    make_dataset(spec, tmp_path)  # regenerating fixes it
    manifest = json.loads((folder / MANIFEST).read_text())
    manifest["env_id"] = "Hopper-v4"
    (folder / MANIFEST).write_text(json.dumps(manifest))
    with pytest.raises(HoilError, match=r"does not match the request: env_id"):
        open_dataset(spec, tmp_path)


def test_dataset_spec_rejects_bad_values(hopper_policy: str) -> None:
    with pytest.raises(HoilError, match="at least 1 episode"):
        DatasetSpec("Hopper-v5", "demos", 0)
    with pytest.raises(HoilError, match="kind must be"):
        DatasetSpec("Hopper-v5", "expert")  # type: ignore[arg-type]
    with pytest.raises(HoilError, match="policy must be"):
        make_dataset(DatasetSpec("Hopper-v5", "demos", 1, 0, "best"))
    with pytest.raises(HoilError, match=r"mixture:D needs 0 <= D <= 1"):
        make_dataset(DatasetSpec("Hopper-v5", "evolving", 1, 0, "mixture:1.5"))
    with pytest.raises(HoilError, match="a policy for Hopper-v5, not Walker2d-v5"):
        make_dataset(DatasetSpec("Walker2d-v5", "demos", 1, 0, hopper_policy))


def test_cli_data_make(tmp_path: Path, hopper_policy: str, capsys: pytest.CaptureFixture) -> None:
    args = ["data", "make", "Hopper", "--demos", "2", "--evolving", "1", "--cache", str(tmp_path)]
    assert main([*args, "--expert", hopper_policy, "--pi1", hopper_policy]) == 0
    out = capsys.readouterr().out
    assert "demos, 2 episodes" in out and "evolving, 1 episodes" in out
    assert "Minari id hoil/Hopper-v5/demos-policy-seed0-n2-v0" in out
    assert f"MINARI_DATASETS_PATH={tmp_path / 'minari'} " in out
    assert main([*args, "--expert", "nonsense"]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("hoil: error: policy must be") and "\n" not in err


def test_a_mixture_mixes_the_expert_it_names_and_a_run_mixes_its_own(tmp_path: Path) -> None:
    """``mixture:D`` mixes the strong expert; ``mixture:D:paper`` the paper-strength one,
    which is what a run with ``--expert paper`` asks for (issue 14's deviation)."""
    from hoil.data.datasets import evolving_policy, resolve_policy
    from hoil.splits import load_split

    split = load_split("Hopper")
    strong = resolve_policy(split, "mixture:1")[2]
    paper = resolve_policy(split, "mixture:1:paper")[2]
    assert (
        strong["sha256"] != paper["sha256"] and "paper with probability 1" in paper["description"]
    )
    assert evolving_policy("mixture:0.5", "paper") == "mixture:0.5:paper"
    assert evolving_policy("mixture:0.5", "expert") == "mixture:0.5"
    assert evolving_policy("pi1", "paper") == "pi1"  # pi_1 itself is not a mixture
    with pytest.raises(HoilError, match="mixes an expert, not pi1"):
        resolve_policy(split, "mixture:0.5:pi1")
    spec = DatasetSpec("Hopper-v5", "evolving", 1, 0, "mixture:1:paper", max_episode_steps=5)
    made = make_dataset(spec, tmp_path)
    assert "mixture1paper" in made.name


def test_sampled_actions_make_other_episodes_and_their_own_folder(tmp_path: Path) -> None:
    """``sampled``: the zoo policy's Gaussian, so episodes of one spec differ from the
    deterministic data beyond their start states; the same seed repeats them."""
    from hoil.data.datasets import load_evolving

    plain = load_evolving("Hopper", 2, 0, "pi1", tmp_path, max_episode_steps=30)
    sampled = load_evolving("Hopper", 2, 0, "pi1", tmp_path, max_episode_steps=30, sampled=True)
    again = load_evolving("Hopper", 2, 0, "pi1", tmp_path / "again", max_episode_steps=30,
                          sampled=True)  # fmt: skip
    assert not np.allclose(plain.actions, sampled.actions)
    np.testing.assert_array_equal(sampled.actions, again.actions)  # same machine, same seed
    spec = DatasetSpec("Hopper-v5", "evolving", 2, 0, "pi1", 30, sampled=True)
    assert spec.folder(tmp_path).name == "evolving-pi1-sampled-seed0-n2-max30-v0"
    assert json.loads((spec.folder(tmp_path) / MANIFEST).read_text())["policy"]["sampled"]
