"""The split files: the paper's table, the v4 -> v5 mapping, and strict validation."""

from __future__ import annotations

import copy
import json
import re

import gymnasium as gym
import mujoco
import numpy as np
import pytest

from hoil.errors import SplitError
from hoil.splits import IndexSplit, builtin_split_files, list_splits, load_split
from hoil.splits.model import parse_split_file, read_split_file
from hoil.splits.mujoco_layout import derive_v5_file, feature_names, map_indices
from tests.conftest import REPO, hopper_split_file, seeds_dir

MUJOCO = ("Hopper", "Swimmer", "Reacher", "Walker2d", "Humanoid")

# The four small rows of the supplement's Table 3, copied by hand as a second,
# independent transcription (the Humanoid row is checked against the seed text).
PAPER_SMALL_ROWS = {
    "Walker2d": ([5, 7, 8, 10, 11, 14, 15, 16], [0, 1, 2, 3, 4, 6, 9, 12, 13]),
    "Swimmer": ([0, 3, 6, 7], [1, 2, 4, 5]),
    "Reacher": ([0, 1, 7, 8, 10], [2, 3, 4, 5, 6, 9]),
    "Hopper": ([1, 3, 6, 7, 9, 10], [0, 2, 4, 5, 8]),
}


def _paper_table_from_seed() -> dict[str, tuple[list[int], list[int]]]:
    """Parse Table 3 out of the supplement's text (tab-separated O_E and O_L columns)."""
    directory = seeds_dir()
    if directory is None:
        pytest.skip("shared/seeds not beside this checkout")
    text = (directory / "001_08848297b7b38a98.txt").read_text()
    start = text.index("Table 3: The observation division")
    block = text[start : text.index("Figure 1: The performance of RL", start)]
    rows: dict[str, tuple[list[int], list[int]]] = {}
    humanoid_e, humanoid_l = [], []
    for line in block.splitlines()[1:]:
        cells = line.split("\t")
        if len(cells) < 3:
            continue
        if cells[0] in PAPER_SMALL_ROWS:
            rows[cells[0]] = (json.loads(cells[1]), json.loads(cells[2]))
        else:  # the wrapped Humanoid row: the last two cells are the two columns
            humanoid_e += [int(x) for x in re.findall(r"\d+", cells[-2])]
            humanoid_l += [int(x) for x in re.findall(r"\d+", cells[-1])]
    rows["Humanoid"] = (humanoid_e, humanoid_l)
    return rows


def test_builtin_files_cover_every_env_and_version():
    names = {s.name for s in list_splits()}
    for family in MUJOCO:
        assert {f"{family}-v4", f"{family}-v5"} <= names
    assert {"Qbert-v5", "ChopperCommand-v5", "Kangaroo-v5"} <= names
    assert {f.suite for f in builtin_split_files()} == {"atari", "mujoco-v4", "mujoco-v5"}


@pytest.mark.parametrize("family", list(PAPER_SMALL_ROWS))
def test_v4_splits_equal_hand_copied_table(family):
    split = load_split(f"{family}-v4")
    assert (list(split.expert_indices), list(split.learner_indices)) == PAPER_SMALL_ROWS[family]


def test_v4_splits_equal_the_paper_table_index_for_index():
    table = _paper_table_from_seed()
    assert set(table) == set(MUJOCO)
    for family, (expert, learner) in table.items():
        split = load_split(f"{family}-v4")
        assert list(split.expert_indices) == expert, family
        assert list(split.learner_indices) == learner, family


def test_humanoid_split_is_a_188_188_partition_of_376():
    split = load_split("Humanoid-v4")
    assert len(split.expert_indices) == len(split.learner_indices) == 188
    assert sorted(split.expert_indices + split.learner_indices) == list(range(376))


@pytest.mark.parametrize("family", MUJOCO)
def test_v4_splits_partition_the_observation(family):
    split = load_split(f"{family}-v4")
    assert sorted(split.expert_indices + split.learner_indices) == list(
        range(split.observation_size)
    )


def test_v5_file_is_the_derivation_of_the_v4_file():
    v4 = read_split_file(REPO / "observation_splits" / "mujoco-v4.json")
    v5 = read_split_file(REPO / "observation_splits" / "mujoco-v5.json")
    derived = derive_v5_file(v4)
    assert [s.to_dict() for s in v5.splits] == [s.to_dict() for s in derived.splits]


