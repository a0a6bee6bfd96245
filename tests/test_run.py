"""One run: the run folder, kill -9 and resume to the same numbers, bad input."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from stable_baselines3 import PPO

from hoil.cli import main
from hoil.testing import metric_rows_without_wall_time, random_zoo_policy

TINY = ["train", "--env", "Hopper", "--steps", "4096", "--segment-steps", "512",
        "--eval-episodes", "2", "--demos", "2", "--evolving", "2", "--n-envs", "2"]  # fmt: skip


@pytest.fixture
def policy(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> str:
    monkeypatch.setenv("HOIL_CACHE", str(tmp_path / "cache"))
    path = tmp_path / "policy.npz"
    random_zoo_policy("Hopper-v5", "state", seed=1).save(path)
    return str(path)


@pytest.mark.slow
def test_kill_9_and_resume_ends_with_the_same_numbers(tmp_path: Path, policy: str) -> None:
    args = [*TINY, "--method", "gail", "--expert", policy, "--pi1", policy, "--seed", "4"]
    assert main([*args, "--out", str(tmp_path / "whole")]) == 0
    assert (tmp_path / "whole" / "discriminator.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    killed = tmp_path / "killed"
    cmd = [sys.executable, "-m", "hoil.cli", *args, "--out", str(killed)]
    proc = subprocess.Popen(cmd, env=os.environ.copy())
    state = killed / "checkpoint" / "state.json"
    deadline = time.monotonic() + 120
    while not state.exists() and time.monotonic() < deadline:  # after segment 0 at least
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert state.exists() and not (killed / "policy.zip").exists()
    assert main([*args, "--out", str(killed)]) == 1  # refuses without --resume
    assert main(["train", "--out", str(killed), "--resume", "--seed", "5"]) == 1  # not its seed
    assert main(["train", "--out", str(killed), "--resume"]) == 0  # its own config.json
    assert metric_rows_without_wall_time(killed) == metric_rows_without_wall_time(
        tmp_path / "whole"
    )
    assert len(metric_rows_without_wall_time(killed)) == 8
    model = PPO.load(killed / "policy.zip", device="cpu")  # a plain SB3 PPO
    assert model.num_timesteps == 4096


@pytest.mark.slow
def test_a_finished_run_is_extended_to_the_numbers_of_a_longer_one_and_never_cut(
    tmp_path: Path, policy: str, capsys: pytest.CaptureFixture[str]
) -> None:
    args = [*TINY, "--method", "gail", "--expert", policy, "--pi1", policy, "--steps", "2048"]
    whole, short = tmp_path / "whole", tmp_path / "short"
    assert main([*args, "--out", str(whole)]) == 0
    assert main([*args, "--steps", "1024", "--out", str(short)]) == 0
    capsys.readouterr()
    assert main(["train", "--out", str(short), "--resume", "--steps", "2048"]) == 0
    assert "extended from 1,024 to 2,048 steps after step 1,024" in capsys.readouterr().out
    assert metric_rows_without_wall_time(short) == metric_rows_without_wall_time(whole)
    record = json.loads((short / "config.json").read_text())
    assert record["config"]["schedule"]["steps"] == 2048 and record["schedule"]["segments"] == 4
    assert [(e["from_steps"], e["to_steps"], e["after_step"]) for e in record["extended"]] == [
        (1024, 2048, 1024)
    ]
    before = (short / "metrics.csv").read_bytes()
    capsys.readouterr()
    assert main(["train", "--out", str(short), "--resume", "--steps", "1024"]) == 1
    assert "never cut" in capsys.readouterr().err
    assert (short / "metrics.csv").read_bytes() == before  # nothing written
    assert main(["train", "--out", str(short), "--resume"]) == 0  # its own, extended config


def test_ppo_l_run_writes_a_complete_folder(tmp_path: Path, policy: str) -> None:
    out = tmp_path / "run"
    args = [*TINY, "--method", "ppo-l", "--expert", policy, "--pi1", policy, "--out", str(out)]
    assert main([*args, "--steps", "1024"]) == 0
    expected = {"config.json", "metrics.csv", "checkpoint", "policy.zip", "vecnormalize.pkl", "sb3",
                "learning_curve.png"}  # fmt: skip
    assert {p.name for p in out.iterdir()} >= expected
    assert not (out / "hon.png").exists()  # no diagnostics asked for
    assert not (out / "discriminator.png").exists()  # no D_w2: the true reward
    assert (out / "learning_curve.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    rows = metric_rows_without_wall_time(out)
    assert [r["step"] for r in rows] == ["512", "1024"]
    assert rows[-1]["oracle/queries_used"] == "0"


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--budget-ratio", "-0.1"], "budget"),
        (["--method", "nope"], "invalid choice"),
        (["--env", "Hopper-v9"], "Hopper-v9"),
        (["--device", "cuda"], "cuda"),
    ],
)
def test_bad_train_input_is_one_line(
    extra: list[str], message: str, policy: str, capsys: pytest.CaptureFixture, tmp_path: Path
) -> None:
    if "cuda" in extra:
        import torch

        if torch.cuda.is_available():
            pytest.skip("a CUDA device is present")
    try:
        code = main([*TINY, "--expert", policy, "--out", str(tmp_path / "r"), *extra])
    except SystemExit as exit_:  # argparse's usage errors
        code = exit_.code
    err = capsys.readouterr().err.strip()
    assert code != 0 and message in err and "\n" not in err


@pytest.mark.slow
def test_the_main_job_is_iwre_and_says_where_its_results_are(
    policy: str, capsys: pytest.CaptureFixture, tmp_path: Path
) -> None:
    out = tmp_path / "main"
    args = ["train", "--steps", "1024", "--segment-steps", "512", "--eval-episodes", "1",
            "--demos", "2", "--evolving", "2", "--n-envs", "2", "--expert", policy,
            "--pi1", policy, "--out", str(out)]  # fmt: skip
    assert main(args) == 0
    printed = capsys.readouterr().out
    assert "iwre on Hopper-v5: 1,024 steps" in printed
    assert f"run folder: {out}" in printed and "learning_curve.png" in printed
    config = json.loads((out / "config.json").read_text())["config"]
    assert (config["method"], config["budget_ratio"]) == ("iwre", 0.25)
    used = int(metric_rows_without_wall_time(out)[-1]["oracle/queries_used"])
    assert f"queries used {used:,} of 256" in printed
