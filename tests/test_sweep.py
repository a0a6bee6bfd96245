"""hoil sweep: grid expansion (flags, files, presets), one-line errors, kill -9 and
rerun (done cells skipped, the started one resumed, the same numbers), the lock,
and the Ray backend giving the local backend's numbers."""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hoil.algorithms.registry import METHODS
from hoil.cli import main
from hoil.experiments.sweeps.grid import SweepGrid
from hoil.experiments.sweeps.presets import PRESETS, SCALES, build_grid, preset_grid
from hoil.experiments.sweeps.reuse import reuse_cells
from hoil.experiments.sweeps.sweep import SweepLock, run_sweep
from hoil.testing import metric_rows_without_wall_time, random_zoo_policy

CELLS = ("Hopper-v5/gail/b0.25/demos2/seed0", "Hopper-v5/gail/b0.25/demos2/seed1")


def _tiny(policy: str) -> list[str]:
    return ["sweep", "--envs", "Hopper", "--methods", "gail", "--budget-ratios", "0.25",
            "--seeds", "0", "1", "--steps", "2048", "--segment-steps", "512",
            "--eval-episodes", "1", "--demos", "2", "--evolving", "2", "--n-envs", "2",
            "--expert", policy, "--pi1", policy]  # fmt: skip


def _tiny_grid(policy: str, eval_episodes: int = 1) -> SweepGrid:
    """The grid of :func:`_tiny`'s flags (``eval_episodes`` apart), built in Python."""
    grid, _ = build_grid(None, None, None, {
        "envs": ["Hopper"], "methods": ["gail"], "budget_ratios": [0.25], "seeds": [0, 1],
        "steps": 2048, "demos": [2], "settings": {
            "schedule": {"segment_steps": 512}, "evaluation": {"episodes": eval_episodes},
            "data": {"evolving": 2, "expert": policy, "pi1": policy},
            "ppo": {"n_envs": 2}}})  # fmt: skip
    return grid


@pytest.fixture(scope="module")
def tiny(tmp_path_factory: pytest.TempPathFactory):
    """(flags of a 2-cell sweep, the folder of its uninterrupted run), in a fresh cache."""
    root = tmp_path_factory.mktemp("sweep")
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("HOIL_CACHE", str(root / "cache"))
        policy = root / "policy.npz"
        random_zoo_policy("Hopper-v5", "state", seed=1).save(policy)
        flags = _tiny(str(policy))
        whole = root / "whole"
        assert main([*flags, "--workers", "2", "--out", str(whole)]) == 0
        yield flags, whole


# ----------------------------------------------------------------- the grid


def _dry_run(capsys, *argv: str) -> list[str]:
    assert main(["sweep", *argv, "--dry-run"]) == 0
    return capsys.readouterr().out.splitlines()[:-1]


def test_flags_expand_to_named_cells(capsys) -> None:
    names = _dry_run(capsys, "--envs", "Hopper", "--methods", "iwre,lbc", "--budget-ratios",
                     "0", "0.5", "--demos", "4", "--seeds", "0", "1")  # fmt: skip
    assert names == [
        "Hopper-v5/iwre/b0/demos4/seed0",
        "Hopper-v5/iwre/b0/demos4/seed1",
        "Hopper-v5/iwre/b0.5/demos4/seed0",
        "Hopper-v5/iwre/b0.5/demos4/seed1",
        "Hopper-v5/lbc/binf/demos4/seed0",  # lbc reads every expert view: inf only
        "Hopper-v5/lbc/binf/demos4/seed1",
    ]


@pytest.mark.parametrize("suffix", [".json", ".toml"])
def test_config_file_then_flags(tmp_path: Path, suffix: str) -> None:
    path = tmp_path / f"grid{suffix}"
    if suffix == ".json":
        path.write_text(json.dumps({"preset": "demonstrations", "seeds": [3], "steps": 4096,
                                    "method_options": {"iwre": {"update_every": 1}}}))  # fmt: skip
    else:
        path.write_text('preset = "demonstrations"\nseeds = [3]\nsteps = 4096\n'
                        "[method_options.iwre]\nupdate_every = 1\n")  # fmt: skip
    grid, label = build_grid(None, None, path, {"demos": ["4"]})
    cells = grid.cells()
    assert [c.name for c in cells] == ["Hopper-v5/iwre/b0.25/demos4/seed3"]
    config = cells[0].config
    assert (config.schedule.steps, config.schedule.segment_steps, config.method_options) == (
        4096,
        512,
        {"update_every": 1},
    )  # steps from the file, segments from the smoke preset
    assert label.startswith("demonstrations-smoke-") and label != "demonstrations-smoke"