def test_v5_layout_changes_are_the_documented_ones():
    assert load_split("Reacher-v5").observation_size == 10
    assert load_split("Humanoid-v5").observation_size == 348
    for family in ("Hopper", "Walker2d", "Swimmer"):
        assert load_split(f"{family}-v5").to_dict() | {"name": "", "env_id": "", "source": ""} == (
            load_split(f"{family}-v4").to_dict() | {"name": "", "env_id": "", "source": ""}
        )
    # Reacher loses the constant z of fingertip - target (v4 index 10, expert view).
    assert load_split("Reacher-v5").expert_indices == (0, 1, 7, 8)
    v4, v5 = feature_names("Humanoid-v4"), feature_names("Humanoid-v5")
    dropped = sorted(set(v4) - set(v5))
    assert len(dropped) == 28 and set(v5) <= set(v4)
    assert all("[world]" in n or n.startswith("root actuator force") for n in dropped)


def _set_same_state(env: gym.Env, qpos: np.ndarray, qvel: np.ndarray, ctrl: np.ndarray) -> None:
    base = env.unwrapped
    base.data.ctrl[:] = ctrl
    base.set_state(qpos, qvel)  # runs mj_forward
    # cfrc_ext needs the post-constraint pass (gymnasium runs it after each step).
    mujoco.mj_rnePostConstraint(base.model, base.data)


@pytest.mark.parametrize("family", MUJOCO)
def test_v4_and_v5_views_select_the_same_physical_features(family):
    """One qpos/qvel/ctrl in both versions: every feature the v5 split keeps has the
    same value, and every v4 feature that v5 drops is constant zero."""
    split4, split5 = load_split(f"{family}-v4"), load_split(f"{family}-v5")
    env4, env5 = gym.make(f"{family}-v4"), gym.make(f"{family}-v5")
    env4.reset(seed=0)
    env5.reset(seed=0)
    rng = np.random.default_rng(1)
    model = env4.unwrapped.model
    for _ in range(5):
        qpos = env4.unwrapped.init_qpos + rng.uniform(-0.1, 0.1, model.nq)
        qvel = rng.normal(0.0, 1.0, model.nv)
        ctrl = rng.uniform(-0.4, 0.4, model.nu)
        _set_same_state(env4, qpos, qvel, ctrl)
        _set_same_state(env5, qpos, qvel, ctrl)
        obs4, obs5 = env4.unwrapped._get_obs(), env5.unwrapped._get_obs()
        assert obs4.shape == (split4.observation_size,)
        assert obs5.shape == (split5.observation_size,)
        assert np.abs(obs4).sum() > 0
        names4, names5 = feature_names(f"{family}-v4"), feature_names(f"{family}-v5")
        for view4, view5 in (
            (split4.expert_indices, split5.expert_indices),
            (split4.learner_indices, split5.learner_indices),
        ):
            kept = [i for i in view4 if names4[i] in names5]
            np.testing.assert_allclose(obs5[list(view5)], obs4[kept], rtol=1e-12, atol=1e-12)
            dropped = [i for i in view4 if names4[i] not in names5]
            np.testing.assert_array_equal(obs4[dropped], 0.0)
    env4.close()
    env5.close()


def test_map_indices_by_name():
    assert map_indices((0, 2, 3), ("a", "b", "c", "d"), ("d", "a", "x")) == (0, 1)


# ---------------------------------------------------------------- name resolution


def test_bare_family_resolves_to_the_highest_version():
    assert load_split("Hopper").name == "Hopper-v5"
    assert load_split("hopper-V4").name == "Hopper-v4"
    assert load_split("Qbert").env_id == "ALE/Qbert-v5"


def test_a_user_file_works_by_path(write_json):
    content = load_split("Hopper-v5").to_dict()
    content["name"] = "MyHopper-v5"
    content["expert_indices"], content["learner_indices"] = [0, 1], [2, 3, 4]
    path = write_json(_file_with([content]))
    split = load_split(str(path))
    assert split.name == "MyHopper-v5" and split.expert_indices == (0, 1)


