"""Resume keeps every log whole; a refused resume, or a refused command, changes no file.

- SB3's ``sb3/progress.csv`` of a killed-and-resumed run equals the uninterrupted
  run's, row for row (less the wall-time columns), and each metrics row carries
  the policy's entropy from it;
- a resume of a finished run changes no file;
- a corrupt checkpoint, or a resume under another torch thread count, is refused
  with one line and changes no file;
- a command that fails before the run's first checkpoint leaves nothing that
  refuses the corrected command.
"""

from __future__ import annotations

import csv
import hashlib
import json
import os
import shutil
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from hoil.algorithms.core import PPOConfig
from hoil.data.datasets import dataset_source
from hoil.data.store import read_manifest
from hoil.errors import HoilError
from hoil.experiments.run import Run, RunConfig
from hoil.testing import random_zoo_policy, run_cli

WALL_TIME = ("time/fps", "time/time_elapsed")
"""SB3's wall-time columns: the only ones two runs of one config may disagree on."""

# two segments of two rollouts (2 envs x 256 steps) each
TINY = ["train", "--env", "Hopper", "--method", "gail", "--steps", "2048", "--segment-steps",
        "1024", "--eval-episodes", "1", "--demos", "2", "--evolving", "2", "--n-envs", "2",
        "--seed", "3"]  # fmt: skip

DIE_IN_SECOND_EVALUATION = """
import os, signal, sys
from hoil.experiments.run import Run
evaluate, calls = Run._evaluate, []
def dying(self):
    calls.append(1)
    if len(calls) == 2:  # segment 1 logged its rollouts; its checkpoint is not written
        os.kill(os.getpid(), signal.SIGKILL)
    return evaluate(self)
Run._evaluate = dying
from hoil.cli import main
sys.exit(main(sys.argv[1:]))
"""


@pytest.fixture(scope="module")
def world(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Path]]:
    """A cache, a random policy, and one finished run of TINY (copy it before use)."""
    root = tmp_path_factory.mktemp("resume")
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("HOIL_CACHE", str(root / "cache"))
        policy = root / "policy.npz"
        random_zoo_policy("Hopper-v5", "state", seed=1).save(policy)
        args = [*TINY, "--expert", str(policy), "--pi1", str(policy)]
        assert run_cli([*args, "--out", str(root / "whole")]) == 0
        yield {"root": root, "policy": policy, "whole": root / "whole"}


def _args(world: dict[str, Path], out: Path, *extra: str) -> list[str]:
    policy = str(world["policy"])
    return [*TINY, "--expert", policy, "--pi1", policy, "--out", str(out), *extra]


def _copy(world: dict[str, Path], name: str) -> Path:
    out = world["root"] / name
    shutil.rmtree(out, ignore_errors=True)
    shutil.copytree(world["whole"], out)
    return out