@pytest.mark.parametrize("scale", SCALES)
@pytest.mark.parametrize("preset", PRESETS)
def test_presets_expand_at_every_scale(preset: str, scale: str) -> None:
    grid = preset_grid(preset, scale)
    cells = grid.cells()
    methods = {c.config.method for c in cells}
    budgets = {c.config.budget_ratio for c in cells if c.config.method != "lbc"}
    demos = {c.config.data.demos for c in cells}
    seeds = {c.config.seed for c in cells}
    assert len(cells) == len({c.name for c in cells})
    if preset == "budget-study":
        assert methods == {"iwre", "gail-rand", "iw-rand", "tpil", "gama"}
    elif preset == "method-comparison":
        assert methods == set(METHODS) - {"gail-homogeneous", "iwre-fill"}  # the paper's
        assert {c.config.budget_ratio for c in cells if c.config.method == "lbc"} == {math.inf}
    else:
        assert methods == {"iwre"}
    if scale == "paper":
        assert seeds == {0, 1, 2, 3, 4}
        steps = {c.config.env: c.config.schedule.steps for c in cells}
        assert steps["Hopper-v5"] == 40_000_000 and steps["Qbert-v5"] == 20_000_000
        assert len(steps) == 8
        if preset == "budget-study":
            assert budgets == {0.0, 0.1, 0.25, 0.4, 0.5}
        if preset == "demonstrations":
            assert demos == {4, 10, 20}
        n_budgets = {"budget-study": 5, "method-comparison": 1, "demonstrations": 1}[preset]
        assert len(cells) == 8 * len(methods) * n_budgets * len(demos) * 5
    elif scale == "smoke":
        assert {c.config.schedule.steps for c in cells} == {1024} and seeds == {0}
    else:
        assert len(seeds) >= 2 and {c.config.env for c in cells} == {"Hopper-v5"}


@pytest.mark.parametrize(
    ("argv", "code", "fragment"),
    [
        (["--preset", "nope"], 2, "invalid choice"),
        (["--budget-ratios", "-0.1"], 1, "budget ratio must be >= 0"),
        (["--methods", "iwre,nope"], 1, "unknown method 'nope'"),
        (["--envs", "Hopper-v9"], 1, "Hopper-v9"),
        (["--seeds", "-1"], 1, "non-negative"),
        (["--scale", "quick"], 1, "needs a preset"),
        (["--config", "missing.toml"], 1, "missing.toml"),
    ],
)
def test_bad_input_is_one_line(capsys, argv: list[str], code: int, fragment: str) -> None:
    try:
        got = main(["sweep", *argv, "--dry-run"])
    except SystemExit as exit_:
        got = exit_.code
    err = capsys.readouterr().err.strip().splitlines()
    assert got == code
    assert len(err) == 1 and err[0].startswith("hoil: error: ") and fragment in err[0], err