def test_a_file_with_several_splits_needs_a_name(write_json):
    a = load_split("Hopper-v5").to_dict()
    b = load_split("Swimmer-v5").to_dict()
    path = write_json(_file_with([a, b]))
    with pytest.raises(SplitError, match="pick one"):
        load_split(str(path))
    assert load_split(f"{path}#Swimmer-v5").name == "Swimmer-v5"
    with pytest.raises(SplitError, match="no split named"):
        load_split(f"{path}#Walker2d-v5")


def test_unknown_name_is_a_clear_error():
    with pytest.raises(SplitError, match="unknown split 'Hoper'"):
        load_split("Hoper")


# -------------------------------------------------------------------- validation


def _file_with(splits: list[dict]) -> dict:
    return {
        "format": "hoil-observation-splits",
        "format_version": 1,
        "suite": "test",
        "splits": splits,
    }


def _valid() -> dict:
    return hopper_split_file()


def _broken(edit) -> dict:
    data = copy.deepcopy(_valid())
    edit(data["splits"][0])
    return data


def test_valid_file_parses():
    split = parse_split_file(_valid(), "x.json").splits[0]
    assert isinstance(split, IndexSplit) and split.learner_shape == (5,)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (
            lambda s: s.pop("expert_indices"),
            r"splits\[0\]: missing required field 'expert_indices'",
        ),
        (
            lambda s: s.__setitem__("expert_indices", [1, 3.0]),
            r"expert_indices\[1\]: expected an integer",
        ),
        (
            lambda s: s.__setitem__("expert_indices", [1, "3"]),
            r"expert_indices\[1\]: expected an integer",
        ),
        (
            lambda s: s.__setitem__("expert_indices", [1, True]),
            r"expert_indices\[1\]: expected an integer",
        ),
        (
            lambda s: s.__setitem__("expert_indices", [1, 3, 1]),
            r"expert_indices\[2\]: duplicate index 1",
        ),
        (
            lambda s: s.__setitem__("expert_indices", [1, 11]),
            r"expert_indices\[1\]: index 11 out of range",
        ),
        (
            lambda s: s.__setitem__("learner_indices", [-1]),
            r"learner_indices\[0\]: index -1 out of range",
        ),
        (
            lambda s: s.__setitem__("learner_indices", [0, 1]),
            r"learner_indices: index 1 is in both views",
        ),
        (
            lambda s: s.__setitem__("expert_indices", []),
            r"expert_indices: expected a non-empty list",
        ),
        (
            lambda s: s.__setitem__("observation_size", "11"),
            r"observation_size: expected an integer",
        ),
        (lambda s: s.__setitem__("kind", "pixels"), r"kind: expected 'indices' or 'atari'"),
        (lambda s: s.__setitem__("name", "Hopper"), r"name: name 'Hopper' must look like"),
        (lambda s: s.__setitem__("expert_idx", [1]), r"unknown field 'expert_idx'"),
        (
            lambda s: s.__setitem__("env_id", "Hopper-v4"),
            r"env_id: split 'Hopper-v5' is for "
            r"version v5, but env_id 'Hopper-v4' is v4",
        ),
        (lambda s: s.__setitem__("feature_names", ["a"]), r"feature_names: expected a list of 11"),
    ],
)
def test_invalid_split_fields_are_named_in_one_line(edit, message):
    with pytest.raises(SplitError, match=message) as info:
        parse_split_file(_broken(edit), "my.json")
    assert str(info.value).startswith("my.json: ") and "\n" not in str(info.value)


def test_wrong_format_version_and_root_fields():
    data = _valid() | {"format_version": 2}
    with pytest.raises(SplitError, match="format_version: unsupported version 2"):
        parse_split_file(data, "f.json")
    with pytest.raises(SplitError, match="format: expected 'hoil-observation-splits'"):
        parse_split_file(_valid() | {"format": "other"}, "f.json")
    with pytest.raises(SplitError, match="splits: expected a non-empty list"):
        parse_split_file(_valid() | {"splits": []}, "f.json")
    with pytest.raises(SplitError, match="duplicate split name"):
        parse_split_file(_file_with(_valid()["splits"] * 2), "f.json")


