"""Every method's short run, pinned to the last digit on the machine that recorded it.

A restructure of the algorithms must not move a number: this test replays a
short Hopper run of every registered method and compares its ``metrics.csv``
(all but the wall-time columns) with the rows in ``tests/pinned/metrics.json``,
recorded before the restructure (the pinned columns: a column added later moves
no pinned number).

Exactness is a same-machine promise (same CPU, thread count and package
versions): on another machine floating point differs and Hopper amplifies it,
so there the test is skipped with the reason, never loosened into a tolerance
that a chaotic env would make meaningless. The file keeps the pins of each machine
it was pinned on (its CPU model, thread count and versions), and a run compares
with the pins of its own. To pin on a new machine (before a restructure, on the
code before it): ``HOIL_REPIN=1 python -m pytest tests/test_pinned_metrics.py``;
that adds this machine's pins and leaves the others'.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
import torch

from hoil.algorithms.registry import METHODS
from hoil.experiments.run import Run
from hoil.testing import metric_rows_without_wall_time, random_zoo_policy, tiny_run_config
from hoil.versions import cpu_model, versions

PINS = Path(__file__).parent / "pinned" / "metrics.json"
PACKAGES = ("python", "torch", "numpy", "mujoco", "gymnasium", "stable_baselines3")
W = {"weighting": {"pretrain_steps": 20}}
OPTIONS = {
    "gail": {"update_every": 1},
    "gail-homogeneous": {"update_every": 1},
    "iw": W,
    "gail-rand": W,
    "iw-rand": W,
    "iwre": {**W, "rejection_pretrain_steps": 20, "bc_steps": 20, "buffer_size": 200},
    "iwre-fill": {**W, "rejection_pretrain_steps": 20, "bc_steps": 20, "buffer_size": 200},
    "bc": {**W, "steps": 50},
    "lbc": {"teacher_steps": 20, "student_steps": 5},
    "ppo-l": {},
    "tpil": {"pretrain_steps": 20},
    "gama": {"pretrain_steps": 20},
}


def fingerprint() -> dict[str, object]:
    """What must match for the pins to repeat exactly."""
    found = versions()
    return {
        "cpu": cpu_model(),
        "torch_threads": torch.get_num_threads(),
        "OPENBLAS_CORETYPE": os.environ.get("OPENBLAS_CORETYPE"),
        **{k: found.get(k) for k in PACKAGES},
    }


def short_run(method: str, root: Path, monkeypatch: pytest.MonkeyPatch) -> list[dict[str, str]]:
    """Two 512-step segments of ``method`` on Hopper (``Hopper.full`` for the homogeneous
    GAIL), random zoo policies as expert and pi_1; its metric rows without time columns."""
    monkeypatch.setenv("HOIL_CACHE", str(root))
    env = "Hopper.full-v5" if method == "gail-homogeneous" else "Hopper-v5"
    expert, pi1 = root / "expert.npz", root / "pi1.npz"
    random_zoo_policy(env, "state", seed=1).save(expert)
    random_zoo_policy(env, "state", seed=2).save(pi1)
    budget = float("inf") if method == "lbc" else 0.25
    config = tiny_run_config(method, expert, pi1, env=env, budget_ratio=budget,
                             method_options=OPTIONS[method], eval_max_steps=100)  # fmt: skip
    Run(config, root / "run", log=lambda _: None).train()
    rows = metric_rows_without_wall_time(root / "run")
    return [{k: v for k, v in row.items() if not k.startswith("time/")} for row in rows]


def test_every_method_is_pinned() -> None:
    assert set(OPTIONS) == set(METHODS)


def read_pins() -> list[dict]:
    """The pinned machines: ``[{"fingerprint": ..., "runs": {method: rows}}, ...]`` (a
    file of one machine, as written before several were kept, reads as a list of one)."""
    if not PINS.exists():
        return []
    pins = json.loads(PINS.read_text())
    return pins.get("machines", [pins])


@pytest.mark.slow
@pytest.mark.parametrize("method", sorted(OPTIONS))
def test_short_runs_repeat_the_pinned_metrics(
    method: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    machines = read_pins()
    if os.environ.get("HOIL_REPIN") == "1":
        rows = short_run(method, tmp_path, monkeypatch)
        mine = fingerprint()
        entry = next((m for m in machines if m["fingerprint"] == mine), None)
        if entry is None:
            entry = {"fingerprint": mine, "runs": {}}
            machines.append(entry)
        entry["runs"][method] = rows
        PINS.parent.mkdir(exist_ok=True)
        PINS.write_text(json.dumps({"machines": machines}, indent=1, sort_keys=True) + "\n")
        return
    # Under the pinned thread count, whatever an earlier test in this process set.
    threads = torch.get_num_threads()
    try:
        for entry in machines:
            torch.set_num_threads(entry["fingerprint"].get("torch_threads") or threads)
            if entry["fingerprint"] == fingerprint() and method in entry["runs"]:
                pinned = entry["runs"][method]
                rows = short_run(method, tmp_path, monkeypatch)
                assert len(rows) == len(pinned)
                # a column added since the pins (policy/entropy) moves no pinned number
                mine = [{k: row.get(k) for k in pin} for row, pin in zip(rows, pinned, strict=True)]
                assert mine == pinned
                return
        pinned = [m["fingerprint"] for m in machines]
        pytest.skip(f"pinned on other machines or versions ({pinned}): exact repeats are a "
                    "same-machine promise; pin this one: HOIL_REPIN=1")  # fmt: skip
    finally:
        torch.set_num_threads(threads)
