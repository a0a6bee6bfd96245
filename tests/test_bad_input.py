"""Bad input through the ``hoil`` command: one line on stderr, a non-zero exit, nothing written.

Nothing here trains: every input is one that must be refused before a run starts
(``Run.train`` is replaced by a function that fails the test if it is reached).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from hoil.cli import main
from hoil.data.datasets import DatasetSpec, make_dataset
from hoil.data.store import MANIFEST, sha256
from hoil.testing import random_zoo_policy


def _run(argv: list[str], capsys: pytest.CaptureFixture) -> tuple[int, str]:
    """``hoil argv`` in-process: (exit status, stderr); argparse's exits count too."""
    try:
        code = main(argv)
    except SystemExit as exit_:
        code = exit_.code if isinstance(exit_.code, int) else 1
    return code, capsys.readouterr().err


def _assert_refused(code: int, err: str, match: str = "") -> None:
    lines = err.strip().splitlines()
    assert code != 0, err
    assert len(lines) == 1 and lines[0].startswith("hoil: error: "), err
    assert match in lines[0], lines[0]


@pytest.fixture(autouse=True)
def _no_training(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A private cache, and a run that would start training fails the test at once."""
    from hoil.experiments.run import Run

    def refuse(self, *args, **kwargs):
        raise AssertionError(f"training started in {self.out}: the input was not refused")

    monkeypatch.setattr(Run, "train", refuse)
    monkeypatch.setenv("HOIL_CACHE", str(tmp_path / "cache"))


def _nothing_written(tmp_path: Path) -> None:
    assert not (tmp_path / "run").exists()
    assert not (tmp_path / "cache").exists() or not any((tmp_path / "cache").rglob("*.json"))


# ---------------------------------------------------------------- method options

BAD_OPTIONS = [
    ("iwre", ["update_every=abc"], "update_every: expected an integer, got 'abc'"),
    ("iwre", ["update_every=0"], "update_every must be an integer >= 1, got 0"),
    ("iwre", ["update_every=-1"], "update_every must be an integer >= 1, got -1"),
    ("iwre", ["update_every=1.5"], "update_every: expected an integer, got 1.5"),
    ("iwre", ["update_every=1", "update_every.x=2"], "update_every was given a value"),
    ("iwre", ["update_every.x=2"], "update_every takes a value, not sub-options"),
    ("iwre", ["update_every=1", "update_every=2"], "update_every given twice"),
    ("gail", ["discriminator.learning_rate=-1"], "learning_rate must be a finite number > 0"),
    ("gail", ["discriminator.learning_rate=NaN"], "learning_rate must be a finite number > 0"),
    ("gail", ["discriminator=5"], "discriminator is a group of options"),
    ("gail", ["discriminator.hidden=[64,0]"], "hidden must be a list of layer widths"),
    ("gail", ["discriminator.batch_size=true"], "batch_size: expected an integer, got True"),
    ("iw", ["weighting.pretrain_steps=0"], "pretrain_steps must be an integer >= 1"),
    ("iw", ["weighting.clip=0"], "clip must be a number > 0"),
    ("iwre", ["coverage=1.5"], "coverage must be a number in (0, 1]"),
    ("iwre", ["coverage_penalty=-1"], "coverage_penalty must be a finite number >= 0"),
    ("iwre", ["warm_start=yes"], "warm_start: expected true or false, got 'yes'"),
    ("iwre", ["strategy=domain-confident"], "strategy must be one of"),
    ("iwre", ["strategy=best"], "strategy must be one of"),
    ("tpil", ["strategy=rejection-guided"], "strategy must be one of"),
    ("gama", ["map_hidden=64"], "map_hidden: expected a list like [100, 100]"),
    ("bc", ["steps=0"], "steps must be an integer >= 1"),
    ("lbc", ["aggregate=-5"], "aggregate must be an integer >= 1"),
]


@pytest.mark.parametrize(("method", "options", "match"), BAD_OPTIONS)
def test_bad_method_option_is_refused_before_anything_runs(
    method: str, options: list[str], match: str, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    argv = ["train", "--method", method, "--out", str(tmp_path / "run")]
    code, err = _run([*argv, *(arg for o in options for arg in ("--option", o))], capsys)
    _assert_refused(code, err, match)
    _nothing_written(tmp_path)


def test_validate_method_options_checks_without_building_the_method(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from hoil.algorithms.adversarial import Adversarial
    from hoil.algorithms.registry import validate_method_options
    from hoil.errors import HoilError

    def built(*args, **kwargs):
        raise AssertionError("validating built the method")

    monkeypatch.setattr(Adversarial, "__init__", built)
    validate_method_options("iwre", {"update_every": 1, "weighting": {"pretrain_steps": 5}})
    validate_method_options("ppo-l", {})
    with pytest.raises(HoilError, match=r"^iwre\.weighting: pretrain_steps must be an integer"):
        validate_method_options("iwre", {"weighting": {"pretrain_steps": 0}})
    with pytest.raises(HoilError, match="takes no options"):
        validate_method_options("ppo-l", {"update_every": 1})


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"iwre": {"update_every": 0}}, "method_options: iwre: update_every must be"),
        ({"iwrr": {"update_every": 1}}, "method_options: unknown method 'iwrr'"),  # a typo
        ({"gail": {"update_every": "abc"}}, "gail.update_every: expected an integer"),
    ],
)
def test_sweep_method_options_are_checked(
    options: dict, match: str, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    grid = tmp_path / "grid.json"
    grid.write_text(json.dumps({"methods": ["iwre"], "method_options": options}))
    argv = ["sweep", "--dry-run", "--config", str(grid), "--out", str(tmp_path / "run")]
    code, err = _run(argv, capsys)
    _assert_refused(code, err, match)
    _nothing_written(tmp_path)


# --------------------------------------------------------------------- datasets


@pytest.fixture(scope="module")
def made(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    """(cache, policy file): one 1-episode, 5-step Hopper demonstration set, made once."""
    root = tmp_path_factory.mktemp("made")
    policy = root / "policy.npz"
    random_zoo_policy("Hopper-v5", "state", seed=1).save(policy)
    make_dataset(DatasetSpec("Hopper-v5", "demos", 1, 0, str(policy), 5), root / "cache")
    return root / "cache", str(policy)


def _data_make(cache: Path, policy: str) -> list[str]:
    return ["data", "make", "Hopper", "--demos", "1", "--evolving", "0", "--expert", policy,
            "--max-episode-steps", "5", "--cache", str(cache)]  # fmt: skip


def _zero_observations(folder: Path) -> None:
    with h5py.File(folder / "data" / "main_data.hdf5", "r+") as f:
        obs = f["episode_0"]["observations"]
        obs[...] = np.zeros_like(obs[...])


def _edit(key: str, value):
    def edit(manifest: dict, folder: Path) -> None:
        manifest[key] = value

    return edit


def _files_emptied_and_data_zeroed(manifest: dict, folder: Path) -> None:
    manifest["files"] = {}
    _zero_observations(folder)


def _metadata_checksum_dropped(manifest: dict, folder: Path) -> None:
    del manifest["files"]["data/metadata.json"]


def _extra_file_listed(manifest: dict, folder: Path) -> None:
    (folder / "notes.txt").write_text("x")
    manifest["files"]["notes.txt"] = sha256(folder / "notes.txt")


def _extra_file_present(manifest: dict, folder: Path) -> None:
    (folder / "data" / "extra.hdf5").write_bytes(b"x")


@pytest.mark.parametrize(
    ("corrupt", "match"),
    [
        (_edit("files", []), "corrupt manifest: 'files' must map each data file"),
        (_edit("files", None), "corrupt manifest: 'files' must map each data file"),
        (_files_emptied_and_data_zeroed, "corrupt manifest: no checksum of data/main_data.hdf5"),
        (_metadata_checksum_dropped, "corrupt manifest: no checksum of data/metadata.json"),
        (_extra_file_listed, "corrupt manifest: lists 'notes.txt'"),
        (_extra_file_present, "corrupt dataset: data/extra.hdf5 is not in the manifest"),
        (_edit("returns", []), "corrupt manifest: returns [] are not the data's"),
        (_edit("returns", ["x"]), "corrupt manifest: returns must be a list of numbers"),
        (_edit("returns", [1e9]), "corrupt manifest: returns [1000000000.0] are not the data's"),
        (_edit("steps", "x"), 'corrupt manifest: steps "x" is not'),
        (_edit("policy", "expert"), "dataset does not match the request: policy"),
    ],
    ids=[
        "files-list",
        "files-null",
        "files-empty-data-zeroed",
        "checksum-missing",
        "extra-listed",
        "extra-present",
        "returns-empty",
        "returns-text",
        "returns-wrong",
        "steps-text",
        "policy-text",
    ],
)
def test_corrupt_dataset_manifest_is_one_line(
    corrupt, match: str, made: tuple[Path, str], tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    cache = tmp_path / "data-cache"
    shutil.copytree(made[0], cache)
    folder = DatasetSpec("Hopper-v5", "demos", 1, 0, made[1], 5).folder(cache)
    manifest = json.loads((folder / MANIFEST).read_text())
    corrupt(manifest, folder)
    (folder / MANIFEST).write_text(json.dumps(manifest))
    before = sorted(p.name for p in folder.rglob("*"))
    code, err = _run(_data_make(cache, made[1]), capsys)
    _assert_refused(code, err, match)
    assert err.rstrip().endswith("delete the folder (or pass --force) to regenerate it")
    assert sorted(p.name for p in folder.rglob("*")) == before  # nothing written


def test_data_make_checks_every_policy_before_writing(
    made: tuple[Path, str], tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    cache = tmp_path / "c"
    argv = ["data", "make", "Hopper", "--demos", "1", "--evolving", "1", "--expert", made[1],
            "--pi1", "mixture:2", "--max-episode-steps", "5", "--cache", str(cache)]  # fmt: skip
    code, err = _run(argv, capsys)
    _assert_refused(code, err, "mixture:D needs 0 <= D <= 1")
    assert not cache.exists()  # not even the demonstrations


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["--demos", "0", "--evolving", "0"], "nothing to make"),
        (["--expert", ""], "argument --expert: expected a name or a path"),
        (["--seed", str(2**70)], "argument --seed: expected at most 4,294,967,295"),
    ],
)
def test_data_make_bad_flags(
    argv: list[str], match: str, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    cache = tmp_path / "c"
    flags = ["--demos", "1", "--evolving", "0", "--max-episode-steps", "3", "--cache", str(cache)]
    code, err = _run(["data", "make", "Hopper", *flags, *argv], capsys)
    _assert_refused(code, err, match)
    assert not cache.exists()


def test_mixture_with_a_decimal_point_makes_a_dataset(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    """``--pi1 mixture:0.5`` (the paper's pi_1) was a traceback: Minari refused the
    dataset id ``...mixture0.5...`` (no '.' allowed)."""
    argv = ["data", "make", "Hopper", "--demos", "0", "--evolving", "1", "--pi1", "mixture:0.5",
            "--max-episode-steps", "3", "--cache", str(tmp_path / "c")]  # fmt: skip
    assert main(argv) == 0
    assert "evolving, 1 episodes, 3 steps" in capsys.readouterr().out


# ----------------------------------------------------------------------- report


def _run_folder(root: Path, config: object = None, metrics: str | None = None) -> Path:
    folder = root / "Hopper-v5" / "iwre" / "b0.25" / "demos20" / "seed0"
    folder.mkdir(parents=True)
    if config is None:
        config = {"config": {"env": "Hopper-v5", "method": "iwre", "budget_ratio": 0.25,
                             "demos": 20, "seed": 0, "steps": 1024}}  # fmt: skip
    (folder / "config.json").write_text(json.dumps(config))
    if metrics is None:
        metrics = "step,eval/return_mean,eval/normalised\n512,1.0,0.1\n1024,2.0,0.2\n"
    (folder / "metrics.csv").write_text(metrics)
    return folder


def _config(**changes) -> dict:
    config = {"env": "Hopper-v5", "method": "iwre", "budget_ratio": 0.25, "demos": 20,
              "seed": 0, "steps": 1024}  # fmt: skip
    return {"config": {**config, **changes}}


@pytest.mark.parametrize(
    ("config", "metrics", "match"),
    [
        (
            None,
            "step,eval/return_mean\n512,1.0\n1024,abc\n",
            "metrics.csv: line 3, column eval/return_mean: 'abc' is not a number",
        ),
        (None, "step,eval/return_mean\n1024,1.0,7\n", "metrics.csv: line 2 has 3 cells"),
        (None, "step,eval/normalised\n1024,0.5\n", "metrics.csv: no eval/return_mean column"),
        (None, "eval/return_mean\n1.0\n", "metrics.csv: no step column"),
        (
            None,
            "step,eval/return_mean,hon/accuracy_H\n1024,1.0,0.5\n",
            "metrics.csv: H/O/N columns, but not all",
        ),
        ({"config": [1]}, None, "config.json: not a run config (no 'config' object)"),
        ([1], None, "config.json: not a run config (no 'config' object)"),
        ({"config": {}}, None, "config.json: config.env should be a split name"),
        (_config(budget_ratio="abc"), None, "config.budget_ratio should be a number"),
        (_config(seed="0"), None, "config.seed should be an integer"),
        (_config(schedule={"steps": "x"}), None, "config.schedule.steps should be a number"),
    ],
    ids=[
        "cell-text",
        "ragged-row",
        "no-return",
        "no-step",
        "partial-hon",
        "config-list-value",
        "config-list",
        "config-empty",
        "budget-text",
        "seed-text",
        "nested-steps-text",
    ],
)
def test_report_on_a_malformed_run_folder_names_the_file(
    config, metrics, match: str, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    sweep = tmp_path / "sweep"
    _run_folder(sweep, config, metrics)
    code, err = _run(["report", str(sweep), "--reps", "10"], capsys)
    _assert_refused(code, err, match)
    assert str(sweep) in err and "fix or remove that run folder" in err
    assert not list(sweep.glob("*.md")) and not list(sweep.glob("*.png"))


def test_report_reps_has_a_ceiling(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    sweep = tmp_path / "sweep"
    _run_folder(sweep)
    code, err = _run(["report", str(sweep), "--reps", "1000001"], capsys)
    _assert_refused(code, err, "argument --reps: expected at most 1,000,000")
    assert not list(sweep.glob("*.md"))


# ------------------------------------------------------------------ other flags


def test_train_empty_policy_names_are_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    for flag in ("--expert", "--pi1"):  # were silently the default policy
        code, err = _run(["train", flag, "", "--out", str(tmp_path / "run")], capsys)
        _assert_refused(code, err, f"argument {flag}: expected a name or a path")
    code, err = _run(["train", "--seed", str(2**32), "--out", str(tmp_path / "run")], capsys)
    _assert_refused(code, err, "argument --seed: expected at most")
    _nothing_written(tmp_path)


def test_threads_beyond_the_cores_are_refused(tmp_path: Path) -> None:
    """``--threads 100000`` crashed the interpreter (no message); a subprocess, so that
    such a crash cannot take the test session with it."""
    tiny = ["--steps", "1", "--demos", "1", "--evolving", "1", "--segment-steps", "1",
            "--eval-episodes", "1", "--n-envs", "1"]  # fmt: skip
    out = tmp_path / "run"
    for argv in (
        ["train", "--threads", "100000", "--out", str(out), *tiny],
        ["zoo", "train", "Hopper", "--threads", "100000", "--steps", "1", "--out", str(out)],
    ):
        done = subprocess.run(
            [sys.executable, "-m", "hoil.cli", *argv],
            capture_output=True,
            text=True,
            timeout=120,
            env={**os.environ, "HOIL_CACHE": str(tmp_path / "cache")},
        )
        _assert_refused(done.returncode, done.stderr, "argument --threads: expected at most")
        assert not out.exists()


@pytest.mark.parametrize(
    ("config", "evaluations", "match"),
    [
        ("[1]", "[]", "a zoo run config is a JSON object"),
        ("{}", "[]", "split: expected str"),
        ('{"split": "Hopper-v5", "recipe": {}, "seed": 0}', "[1]", "evaluation rows"),
        ('{"split": "Hopper-v5", "recipe": {}, "seed": 0}', '[{"step": "x"}]', "evaluation rows"),
        ("{", "[]", "unreadable zoo run config"),
    ],
)
def test_zoo_export_of_a_malformed_run_folder_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture, config: str, evaluations: str, match: str
) -> None:
    run = tmp_path / "zoo-run"
    run.mkdir()
    (run / "config.json").write_text(config)
    (run / "evaluations.json").write_text(evaluations)
    into = tmp_path / "zoo"
    code, err = _run(["zoo", "export", "Hopper", "--run", str(run), "--into", str(into)], capsys)
    _assert_refused(code, err, match)
    assert not into.exists()


def test_a_refused_train_command_leaves_the_thread_count_alone(capsys: pytest.CaptureFixture):
    """The thread count is set only after every check: a refused command changes nothing
    of the process either (a later in-process run would otherwise differ)."""
    import torch

    before = torch.get_num_threads()
    code, err = _run(["train", "--threads", str(before + 1), "--option", "update_every=0"], capsys)
    _assert_refused(code, err, "update_every")
    assert torch.get_num_threads() == before


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"reward": {"form": "survival"}}, "form must be one of absorbing-logit, paper"),
        ({"reward": {"clip": 0}}, "clip must be a finite number > 0"),
        ({"reward": {"termination_memory": 1.0}}, "termination_memory must be a number in"),
        ({"reward": "paper"}, "reward is a group of options"),
        ({"d2_warm_start_steps": -1}, "d2_warm_start_steps must be an integer >= 0"),
        ({"discriminator": {"steps_per_update": 0}}, "steps_per_update must be an integer >= 1"),
        ({"discriminator": {"gradient_penalty": -1}}, "gradient_penalty must be a finite number"),
        ({"discriminator": {"learning_rate_decay": 1.5}}, "learning_rate_decay must be a number"),
        ({"weighting": {"held_out": 0}}, "held_out must be a number in"),
        ({"weighting": {"patience": 0}}, "patience must be an integer >= 1"),
    ],
)
def test_the_calibration_and_reward_options_are_checked(options: dict, match: str) -> None:
    from hoil.algorithms.registry import validate_method_options
    from hoil.errors import HoilError

    with pytest.raises(HoilError, match=match) as err:
        validate_method_options("iwre", options)
    assert "\n" not in str(err.value)


def test_the_paper_protocol_without_its_pi1_names_the_command_that_makes_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from hoil.data.datasets import load_zoo_policy
    from hoil.errors import HoilError
    from hoil.splits import load_split
    from hoil.zoo.shipped import zoo_dir

    zoo = tmp_path / "zoo" / "Hopper-v5"
    zoo.mkdir(parents=True)
    for name in ("card.json", "expert.npz", "pi1.npz", "paper.npz"):
        (zoo / name).write_bytes((zoo_dir() / "Hopper-v5" / name).read_bytes())
    monkeypatch.setenv("HOIL_ZOO", str(tmp_path / "zoo"))
    with pytest.raises(HoilError, match="no paper-pi1 policy for Hopper-v5") as err:
        load_zoo_policy(load_split("Hopper"), "paper-pi1")
    assert "hoil zoo export-paper-pi1 Hopper" in str(err.value) and "\n" not in str(err.value)