def test_malformed_json_names_file_and_position(write_json):
    path = write_json('{"format": "hoil-observation-splits",\n  "splits": [1, }')
    with pytest.raises(SplitError, match=r"split.json: malformed JSON at line 2 column"):
        read_split_file(path)
    path = write_json('{"observation_size": NaN}')
    with pytest.raises(SplitError, match="malformed JSON"):
        read_split_file(path)


def test_missing_file_is_a_clear_error(tmp_path):
    with pytest.raises(SplitError, match="no such split file"):
        read_split_file(tmp_path / "absent.json")


def test_atari_split_validation():
    good = load_split("Qbert").to_dict()
    parse_split_file(_file_with([good]), "a.json")
    bad = copy.deepcopy(good)
    bad["ale"]["frameskip"] = 4
    with pytest.raises(SplitError, match=r"ale.frameskip: must be 1"):
        parse_split_file(_file_with([bad]), "a.json")
    bad = copy.deepcopy(good)
    bad["expert_view"]["shape"] = [4, 84, 85]
    with pytest.raises(SplitError, match=r"expert_view.shape: expected \[4, 84, 84\]"):
        parse_split_file(_file_with([bad]), "a.json")
    bad = copy.deepcopy(good)
    bad["ale"]["repeat_action_probability"] = 1.5
    with pytest.raises(SplitError, match="repeat_action_probability"):
        parse_split_file(_file_with([bad]), "a.json")


def _atari_broken(edit) -> dict:
    data = _file_with([copy.deepcopy(load_split("Qbert").to_dict())])
    edit(data["splits"][0])
    return data


@pytest.mark.parametrize(
    ("data", "message"),
    [
        (_valid() | {"description": ["a"]}, r"description: expected a string"),
        (_valid() | {"source": None}, r"source: expected a string"),
        (_broken(lambda s: s.__setitem__("env_id", "   ")), r"env_id: expected a non-empty"),
        (_broken(lambda s: s.__setitem__("name", "Hopper-v5\n")), r"name: name .* must look like"),
        (
            _file_with(_valid()["splits"] + [_valid()["splits"][0] | {"name": "hopper-v5"}]),
            r"duplicate split name 'hopper-v5'",
        ),
        (
            _atari_broken(lambda s: s["learner_view"].__setitem__("typo", 1)),
            r"unknown field 'typo'",
        ),
        (
            _atari_broken(lambda s: s["learner_view"].__setitem__("dtype", "float32")),
            r"learner_view.dtype: expected 'uint8'",
        ),
        (
            _atari_broken(lambda s: s["expert_view"].__setitem__("dtype", "float32")),
            r"expert_view.dtype: expected 'uint8'",
        ),
        (
            _atari_broken(lambda s: s["expert_view"].__setitem__("shape", [4.0, 84, 84])),
            r"expert_view.shape: expected \[4, 84, 84\]",
        ),
        (
            _atari_broken(lambda s: s["ale"].__setitem__("frameskip", True)),
            r"ale.frameskip: expected an integer",
        ),
    ],
    ids=[
        "description",
        "source",
        "blank-env-id",
        "name-newline",
        "case-duplicate",
        "ram-typo",
        "ram-dtype",
        "frames-dtype",
        "float-shape",
        "bool-frameskip",
    ],
)
def test_more_invalid_inputs_are_refused(data, message):
    with pytest.raises(SplitError, match=message):
        parse_split_file(data, "f.json")


def test_duplicate_json_keys_and_deep_nesting_are_malformed(write_json):
    path = write_json('{"format": "a", "format": "b"}')
    with pytest.raises(SplitError, match="duplicate key 'format'"):
        read_split_file(path)
    path = write_json("[" * 100_000 + "]" * 100_000)
    with pytest.raises(SplitError, match="malformed JSON"):
        read_split_file(path)


def test_names_and_paths_do_not_shadow_each_other(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "Hopper").write_text("not a split file")
    assert load_split("Hopper").name == "Hopper-v5"  # a bare word is a name
    target = tmp_path / "mine.json"
    target.write_text(json.dumps(_valid()))
    assert load_split(target).name == "Hopper-v5"  # a Path works too
    with pytest.raises(SplitError, match="unknown split"):
        load_split("x" * 300)
    with pytest.raises(SplitError, match="cannot read split file"):
        load_split("x" * 300 + ".json")
