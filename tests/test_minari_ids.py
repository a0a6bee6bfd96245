"""hoil's datasets the Minari way: ids Minari parses, listed and loaded by Minari itself
from hoil's folder, one id per env and data set, and the zoo card's reference scores."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import minari
import numpy as np
import pytest
from minari.dataset.minari_dataset import parse_dataset_id
from minari.namespace import list_local_namespaces

from hoil.data.datasets import DatasetSpec, make_dataset, open_dataset
from hoil.data.store import MANIFEST, dataset_folder
from hoil.errors import HoilError
from hoil.paths import datasets_dir
from hoil.testing import random_zoo_policy
from hoil.zoo.shipped import reference_returns


def _policy(tmp_path: Path, split: str) -> str:
    path = tmp_path / split / "policy.npz"  # one name: the ids differ by the env alone
    path.parent.mkdir()
    random_zoo_policy(split, "state", seed=1).save(path)
    return str(path)


@pytest.fixture(scope="module")
def made(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, DatasetSpec]]:
    """(cache, {id: spec}): short Hopper demos and evolving data, and Walker2d demos of
    the same shape, made once."""
    root = tmp_path_factory.mktemp("minari")
    hopper, walker = _policy(root, "Hopper-v5"), _policy(root, "Walker2d-v5")
    specs = [
        DatasetSpec("Hopper-v5", "demos", 2, 0, hopper, max_episode_steps=5),
        DatasetSpec("Hopper-v5", "evolving", 3, 0, hopper, max_episode_steps=5),
        DatasetSpec("Walker2d-v5", "demos", 2, 0, walker, max_episode_steps=5),
    ]
    for spec in specs:
        make_dataset(spec, root / "cache")
    return root / "cache", {spec.minari_id(): spec for spec in specs}


@pytest.fixture
def minari_root(made: tuple[Path, dict], monkeypatch: pytest.MonkeyPatch) -> Path:
    """``MINARI_DATASETS_PATH`` at hoil's dataset folder, as the README tells a user."""
    root = datasets_dir(made[0])
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(root))
    return root


def test_minari_lists_hoil_datasets_without_a_warning(made, minari_root: Path) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # Minari warns (and skips) a misplaced dataset
        listed = minari.list_local_datasets()
        latest = minari.list_local_datasets(latest_version=True, compatible_minari_version=True)
    assert set(listed) == set(made[1]) == set(latest)
    hopper, walker = (i for i in made[1] if "demos" in i)
    assert hopper.replace("Hopper", "Walker2d") == walker  # two envs: two ids
    assert {"hoil", "hoil/Hopper-v5", "hoil/Walker2d-v5"} <= set(list_local_namespaces())


def test_minari_loads_each_dataset_by_its_id(made, minari_root: Path) -> None:
    for dataset_id, spec in made[1].items():
        dataset = minari.load_dataset(dataset_id)
        assert dataset.spec.dataset_id == dataset_id
        assert dataset.total_episodes == spec.n_episodes
        assert len(list(dataset.iterate_episodes())) == spec.n_episodes
        manifest = json.loads((spec.folder(made[0]) / MANIFEST).read_text())
        assert manifest["minari_id"] == dataset_id


def test_minari_command_lists_them_in_a_process_without_hoil(made, minari_root: Path) -> None:
    """``minari list local`` as a user runs it: Minari alone, hoil never imported."""
    listing = subprocess.run(
        [sys.executable, "-m", "minari.cli", "list", "local"],
        capture_output=True,
        text=True,
        check=True,
        env={**os.environ, "MINARI_DATASETS_PATH": str(minari_root), "COLUMNS": "300"},
    )
    assert "Misconfigured" not in listing.stderr and "Error" not in listing.stderr
    for dataset_id in made[1]:
        assert dataset_id.rpartition("/")[2] in listing.stdout


def test_normalized_score_is_0_at_random_and_1_at_the_expert(made, minari_root: Path) -> None:
    for dataset_id, spec in made[1].items():
        refs = reference_returns(spec.split)
        returns = np.array([refs["random"], refs["expert"]])
        scores = minari.get_normalized_score(minari.load_dataset(dataset_id), returns)
        np.testing.assert_allclose(scores, [0.0, 1.0], atol=1e-9)


def test_the_paper_experts_data_is_scored_against_the_paper_expert() -> None:
    paper = reference_returns("Hopper-v5", "paper")
    for policy in ("paper", "paper-pi1", "mixture:0.5:paper"):
        kind = "demos" if policy == "paper" else "evolving"
        spec = DatasetSpec("Hopper-v5", kind, policy=policy)  # type: ignore[arg-type]
        assert spec.references() == (paper["random"], paper["expert"])
    strong = reference_returns("Hopper-v5", "expert")
    assert DatasetSpec("Hopper-v5", "evolving", policy="mixture:0.5").references() == (
        strong["random"],
        strong["expert"],
    )
    assert paper["expert"] != strong["expert"]


def test_every_field_of_a_data_set_and_its_env_give_another_id() -> None:
    base = {"split": "Hopper-v5", "kind": "demos", "n_episodes": 20, "seed": 0}
    variants = [
        {},
        {"split": "Walker2d-v5"},
        {"split": "Hopper.full-v5"},
        {"kind": "evolving"},
        {"n_episodes": 21},
        {"seed": 1},
        {"policy": "paper"},
        {"policy": "mixture:0.5"},
        {"policy": "mixture:0.5:paper"},
        {"max_episode_steps": 50},
        {"sampled": True},
    ]
    ids = [DatasetSpec(**{**base, **change}).minari_id() for change in variants]  # type: ignore[arg-type]
    assert ids[0] == "hoil/Hopper-v5/demos-expert-seed0-n20-v0"
    assert ids[2] == "hoil/Hopper-full-v5/demos-expert-seed0-n20-v0"
    assert len(set(ids)) == len(ids)
    for dataset_id in ids:
        namespace, _, version = parse_dataset_id(dataset_id)
        assert namespace is not None and namespace.startswith("hoil/") and version == 0


def test_an_id_minari_would_refuse_is_a_one_line_error(tmp_path: Path) -> None:
    for bad in ("hoil/Hopper-v5/demos", "hoil/Hopper.full-v5/demos-v0"):
        with pytest.raises(HoilError, match="is not a Minari dataset id"):
            dataset_folder(tmp_path, bad)
    assert dataset_folder(tmp_path, "hoil/a/b-v0") == tmp_path / "hoil" / "a" / "b-v0"


def test_a_dataset_whose_manifest_lacks_its_id_is_refused(made, tmp_path: Path) -> None:
    """A folder of the layout before Minari ids, put in place by hand: refused, not read."""
    cache = tmp_path / "cache"
    shutil.copytree(made[0], cache)
    spec = next(iter(made[1].values()))
    path = spec.folder(cache) / MANIFEST
    manifest = json.loads(path.read_text())
    del manifest["minari_id"]
    path.write_text(json.dumps(manifest))
    with pytest.raises(HoilError, match="does not match the request: minari_id is null"):
        open_dataset(spec, cache)
