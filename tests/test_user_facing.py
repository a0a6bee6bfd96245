"""hoil the way SB3 and rl-zoo3 users work, exercised as a user would: ``hoil eval``
(and its video), the Python API, config files and ``--print-config``, ``hoil
methods``, the schedule's rounding said aloud, methods without a budget, ``--cache``,
``zoo`` commands that leave the package alone, ``eval/*`` in TensorBoard, W&B
tracking, and progress lines that keep off the bar."""

from __future__ import annotations

import csv
import hashlib
import json
import shutil
import sys
import types
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from hoil.cli import main
from hoil.testing import random_zoo_policy, run_cli

# two segments of two rollouts (2 envs x 256 steps) each; gail never queries
TINY = ["train", "--env", "Hopper", "--method", "gail", "--steps", "2048", "--segment-steps",
        "1024", "--eval-episodes", "2", "--demos", "2", "--evolving", "2", "--n-envs", "2",
        "--seed", "3"]  # fmt: skip


@pytest.fixture(scope="module")
def world(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Path]]:
    """A cache, a random policy as expert and pi_1, and one finished TINY run."""
    root = tmp_path_factory.mktemp("user")
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("HOIL_CACHE", str(root / "cache"))
        policy = root / "policy.npz"
        random_zoo_policy("Hopper-v5", "state", seed=1).save(policy)
        args = [*TINY, "--expert", str(policy), "--pi1", str(policy), "--out", str(root / "run")]
        assert run_cli(args) == 0
        yield {"root": root, "policy": policy, "run": root / "run"}