def test_bad_config_keys_are_one_line(tmp_path: Path, capsys) -> None:
    path = tmp_path / "grid.toml"
    path.write_text("seeds = [0]\nsteeps = 5\n")
    assert main(["sweep", "--config", str(path), "--dry-run"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unknown key(s) steeps" in err[0]


# ------------------------------------------------------------- running


def test_sweep_record(tiny) -> None:
    _, whole = tiny
    record = json.loads((whole / "sweep.json").read_text())
    assert record["cells"] == list(CELLS)
    assert record["grid"]["seeds"] == [0, 1] and record["grid"]["budget_ratios"] == [0.25]
    assert {"python", "torch", "hoil_revision"} <= set(record["versions"])
    assert record["command"] == " ".join(sys.argv)  # this process's command line (pytest's)
    for name in CELLS:
        assert len(metric_rows_without_wall_time(whole / name)) == 4
        assert (whole / name / "done.json").exists() and (whole / name / "policy.zip").exists()
    assert metric_rows_without_wall_time(whole / CELLS[0]) != metric_rows_without_wall_time(
        whole / CELLS[1]
    )  # seeds differ


@pytest.mark.slow
def test_kill_9_midway_then_rerun_skips_and_resumes(tiny, tmp_path: Path, capsys) -> None:
    flags, whole = tiny
    out = tmp_path / "killed"
    argv = [*flags, "--workers", "1", "--out", str(out)]  # one cell after the other
    proc = subprocess.Popen([sys.executable, "-m", "hoil.cli", *argv], env=os.environ.copy(),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    first, second = out / CELLS[0], out / CELLS[1]
    deadline = time.monotonic() + 240
    while not (second / "checkpoint" / "state.json").exists() and time.monotonic() < deadline:
        time.sleep(0.05)  # the first cell done, the second one checkpointed once
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert (first / "done.json").exists() and not (second / "done.json").exists()
    before = (first / "metrics.csv").read_bytes(), (first / "metrics.csv").stat().st_mtime_ns
    capsys.readouterr()
    assert main(argv) == 0  # the same command again
    err = capsys.readouterr().err
    assert "1 done (skipped), 1 to resume, 0 new" in err
    assert "[2/2]" in err and "ETA" in err
    after = (first / "metrics.csv").read_bytes(), (first / "metrics.csv").stat().st_mtime_ns
    assert after == before  # not re-run
    assert "resuming after segment" in (second / "log.txt").read_text()
    for name in CELLS:
        assert metric_rows_without_wall_time(out / name) == metric_rows_without_wall_time(
            whole / name
        )  # nothing lost or duplicated


def test_a_second_sweep_on_a_locked_folder_is_refused(tiny, tmp_path: Path, capsys) -> None:
    flags, _ = tiny
    out = tmp_path / "locked"
    with SweepLock(out):
        assert main([*flags, "--out", str(out)]) == 1
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "another sweep" in err[0] and err[0].startswith("hoil: error:")
        assert not (out / "sweep.json").exists()
    with SweepLock(out):  # released: it can be taken again
        pass


def test_a_folder_of_another_grid_is_refused(tiny, capsys) -> None:
    flags, whole = tiny
    assert main([*flags, "--seeds", "0", "--out", str(whole)]) == 1
    assert "another grid (seeds)" in capsys.readouterr().err


def test_reuse_copies_the_finished_cells_of_the_same_config_only(
    tiny, tmp_path: Path, capsys
) -> None:
    flags, whole = tiny
    out = tmp_path / "reusing"
    assert main([*flags, "--out", str(out), "--reuse", str(whole)]) == 0
    captured = capsys.readouterr()
    assert "2 done (skipped; 2 reused now), 0 to resume, 0 new" in captured.err
    assert "2 reused" in captured.out and "reused from" in captured.err
    for name in CELLS:  # copied whole, not trained again
        assert (out / name / "metrics.csv").read_bytes() == (
            whole / name / "metrics.csv"
        ).read_bytes()
    assert json.loads((out / "sweep.json").read_text())["reused"] == {n: str(whole) for n in CELLS}
    # Another config (two evaluation episodes, not one) takes nothing from it.
    other = _tiny_grid(flags[flags.index("--expert") + 1], eval_episodes=2)
    assert [c.name for c in other.cells()] == list(CELLS)
    assert reuse_cells(other.cells(), tmp_path / "other", [whole]) == {}
    assert not (tmp_path / "other").exists()
    # A finished cell whose config was edited is refused, never reported as the grid's.
    path = out / CELLS[1] / "config.json"
    record = json.loads(path.read_text())
    record["config"]["seed"] = 7
    path.write_text(json.dumps(record))
    assert main([*flags, "--out", str(out)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "holds a finished run of another config (seed)" in err[0]
    assert main([*flags, "--out", str(tmp_path / "new"), "--reuse", str(tmp_path)]) == 1
    assert "not a sweep folder (no sweep.json)" in capsys.readouterr().err


@pytest.mark.slow
def test_extend_continues_finished_cells_to_the_numbers_of_a_longer_sweep(
    tiny, tmp_path: Path, capsys
) -> None:
    flags, whole = tiny
    out = tmp_path / "short"
    argv = [*flags, "--workers", "2", "--out", str(out)]
    assert main([*argv, "--steps", "1024"]) == 0
    capsys.readouterr()
    assert main(argv) == 1  # more steps, no --extend: another grid
    assert "another grid (steps) (--extend continues its cells to more steps)" in (
        capsys.readouterr().err
    )
    assert main([*argv, "--extend"]) == 0
    assert "2 to resume (2 extended), 0 new" in capsys.readouterr().err
    for name in CELLS:  # resumed from their checkpoints: the longer sweep's numbers
        assert metric_rows_without_wall_time(out / name) == metric_rows_without_wall_time(
            whole / name
        )
        extended = json.loads((out / name / "config.json").read_text())["extended"]
        assert [(e["from_steps"], e["to_steps"]) for e in extended] == [(1024, 2048)]
    record = json.loads((out / "sweep.json").read_text())
    assert record["grid"]["steps"] == 2048
    assert [(e["from"], e["to"]) for e in record["extended"]] == [
        ({"steps": 1024}, {"steps": 2048})
    ]
    assert main(argv) == 0  # now the folder's own grid: every cell done
    assert "2 done (skipped), 0 to resume, 0 new" in capsys.readouterr().err
    archived = tmp_path / "archived"
    assert main(["archive", str(out), "--into", str(archived)]) == 0
    for name in CELLS:  # the extension's command too, with no machine's folders
        text = (archived / name / "config.json").read_text()
        assert '"extended"' in text and str(tmp_path) not in text
    # fewer steps would cut the finished runs: refused, every cell left done
    assert main([*argv, "--steps", "1024", "--extend"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "would cut it" in err[0]
    assert all((out / name / "done.json").exists() for name in CELLS)
    # steps that round up to the segments trained cut nothing, as the run judges too
    assert main([*argv, "--steps", "2000", "--extend"]) == 0
    assert "2 to resume (2 extended), 0 new" in capsys.readouterr().err
    for name in CELLS:  # nothing trained again; the record takes the grid's steps
        assert metric_rows_without_wall_time(out / name) == metric_rows_without_wall_time(
            whole / name
        )
        record = json.loads((out / name / "config.json").read_text())
        assert record["config"]["schedule"]["steps"] == 2000
        assert record["schedule"]["trained_steps"] == 2048
    # a copy without checkpoints (reused from elsewhere, archived) cannot go on
    copy = tmp_path / "copy"
    shutil.copytree(out, copy, ignore=shutil.ignore_patterns("checkpoint", ".sweep.lock"))
    assert main([*flags, "--steps", "4096", "--out", str(copy), "--extend"]) == 1
    assert "without a checkpoint to go on from" in capsys.readouterr().err
    assert all((copy / name / "done.json").exists() for name in CELLS)


@pytest.mark.slow
def test_ray_backend_gives_the_local_numbers(tiny, tmp_path: Path) -> None:
    ray = pytest.importorskip("ray")
    flags, whole = tiny
    grid = _tiny_grid(flags[flags.index("--expert") + 1])
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        outcome = run_sweep(grid, tmp_path / "ray", backend="ray", log=lambda m: None)
    finally:
        ray.shutdown()
    assert sorted(outcome.finished) == list(CELLS) and not outcome.failed
    for name in CELLS:
        assert metric_rows_without_wall_time(
            tmp_path / "ray" / name
        ) == metric_rows_without_wall_time(whole / name)


def test_a_cell_is_started_only_once_it_has_a_checkpoint(tmp_path: Path) -> None:
    from hoil.experiments.sweeps.cell import DONE, cell_state

    assert cell_state(tmp_path / "nothing") == "new"
    (tmp_path / "config.json").write_text("{}")  # a try that died in its pretraining
    assert cell_state(tmp_path) == "new"
    (tmp_path / "checkpoint").mkdir()
    (tmp_path / "checkpoint" / "state.json").write_text("{}")
    assert cell_state(tmp_path) == "started"
    (tmp_path / DONE).write_text("{}")
    assert cell_state(tmp_path) == "done"


# ------------------------------------------------------------- archiving


def test_an_archive_reports_and_is_reused_as_the_sweep_less_its_checkpoints(
    tiny, tmp_path: Path, capsys
) -> None:
    """``hoil archive`` keeps what a report and ``--reuse`` read (config, metrics,
    summary, log), not the checkpoints: the archive's report equals the sweep's, and a
    new sweep reusing it trains nothing."""
    flags, whole = tiny
    into = tmp_path / "archive"
    assert main(["archive", str(whole), "--into", str(into)]) == 0
    assert "2 finished cell(s) archived" in capsys.readouterr().out
    for name in CELLS:
        kept = {p.name for p in (into / name).iterdir()}
        assert kept == {"config.json", "metrics.csv", "done.json", "log.txt"}
        for file in ("metrics.csv", "done.json", "log.txt"):
            assert (into / name / file).read_bytes() == (whole / name / file).read_bytes()
    record = json.loads((into / "sweep.json").read_text())
    assert record["archived"]["cells"] == list(CELLS)
    assert not any(word.startswith("/") for word in record["command"].split())
    for name in CELLS:  # the run's command too; its config as the sweep's
        theirs, ours = (json.loads((f / name / "config.json").read_text()) for f in (whole, into))
        assert ours["config"] == theirs["config"] and ours["versions"] == theirs["versions"]
        assert any(w.startswith("/") for w in theirs["command"].split())
        assert not any(w.startswith("/") for w in ours["command"].split())
    assert record["grid"] == json.loads((whole / "sweep.json").read_text())["grid"]
    for folder, out in ((whole, tmp_path / "report-sweep"), (into, tmp_path / "report-archive")):
        assert main(["report", str(folder), "--out", str(out), "--reps", "200"]) == 0
    scores = [json.loads((tmp_path / f"report-{k}" / "scores.json").read_text())
              for k in ("sweep", "archive")]  # fmt: skip
    assert scores[0] == scores[1] and len(scores[0]) == 2
    capsys.readouterr()
    reusing = tmp_path / "reusing"
    assert main([*flags, "--out", str(reusing), "--reuse", str(into)]) == 0
    assert "2 done (skipped; 2 reused now), 0 to resume, 0 new" in capsys.readouterr().err
    assert main(["eval", str(into / CELLS[0]), "--episodes", "1"]) == 1
    assert "its policy was not kept (hoil archive --policies" in capsys.readouterr().err
    # With --policies the final policy comes too; archiving again changes nothing else.
    assert main(["archive", str(whole), "--into", str(into), "--policies"]) == 0
    policy = (into / CELLS[0] / "policy.zip").read_bytes()
    assert policy == (whole / CELLS[0] / "policy.zip").read_bytes()
    assert main(["eval", str(into / CELLS[0]), "--episodes", "1"]) == 0  # replayable
    assert json.loads((into / "sweep.json").read_text())["archived"]["cells"] == list(CELLS)


def test_archiving_leaves_out_unfinished_cells_and_refuses_other_runs(
    tiny, tmp_path: Path, capsys
) -> None:
    import shutil

    _, whole = tiny
    sweep = tmp_path / "sweep"
    shutil.copytree(whole, sweep)
    (sweep / CELLS[1] / "done.json").unlink()  # the second cell not finished
    into = tmp_path / "archive"
    assert main(["archive", str(sweep), "--into", str(into)]) == 0
    assert "1 finished cell(s) archived (" in capsys.readouterr().out
    assert (into / CELLS[0] / "done.json").exists() and not (into / CELLS[1]).exists()
    # The first cell's run edited (another seed): archiving it over the old record is refused.
    path = sweep / CELLS[0] / "config.json"
    record = json.loads(path.read_text())
    record["config"]["seed"] = 7
    path.write_text(json.dumps(record))
    for argv, fragment in (
        ([str(sweep), "--into", str(into)], "already holds an archived run of another config"),
        ([str(tmp_path), "--into", str(tmp_path / "x")], "not a sweep folder (no sweep.json)"),
        ([str(sweep), "--into", str(sweep / "inside")], "inside the sweep folder"),
    ):
        assert main(["archive", *argv]) == 1
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and fragment in err[0], err
    other = json.loads((into / "sweep.json").read_text())
    other["grid"]["seeds"] = [5]
    (into / "sweep.json").write_text(json.dumps(other))
    assert main(["archive", str(whole), "--into", str(into)]) == 1
    assert "holds the archive of another sweep" in capsys.readouterr().err