def _hashes(folder: Path) -> dict[str, str]:
    """Every file under ``folder`` (and so also which files there are), by content."""
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def _progress_rows(run: Path) -> list[dict[str, str]]:
    with open(run / "sb3" / "progress.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    for row in rows:
        for key in WALL_TIME:
            row.pop(key)
    return rows


@pytest.mark.slow
def test_a_killed_and_resumed_run_keeps_sb3s_log_row_for_row(
    world: dict[str, Path], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("HOIL_CACHE", str(world["root"] / "cache"))
    killed = world["root"] / "killed"
    shutil.rmtree(killed, ignore_errors=True)
    cmd = [sys.executable, "-c", DIE_IN_SECOND_EVALUATION, *_args(world, killed)]
    proc = subprocess.run(cmd, env=os.environ.copy(), capture_output=True, text=True)
    assert proc.returncode == -9, proc.stderr
    # a row per rollout and one per evaluation: segment 0's 3, then 2 rollouts after its
    # checkpoint, to be dropped
    assert len(_progress_rows(killed)) == 5
    assert run_cli(_args(world, killed, "--resume")) == 0
    whole = _progress_rows(world["whole"])
    assert len(whole) == 6 and whole[-2]["train/loss"] and whole[-1]["eval/return_mean"]
    assert _progress_rows(killed) == whole
    # TensorBoard's view of the killed run's events: the resumed ones purge the dropped
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    scalars = []
    for run in (killed, world["whole"]):
        events = EventAccumulator(str(run / "sb3"))
        events.Reload()
        scalars.append({tag: [(e.step, e.value) for e in events.Scalars(tag)]
                        for tag in events.Tags()["scalars"] if tag not in WALL_TIME})  # fmt: skip
    assert scalars[0] == scalars[1] and "train/loss" in scalars[0]


def test_each_evaluation_row_carries_the_entropy_of_the_segments_last_update(
    world: dict[str, Path],
) -> None:
    """``policy/entropy`` is minus SB3's ``train/entropy_loss`` of the segment's last
    PPO update; segment 0's is written to ``progress.csv`` with segment 1's first
    rollout (rows: rollout 1, rollout 2, evaluation 0, rollout 3, ...)."""
    with open(world["whole"] / "metrics.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    progress = _progress_rows(world["whole"])
    assert progress[2]["eval/return_mean"] and not progress[3]["eval/return_mean"]
    first = float(rows[0]["policy/entropy"])
    assert first == pytest.approx(-float(progress[3]["train/entropy_loss"]), rel=1e-9)
    assert first != pytest.approx(-float(progress[1]["train/entropy_loss"]), rel=1e-9)
    assert np.isfinite(float(rows[1]["policy/entropy"]))


def test_a_linear_learning_rate_reaches_zero_at_the_runs_end_across_segments(
    world: dict[str, Path], monkeypatch: pytest.MonkeyPatch
) -> None:
    """TINY: 4 rollouts of 512 steps in 2 segments; the rate PPO trains with after
    rollout k is 3e-4 * (1 - k/4), the decay of the whole run, not of each segment
    (SB3 logs an update with the next rollout's row, so the last one, at 0, is not
    in the log; the second, at 1/2, ends segment 0 and is logged in segment 1)."""
    monkeypatch.setenv("HOIL_CACHE", str(world["root"] / "cache"))
    out = world["root"] / "linear"
    shutil.rmtree(out, ignore_errors=True)
    assert run_cli(_args(world, out, "--set", "ppo.learning_rate_schedule=linear")) == 0
    rates = [float(row["train/learning_rate"]) for row in _progress_rows(out)
             if row["train/learning_rate"]]  # fmt: skip
    np.testing.assert_allclose(rates, [3e-4 * (1 - k / 4) for k in (1, 2, 3)], atol=1e-12)


def test_a_resume_of_a_finished_run_changes_no_file(
    world: dict[str, Path], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("HOIL_CACHE", str(world["root"] / "cache"))
    out = _copy(world, "finished")
    before = _hashes(out)
    assert run_cli(_args(world, out, "--resume")) == 0
    assert _hashes(out) == before


def test_a_sampled_evaluation_repeats_and_leaves_training_as_it_is(
    world: dict[str, Path], monkeypatch: pytest.MonkeyPatch
) -> None:
    """``evaluation.deterministic=false`` (Atari's setting): the sampled evaluation
    repeats to the last digit, and training draws what it draws with a greedy one."""
    monkeypatch.setenv("HOIL_CACHE", str(world["root"] / "cache"))
    runs = [world["root"] / f"sampled-{i}" for i in (0, 1)]
    for run in runs:
        shutil.rmtree(run, ignore_errors=True)
        assert run_cli(_args(world, run, "--set", "evaluation.deterministic=false")) == 0

    def metrics(run: Path) -> list[dict[str, str]]:
        with open(run / "metrics.csv", newline="") as handle:
            return [{k: v for k, v in row.items() if k != "time/wall_s"}
                    for row in csv.DictReader(handle)]  # fmt: skip

    assert metrics(runs[0]) == metrics(runs[1])
    greedy, sampled = metrics(world["whole"]), metrics(runs[0])
    training = [k for k in greedy[0] if not k.startswith("eval/")]
    assert "disc/loss" in training and "oracle/queries_used" in training
    assert [{k: r[k] for k in training} for r in sampled] == [
        {k: r[k] for k in training} for r in greedy
    ]
    train_rows = [{k: v for k, v in r.items() if not k.startswith("eval/")}
                  for r in _progress_rows(runs[0])]  # fmt: skip
    assert train_rows == [{k: v for k, v in r.items() if not k.startswith("eval/")}
                          for r in _progress_rows(world["whole"])]  # fmt: skip
    assert sampled[-1]["eval/return_mean"] != greedy[-1]["eval/return_mean"]  # it sampled


def test_a_run_recorded_before_a_field_existed_resumes_with_its_default(
    world: dict[str, Path], monkeypatch: pytest.MonkeyPatch
) -> None:
    """A run whose config.json lacks a field added later (here evaluation.deterministic)
    is a run of the field's default, not of another config."""
    monkeypatch.setenv("HOIL_CACHE", str(world["root"] / "cache"))
    older = _copy(world, "older")
    record = json.loads((older / "config.json").read_text())
    del record["config"]["evaluation"]["deterministic"]
    (older / "config.json").write_text(json.dumps(record))
    before = _hashes(older)
    assert run_cli(_args(world, older, "--resume")) == 0  # finished: writes nothing
    assert _hashes(older) == before
    record["config"]["evaluation"]["deterministic"] = False  # recorded, and not the default
    (older / "config.json").write_text(json.dumps(record))
    with pytest.raises(HoilError, match=r"another config \(evaluation.deterministic\)"):
        greedy = {**record["config"]["evaluation"], "deterministic": True}
        mine = RunConfig.from_dict({**record["config"], "evaluation": greedy})
        Run(mine, older, log=lambda _: None).train(resume=True)


def test_a_run_records_its_datasets_and_a_resume_on_other_data_says_so(
    world: dict[str, Path], monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    """config.json names each dataset by id and digest (regenerated on this machine:
    the same digest); a resume on other datasets (as a run moved to a machine whose
    data came out otherwise would meet) goes on, warns and records from which step."""
    monkeypatch.setenv("HOIL_CACHE", str(world["root"] / "cache"))
    datasets = json.loads((world["whole"] / "config.json").read_text())["datasets"]
    folders = sorted((world["root"] / "cache" / "minari" / "hoil" / "Hopper-v5").glob("*-v0"))
    assert [d.split("@")[0] for d in datasets] == [
        "hoil/Hopper-v5/demos-" + folders[0].name.split("demos-")[1],
        "hoil/Hopper-v5/evolving-" + folders[1].name.split("evolving-")[1],
    ]
    assert datasets == [dataset_source(read_manifest(f)) for f in folders]
    for folder in folders:  # regenerated from the same seeds and policy, here
        shutil.rmtree(folder)
    older = _copy(world, "other-data")
    record = json.loads((older / "config.json").read_text())
    elsewhere = datasets[1].split("@")[0] + "@" + "0" * 64
    record["datasets"] = [datasets[0], elsewhere]
    (older / "config.json").write_text(json.dumps(record))
    before = _hashes(older)
    assert run_cli(_args(world, older, "--resume")) == 0  # finished: writes nothing
    assert _hashes(older) == before
    assert datasets == [dataset_source(read_manifest(f)) for f in folders]  # same bytes
    capsys.readouterr()
    assert run_cli(_args(world, older, "--resume", "--steps", "3072")) == 0
    out = capsys.readouterr().out
    assert "warning:" in out and "before step 2,048" in out and datasets[1] in out
    after = json.loads((older / "config.json").read_text())
    assert after["datasets"] == datasets
    assert [(c["after_step"], c["was"], c["now"]) for c in after["data_changed"]] == [
        (2048, [elsewhere], [datasets[1]])
    ]


def _flip_a_byte(path: Path) -> None:
    """In the middle (of the oracle: an unused slot of its views)."""
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF
    path.write_bytes(bytes(data))


def _flip_an_early_byte(path: Path) -> None:
    """Near the start (of the oracle: its budget, whose CRC fails: a BadZipFile)."""
    data = bytearray(path.read_bytes())
    data[300] ^= 0xFF
    path.write_bytes(bytes(data))


def _truncate(path: Path) -> None:
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])


@pytest.mark.parametrize(
    ("pattern", "damage"),
    [
        ("state.json", _truncate),
        ("oracle-*.npz", _flip_a_byte),
        ("oracle-*.npz", _flip_an_early_byte),
        ("model-*.zip", _truncate),
        ("normalizer-*.pkl", _truncate),
        ("method-*.pt", _truncate),
        ("rng-*.pt", _flip_a_byte),
    ],
)
def test_a_corrupt_checkpoint_is_one_line_and_changes_no_file(
    pattern: str,
    damage,
    world: dict[str, Path],
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture,
) -> None:
    monkeypatch.setenv("HOIL_CACHE", str(world["root"] / "cache"))
    out = _copy(world, "corrupt")
    (target,) = (out / "checkpoint").glob(pattern)
    damage(target)
    before = _hashes(out)
    capsys.readouterr()
    assert run_cli(_args(world, out, "--resume", "--steps", "3072")) == 1  # would train on
    err = capsys.readouterr().err.strip()
    assert target.name in err and "\n" not in err, err
    assert _hashes(out) == before


def test_a_resume_under_another_thread_count_is_refused(
    world: dict[str, Path], monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    monkeypatch.setenv("HOIL_CACHE", str(world["root"] / "cache"))
    out = _copy(world, "threads")
    before = _hashes(out)
    capsys.readouterr()
    args = _args(world, out, "--resume", "--steps", "3072", "--threads", "2")
    assert run_cli(args) == 1
    err = capsys.readouterr().err.strip()
    assert "--threads 1" in err and "\n" not in err, err
    assert _hashes(out) == before


def test_the_run_config_records_the_thread_count(world: dict[str, Path]) -> None:
    import json

    record = json.loads((world["whole"] / "config.json").read_text())
    assert record["runtime"]["torch_threads"] == 1


def test_a_command_that_fails_to_load_its_data_writes_nothing(
    world: dict[str, Path], monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    monkeypatch.setenv("HOIL_CACHE", str(world["root"] / "cache"))
    out = world["root"] / "typo"
    shutil.rmtree(out, ignore_errors=True)
    args = _args(world, out)
    bad = [*args, "--expert", str(world["root"] / "no-such-policy.npz")]  # the last one counts
    assert run_cli(bad) == 1
    assert "no-such-policy.npz" in capsys.readouterr().err
    assert not out.exists()
    assert run_cli(args) == 0  # the corrected command


def _die_before_first_checkpoint(
    world: dict[str, Path], monkeypatch: pytest.MonkeyPatch, name: str
) -> Path:
    """A one-segment run of TINY in ``name`` that fails in its first evaluation,
    before its checkpoint: its folder holds config.json and no checkpoint."""
    monkeypatch.setenv("HOIL_CACHE", str(world["root"] / "cache"))
    out = world["root"] / name
    shutil.rmtree(out, ignore_errors=True)

    def boom(self: Run) -> dict[str, float]:
        raise RuntimeError("boom")

    with monkeypatch.context() as patch:
        patch.setattr(Run, "_evaluate", boom)
        with pytest.raises(RuntimeError, match="boom"):
            run_cli(_args(world, out, "--steps", "1024"))
    assert (out / "config.json").exists() and not (out / "checkpoint" / "state.json").exists()
    return out


def test_a_run_that_dies_before_its_first_checkpoint_does_not_refuse_another_config(
    world: dict[str, Path], monkeypatch: pytest.MonkeyPatch
) -> None:
    out = _die_before_first_checkpoint(world, monkeypatch, "died")
    assert run_cli(_args(world, out, "--steps", "1024", "--seed", "5")) == 0  # another config
    assert '"seed": 5' in (out / "config.json").read_text()


def test_a_run_that_dies_before_its_first_checkpoint_starts_afresh_on_the_same_command(
    world: dict[str, Path], monkeypatch: pytest.MonkeyPatch
) -> None:
    """A try of the same config killed before its first checkpoint (a sweep killed
    during a cell's pretraining) leaves a config.json and no checkpoint; the same
    command, resumed as a sweep resumes its cells, trains the run from the start."""
    out = _die_before_first_checkpoint(world, monkeypatch, "died-same")
    fresh = world["root"] / "fresh-same"
    shutil.rmtree(fresh, ignore_errors=True)
    assert run_cli(_args(world, out, "--steps", "1024", "--resume")) == 0
    assert run_cli(_args(world, fresh, "--steps", "1024")) == 0

    def rows(folder: Path) -> list[dict[str, str]]:
        with open(folder / "metrics.csv") as handle:
            return [{k: v for k, v in row.items() if k != "time/wall_s"}
                    for row in csv.DictReader(handle)]  # fmt: skip

    assert rows(out) and rows(out) == rows(fresh)


@pytest.mark.parametrize(
    "bad",
    [
        {"n_envs": 0},
        {"n_steps": 0},
        {"batch_size": 1},
        {"n_epochs": 0},
        {"learning_rate": -1.0},
        {"gamma": 1.5},
        {"clip_range": 0.0},
        {"net_arch": (64, 0)},
        {"activation": "gelu"},
        {"learning_rate_schedule": "cosine"},
    ],
)
def test_bad_ppo_settings_are_refused_before_anything_is_written(bad: dict) -> None:
    with pytest.raises(HoilError, match=next(iter(bad))):
        RunConfig(ppo=PPOConfig(**bad))


def test_the_benchmarks_machine_line_names_the_threads_actually_set() -> None:
    import torch

    from hoil.versions import cpu_model, machine_line

    before = torch.get_num_threads()
    try:
        torch.set_num_threads(1)
        one = machine_line()
        torch.set_num_threads(2)
        two = machine_line()
    finally:
        torch.set_num_threads(before)
    assert one.startswith(cpu_model()) and one.endswith(", 1 torch thread(s)")
    assert two.endswith(", 2 torch thread(s)") and f"torch {torch.__version__}" in two