@pytest.fixture
def cache(world: dict[str, Path], monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setenv("HOIL_CACHE", str(world["root"] / "cache"))
    return world["root"] / "cache"


def _last_row(run: Path) -> dict[str, float]:
    with open(run / "metrics.csv", newline="") as handle:
        row = list(csv.DictReader(handle))[-1]
    return {key: float(value) for key, value in row.items() if value}


# ----------------------------------------------------------------- hoil eval


def test_hoil_eval_repeats_the_runs_final_evaluation(world, cache, capsys) -> None:
    capsys.readouterr()
    assert run_cli(["eval", str(world["run"])]) == 0
    out = capsys.readouterr().out
    last = _last_row(world["run"])
    assert f"{last['eval/return_mean']:.1f} +- {last['eval/return_std']:.1f}" in out
    assert f"{last['eval/length_mean']:.1f} steps" in out
    assert f"{last['eval/forward_distance']:.2f} m" in out
    assert "2 episodes, deterministic actions" in out


def test_hoil_eval_api_gives_the_runs_numbers_and_sampling_differs(world, cache) -> None:
    import hoil

    saved = hoil.load_saved_run(world["run"])
    row = hoil.evaluate_saved_run(saved)
    last = _last_row(world["run"])
    assert row["eval/return_mean"] == pytest.approx(last["eval/return_mean"], rel=1e-9)
    sampled = hoil.evaluate_saved_run(saved, episodes=3, deterministic=False)
    again = hoil.evaluate_saved_run(saved, episodes=3, deterministic=False)
    assert sampled == again  # seeded: sampled actions repeat
    assert sampled["eval/return_mean"] != row["eval/return_mean"]


def test_hoil_eval_refuses_a_policy_without_its_normaliser(world, cache, capsys) -> None:
    import shutil

    run = world["root"] / "no-normaliser"
    shutil.copytree(world["run"], run, dirs_exist_ok=True)
    (run / "vecnormalize.pkl").unlink()
    assert run_cli(["eval", str(run)]) == 1
    err = capsys.readouterr().err.strip()
    assert "vecnormalize.pkl" in err and "\n" not in err
    assert run_cli(["eval", str(world["root"])]) == 1  # not a run folder
    assert "no config.json" in capsys.readouterr().err


def test_hoil_eval_video_writes_a_real_mp4_of_the_episode(world, cache, capsys) -> None:
    import imageio

    assert run_cli(["eval", str(world["run"]), "--episodes", "1", "--video"]) == 0
    out = capsys.readouterr().out
    videos = sorted((world["run"] / "video").glob("*.mp4"))
    assert len(videos) == 1 and f"video: {videos[0]}" in out
    reader = imageio.get_reader(videos[0])
    frames = [frame for frame in reader]
    reader.close()
    length = _last_row(world["run"])["eval/length_mean"]
    # every step's frame and the reset's (the first episode: at most the longest one)
    assert 2 <= len(frames) <= 2 * length + 1
    assert frames[0].ndim == 3 and frames[0].shape[2] == 3
    assert float(np.std(frames[len(frames) // 2])) > 5  # a rendered scene, not a blank
    assert run_cli(["eval", str(world["run"]), "--episodes", "1", "--video"]) == 0
    assert len(list((world["run"] / "video").glob("*.mp4"))) == 1  # replaced, not piled up


# ---------------------------------------------------------------- Python API


def test_the_public_names_import_from_hoil() -> None:
    import hoil

    for name in hoil.__all__:
        assert getattr(hoil, name) is not None, name
    assert {"train", "Run", "RunConfig", "load_saved_run", "QueryOracle"} <= set(hoil.__all__)
    with pytest.raises(AttributeError):
        _ = hoil.not_a_name


def test_hoil_train_in_python_and_model_save_loads_with_ppo(world, cache, tmp_path) -> None:
    from stable_baselines3 import PPO

    import hoil

    policy = str(world["policy"])
    run = hoil.train(
        env="Hopper", method="gail-rand", steps=512, out=tmp_path / "api-run",
        data={"demos": 2, "evolving": 2, "expert": policy, "pi1": policy},
        schedule={"segment_steps": 512}, evaluation={"episodes": 1},
        ppo={"n_envs": 2, "n_epochs": 1}, log=lambda line: None,
    )  # fmt: skip
    assert run.out == tmp_path / "api-run" and (run.out / "metrics.csv").exists()
    assert run.rows[-1]["step"] == 512 and run.config.method == "gail-rand"
    run.model.save(tmp_path / "model.zip")  # raised "cannot pickle" before
    loaded = PPO.load(tmp_path / "model.zip", device="cpu")
    obs = np.zeros((1, 5), dtype=np.float32)
    np.testing.assert_allclose(
        loaded.predict(obs, deterministic=True)[0], run.model.predict(obs, deterministic=True)[0]
    )


# ----------------------------------------------------------------- settings


def test_config_file_and_a_runs_config_json_are_read_back(world, cache, tmp_path, capsys) -> None:
    capsys.readouterr()
    assert run_cli(["train", "--config", str(world["run"] / "config.json"), "--print-config"]) == 0
    printed = json.loads(capsys.readouterr().out)
    recorded = json.loads((world["run"] / "config.json").read_text())["config"]
    assert printed == recorded
    toml = tmp_path / "run.toml"
    toml.write_text('method = "iw"\nseed = 7\n[ppo]\nlearning_rate = 1e-4\n[data]\ndemos = 4\n')
    assert run_cli(["train", "--config", str(toml), "--seed", "8", "--print-config"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["method"] == "iw" and printed["seed"] == 8  # the flag over the file
    assert printed["ppo"]["learning_rate"] == 1e-4 and printed["data"]["demos"] == 4
    assert printed["ppo"]["n_envs"] == 8 and printed["budget_ratio"] == 0.25  # defaults shown
    for flags, gamma in (([], 0.9999), (["--set", "ppo.gamma=0.99"], 0.99)):
        assert run_cli(["train", "--env", "Swimmer", *flags, "--print-config"]) == 0
        assert json.loads(capsys.readouterr().out)["ppo"]["gamma"] == gamma  # family, then flag
    toml.write_text("[ppo]\nlearning_rat = 1e-4\n")
    assert run_cli(["train", "--config", str(toml), "--print-config"]) == 1
    err = capsys.readouterr().err.strip()
    assert "learning_rat" in err and "\n" not in err


def test_hoil_methods_lists_every_method_and_a_methods_options(capsys) -> None:
    from hoil.algorithms.registry import METHODS

    assert run_cli(["methods"]) == 0
    out = capsys.readouterr().out
    assert all(f"\n{name} " in out for name in METHODS if name != "gail") and "never queries" in out
    assert run_cli(["methods", "iwre"]) == 0
    out = capsys.readouterr().out
    assert "update_every = 3" in out and "weighting.pretrain_steps = 2000" in out
    assert "coverage = 0.8" in out and "c of Eq. 19" in out
    assert run_cli(["methods", "ppo-l"]) == 0 and "no options" in capsys.readouterr().out
    assert run_cli(["methods", "nope"]) == 1


def test_the_schedules_rounding_is_said_and_recorded(world, cache, tmp_path, capsys) -> None:
    policy = str(world["policy"])
    args = ["train", "--method", "gail", "--steps", "700", "--segment-steps", "600",
            "--eval-episodes", "1", "--demos", "2", "--evolving", "2", "--n-envs", "2",
            "--expert", policy, "--pi1", policy, "--out", str(tmp_path / "r"),
            "--set", "ppo.n_steps=128", "--set", "ppo.n_epochs=1"]  # fmt: skip
    capsys.readouterr()
    assert run_cli(args) == 0
    out = capsys.readouterr().out
    assert "note: training segments of 768 steps (schedule.segment_steps 600)" in out
    assert "768 steps in all (schedule.steps 700)" in out and "rollouts of 256 steps" in out
    record = json.loads((tmp_path / "r" / "config.json").read_text())
    assert record["schedule"] == {"trained_steps": 768, "segment_steps": 768, "segments": 1}
    assert _last_row(tmp_path / "r")["step"] == 768


def test_a_method_that_never_queries_takes_no_budget(world, cache, capsys) -> None:
    from hoil.experiments.run import RunConfig

    assert RunConfig(method="gail").name == "gail-Hopper-v5-seed0"
    assert RunConfig(method="iwre").name == "iwre-Hopper-v5-b0.25-seed0"
    assert RunConfig(method="bc").title == "bc on Hopper-v5, seed 0"
    budget = RunConfig(method="iwre", budget_ratio=0.1).title
    assert budget == "iwre on Hopper-v5, budget 0.1, seed 0"
    assert RunConfig(method="iwre", budget_ratio=0).name == "iwre-Hopper-v5-seed0"
    capsys.readouterr()
    assert run_cli(["train", "--config", str(world["run"] / "config.json"), "--out",
                  str(world["run"]), "--resume", "--budget-ratio", "0.5"]) == 1  # fmt: skip
    out = capsys.readouterr()
    assert "gail never queries the oracle: --budget-ratio does not apply" in out.out
    assert "budget_ratio" in out.err  # the finished run's budget was another: refused


def test_cache_is_accepted_by_every_command_that_uses_it(world, tmp_path, capsys) -> None:
    policy = str(world["policy"])
    cache = tmp_path / "my-cache"
    assert run_cli(["data", "make", "Hopper", "--demos", "2", "--evolving", "2", "--expert",
                  policy, "--pi1", policy, "--cache", str(cache)]) == 0  # fmt: skip
    from hoil.data.store import MANIFEST

    assert len(list((cache / "minari").rglob(MANIFEST))) == 2
    said = capsys.readouterr().out  # what it is doing, before each (slow) dataset
    assert said.index("making hoil/Hopper-v5/demos-policy-seed0-n2-v0: 2 episodes") < said.index(
        "making hoil/Hopper-v5/evolving-"
    )
    for command in (["train"], ["sweep"], ["zoo", "train", "Hopper"], ["zoo", "export", "Hopper"]):
        with pytest.raises(SystemExit) as stop:
            main([*command, "--cache", str(cache), "--help"])
        assert stop.value.code == 0
        assert "--cache" in capsys.readouterr().out
    # a run under --cache reads its datasets from there (and the env is put back after)
    before = dict(__import__("os").environ)
    args = ["train", "--method", "gail", "--steps", "512", "--segment-steps", "512",
            "--eval-episodes", "1", "--demos", "2", "--evolving", "2", "--n-envs", "2",
            "--expert", policy, "--pi1", policy, "--cache", str(cache),
            "--set", "ppo.n_epochs=1"]  # fmt: skip
    assert run_cli(args) == 0
    assert (cache / "runs" / "gail-Hopper-v5-seed0" / "metrics.csv").exists()
    assert dict(__import__("os").environ) == before


def _tree_hash(folder: Path) -> str:
    digest = hashlib.sha256()
    for path in sorted(folder.rglob("*")):
        if path.is_file():
            digest.update(str(path.relative_to(folder)).encode() + path.read_bytes())
    return digest.hexdigest()


def test_zoo_references_write_into_the_cache_unless_asked(tmp_path, monkeypatch, capsys) -> None:
    from hoil.zoo.shipped import zoo_dir

    monkeypatch.setenv("HOIL_CACHE", str(tmp_path / "cache"))
    package = _tree_hash(zoo_dir())
    # a copy in the cache whose policies lack their target distances: measured again
    copy = tmp_path / "cache" / "zoo" / "export" / "Reacher-v5"
    shutil.copytree(zoo_dir() / "Reacher-v5", copy)
    stale = json.loads((copy / "card.json").read_text())
    for entry in stale["policies"].values():
        entry.pop("target_distance_mean", None)
    (copy / "card.json").write_text(json.dumps(stale))
    assert run_cli(["zoo", "references", "Reacher"]) == 0
    assert _tree_hash(zoo_dir()) == package  # the installed package is left as it is
    card = json.loads((tmp_path / "cache" / "zoo" / "export" / "Reacher-v5" / "card.json")
                      .read_text())  # fmt: skip
    shipped = json.loads((zoo_dir() / "Reacher-v5" / "card.json").read_text())
    assert card["references"]["stand_still"] == shipped["references"]["stand_still"]
    for role in ("random", "expert", "pi1", "paper"):  # what each card policy does
        assert card["policies"][role]["length_mean"] == 50  # Reacher's episodes: 50 steps
        assert "forward_distance_mean" not in card["policies"][role]  # not locomotion
        measured = card["policies"][role]["target_distance_mean"]  # a reaching env
        shipped_distance = shipped["policies"][role]["target_distance_mean"]
        # measured again, within a millimetre (another machine's floating point differs)
        assert measured == pytest.approx(shipped_distance, abs=1e-3)
    assert "--into package" in capsys.readouterr().out


# ------------------------------------------------------------------ logging


def test_tensorboard_shows_the_evaluation_beside_training(world) -> None:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    events = EventAccumulator(str(world["run"] / "sb3"))
    events.Reload()
    tags = events.Tags()["scalars"]
    assert {"eval/return_mean", "eval/length_mean", "eval/normalised"} <= set(tags)
    assert {"oracle/queries_used", "train/loss", "disc/loss"} <= set(tags)
    returns = [(e.step, e.value) for e in events.Scalars("eval/return_mean")]
    assert [step for step, _ in returns] == [1024, 2048]
    assert returns[-1][1] == pytest.approx(_last_row(world["run"])["eval/return_mean"], rel=1e-6)


def test_track_sends_the_run_to_wandb(world, cache, tmp_path, monkeypatch) -> None:
    calls: list[tuple[str, dict]] = []

    class FakeRun:
        def finish(self) -> None:
            calls.append(("finish", {}))

    def init(**kwargs):
        calls.append(("init", kwargs))
        return FakeRun()

    monkeypatch.setitem(sys.modules, "wandb", types.SimpleNamespace(init=init))
    policy = str(world["policy"])
    args = ["train", "--method", "gail", "--steps", "512", "--segment-steps", "512",
            "--eval-episodes", "1", "--demos", "2", "--evolving", "2", "--n-envs", "2",
            "--expert", policy, "--pi1", policy, "--out", str(tmp_path / "tracked"),
            "--set", "ppo.n_epochs=1", "--track", "--wandb-project", "my-project"]  # fmt: skip
    assert run_cli(args) == 0
    assert [name for name, _ in calls] == ["init", "finish"]
    init_args = calls[0][1]
    assert init_args["project"] == "my-project" and init_args["sync_tensorboard"] is True
    assert init_args["config"]["method"] == "gail" and init_args["name"] == "gail-Hopper-v5-seed0"


def test_track_without_wandb_is_one_line(world, cache, tmp_path, monkeypatch, capsys) -> None:
    monkeypatch.setitem(sys.modules, "wandb", None)  # import wandb raises ImportError
    assert run_cli([*TINY, "--out", str(tmp_path / "t"), "--track"]) == 1
    err = capsys.readouterr().err.strip()
    assert "pip install 'hoil[wandb]'" in err and "\n" not in err


def test_segment_lines_go_above_the_progress_bar(world, cache, tmp_path, monkeypatch) -> None:
    from tqdm import tqdm

    written: list[str] = []
    monkeypatch.setattr(tqdm, "write", classmethod(lambda cls, s, **kw: written.append(s)))
    policy = str(world["policy"])
    args = ["train", "--method", "gail", "--steps", "1024", "--segment-steps", "512",
            "--eval-episodes", "1", "--demos", "2", "--evolving", "2", "--n-envs", "2",
            "--expert", policy, "--pi1", policy, "--out", str(tmp_path / "bar"),
            "--set", "ppo.n_epochs=1", "--progress"]  # fmt: skip
    assert run_cli(args) == 0
    assert len(written) == 2 and all("step" in line and "return" in line for line in written)


def test_hoil_report_says_what_it_is_doing(world, tmp_path, capsys) -> None:
    import shutil

    shutil.copytree(world["run"], tmp_path / "sweep" / "run")
    capsys.readouterr()
    assert run_cli(["report", str(tmp_path / "sweep"), "--reps", "100"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("reading the run folders under")
    assert lines[1].startswith("1 finished runs (0 unfinished); drawing the figures")
    assert "100 bootstrap resamples" in lines[2] and lines[-1].startswith("report: ")
