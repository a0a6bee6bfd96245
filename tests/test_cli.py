"""The hoil command: splits list/show/export/validate, the demo, and one-line errors."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from hoil.cli import main
from hoil.splits import load_split
from tests.conftest import hopper_split_file as _split_file


def _run(capsys, *argv: str) -> tuple[int, str, str]:
    try:
        code = main(list(argv))
    except SystemExit as exit_:  # argparse exits on usage errors
        code = exit_.code
    out, err = capsys.readouterr()
    return code, out, err


def _assert_one_line_error(code: int, err: str, *fragments: str) -> None:
    assert code != 0
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("hoil: error: ")
    for fragment in fragments:
        assert fragment in lines[0]


def test_splits_list_shows_every_builtin(capsys):
    code, out, _ = _run(capsys, "splits", "list")
    assert code == 0
    for name in ("Hopper-v4", "Humanoid-v5", "Qbert-v5", "Kangaroo-v5"):
        assert name in out
    row = next(line for line in out.splitlines() if line.startswith("Humanoid-v4 "))
    assert row.split() == ["Humanoid-v4", "indices", "Humanoid-v4", "188", "188", "mujoco-v4.json"]


def test_splits_show_gives_sizes_indices_and_meanings(capsys):
    code, out, _ = _run(capsys, "splits", "show", "Hopper")
    assert code == 0
    assert "Hopper-v5" in out and "O_E indices: [1, 3, 6, 7, 9, 10]" in out
    assert "      0  learner  rootz position" in out
    assert "     10  expert   foot_joint velocity" in out
    code, out, _ = _run(capsys, "splits", "show", "Qbert")
    assert code == 0 and "shape [4, 84, 84] uint8" in out and "128-byte RAM" in out


def test_export_round_trips_through_a_file(capsys, tmp_path):
    target = tmp_path / "walker.json"
    code, _, _ = _run(capsys, "splits", "export", "Walker2d-v4", "-o", str(target))
    assert code == 0
    assert load_split(str(target)).to_dict() == load_split("Walker2d-v4").to_dict() | {
        "source": load_split(str(target)).source
    }
    code, out, _ = _run(capsys, "splits", "export", "Swimmer")
    assert code == 0 and json.loads(out)["splits"][0]["expert_indices"] == [0, 3, 6, 7]


def test_validate_accepts_a_good_file_and_checks_the_env(capsys, tmp_path):
    target = tmp_path / "hopper.json"
    _run(capsys, "splits", "export", "Hopper-v5", "-o", str(target))
    code, out, _ = _run(capsys, "splits", "validate", str(target), "--check-env")
    assert code == 0 and "ok  Hopper-v5" in out and "checked against the envs" in out


@pytest.mark.parametrize(
    ("content", "fragments"),
    [
        ("{not json", ["malformed JSON at line 1"]),
        (
            {"format": "hoil-observation-splits", "format_version": 1, "suite": "x"},
            ["missing required field 'splits'"],
        ),
        (_split_file(expert_indices=[1, "x"]), ["expert_indices[1]", "expected an integer"]),
        (_split_file(expert_indices=[1, 1]), ["expert_indices[1]", "duplicate index 1"]),
        (_split_file(learner_indices=[0, 1]), ["learner_indices", "in both views"]),
        (_split_file(expert_indices=[1, 99]), ["expert_indices[1]", "index 99 out of range"]),
    ],
    ids=["malformed", "missing-field", "non-integer", "duplicate", "overlap", "out-of-range"],
)
def test_bad_split_files_fail_in_one_line(capsys, write_json, content, fragments):
    path = write_json(content)
    code, _, err = _run(capsys, "splits", "validate", str(path))
    _assert_one_line_error(code, err, str(path), *fragments)


def test_split_for_an_env_of_another_observation_size(capsys, write_json):
    path = write_json(_split_file(name="Reacher-v5", env_id="Reacher-v5"))
    code, _, err = _run(capsys, "splits", "validate", str(path), "--check-env")
    _assert_one_line_error(
        code, err, "split expects observation_size 11", "Reacher-v5 observes (10,)"
    )
    code, _, err = _run(capsys, "demo", "--split", str(path), "--steps", "8")
    _assert_one_line_error(code, err, "observation_size 11")


@pytest.mark.parametrize(
    ("value", "fragment"),
    [("-0.1", "must be >= 0"), ("abc", "must be a number"), ("nan", "must be a number")],
)
def test_bad_budgets_fail_in_one_line(capsys, value, fragment):
    code, _, err = _run(capsys, "demo", "--budget-ratio", value, "--steps", "8")
    _assert_one_line_error(code, err, fragment)


def test_bad_arguments_fail_in_one_line(capsys):
    code, _, err = _run(capsys, "demo", "--steps", "-5")
    _assert_one_line_error(code, err, "--steps", "positive integer")
    assert code == 2
    code, _, err = _run(capsys, "splits", "show", "Hoper")
    _assert_one_line_error(code, err, "unknown split 'Hoper'")


def test_demo_steps_the_two_view_env_within_budget(capsys):
    code, out, _ = _run(
        capsys,
        "demo",
        "--steps",
        "400",
        "--budget-ratio",
        "0.1",
        "--rollout-steps",
        "50",
        "--n-envs",
        "2",
    )
    assert code == 0
    summary = json.loads(out[: out.rindex("}") + 1])
    assert summary["steps"] == 400 and summary["learner_view_shape"] == [5]
    assert summary["oracle/queries_used"] == 40 == summary["oracle/queries_allowed"]
    assert "queries used: 40 of 40" in out


def test_demo_runs_on_atari(capsys):
    code, out, _ = _run(
        capsys, "demo", "--split", "Qbert", "--steps", "64", "--rollout-steps", "16"
    )
    assert code == 0 and '"learner_view_shape": [\n    128\n  ]' in out


def test_console_script_exit_status():
    """The installed ``hoil`` command, in a real process: non-zero on bad input."""
    env = os.environ | {"PYTHONWARNINGS": "ignore"}
    bad = subprocess.run(
        [sys.executable, "-m", "hoil.cli", "demo", "--budget-ratio", "-1"],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert bad.returncode == 1
    assert bad.stderr.strip() == "hoil: error: budget ratio must be >= 0, got -1.0"
    good = subprocess.run(
        [sys.executable, "-m", "hoil.cli", "splits", "list"],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert good.returncode == 0 and "Swimmer-v5" in good.stdout


def test_output_and_env_problems_fail_in_one_line(capsys, tmp_path, write_json):
    code, _, err = _run(capsys, "splits", "export", "Hopper", "-o", str(tmp_path))
    _assert_one_line_error(code, err, str(tmp_path))
    code, _, err = _run(capsys, "demo", "--seed", "-1")
    _assert_one_line_error(code, err, "--seed", "non-negative")
    path = write_json(_split_file(name="Foo-v0", env_id="nosuchmodule:Foo-v0"))
    code, _, err = _run(capsys, "splits", "validate", str(path), "--check-env")
    _assert_one_line_error(code, err, "cannot make nosuchmodule:Foo-v0")


def test_demo_counts_each_sample_once_and_prints_valid_json(capsys):
    code, out, _ = _run(
        capsys,
        "demo",
        "--steps",
        "40",
        "--n-envs",
        "1",
        "--rollout-steps",
        "2",
        "--budget-ratio",
        "inf",
    )
    assert code == 0
    summary = json.loads(out[: out.rindex("}") + 1])
    assert summary["oracle/queries_used"] == 40 and summary["oracle/repeat_reveals"] == 0
    assert summary["oracle/queries_allowed"] == "unlimited"


def _command_paths(parser, path=()):
    """Every command path of the parser tree: (), ("zoo",), ("zoo", "train"), ..."""
    import argparse

    yield path
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _command_paths(sub, (*path, name))


def test_every_command_prints_its_help(capsys):
    """``--help`` works at every level: argparse %-formats each help string, so a bare
    '%' in one (e.g. '20-50%') crashed ``hoil zoo --help`` with a TypeError."""
    from hoil.cli import build_parser

    paths = list(_command_paths(build_parser()))
    assert ("zoo",) in paths and ("zoo", "export") in paths and ("sweep",) in paths
    for path in paths:
        code, out, err = _run(capsys, *path, "--help")
        assert code == 0, (path, err)
        assert out.startswith("usage: hoil"), path
