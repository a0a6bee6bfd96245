"""A sweep: every cell of a grid as an ordinary run folder under one sweep folder.

Sweep folder::

    sweep.json        the grid, its cells, the command, versions (written atomically)
    .sweep.lock       held (flock, exclusive) while a sweep runs here
    Hopper-v5/iwre/b0.25/demos20/seed0/   one run folder per cell (see
                      :mod:`hoil.experiments.run`), plus done.json and log.txt

Running the same command again continues a sweep: done cells are skipped (each
checked to be a run of its cell's config), started ones resume from their last
checkpoint (a run resumes to the same numbers, so a killed sweep ends with the
metrics of an uninterrupted one), new ones start. A second sweep on a folder whose
lock is held is refused. ``extend`` (``hoil sweep --extend``) lets the grid ask for
more steps than the folder's: its finished cells resume from their last checkpoint
to the new steps (:meth:`~hoil.experiments.run.Run.train` records the extension in
each run's config.json), as a curve still rising asks.

The datasets every cell needs are made before any worker starts, one at a time,
so that parallel workers never write one dataset folder at once. ``reuse``
folders (``--reuse``) lend their finished cells of the same config
(:mod:`hoil.experiments.sweeps.reuse`).
"""

from __future__ import annotations

import fcntl
import json
import math
import os
import sys
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hoil.errors import HoilError
from hoil.experiments.sweeps.cell import DONE, cell_state
from hoil.experiments.sweeps.grid import Cell, SweepGrid
from hoil.io import atomic_write_text
from hoil.versions import versions

STEP_KEYS = frozenset({"steps", "atari_steps"})
"""The grid's keys that ``extend`` lets differ from a folder's sweep.json."""

LOCK_NAME = ".sweep.lock"


class SweepLock:
    """An exclusive, non-blocking ``flock`` on the sweep folder's lock file.

    The kernel drops it when the holder dies (even of SIGKILL), so a killed
    sweep never leaves a stale lock behind.
    """

    def __init__(self, folder: Path) -> None:
        self.path = Path(folder) / LOCK_NAME
        self._handle: Any = None

    def __enter__(self) -> SweepLock:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        handle = open(self.path, "a+")  # held until __exit__
        try:
            fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.seek(0)
            holder = handle.read().strip() or "another process"
            handle.close()
            raise HoilError(
                f"{self.path.parent}: another sweep ({holder}) is running in this folder; "
                "wait for it to end or use another --out"
            ) from None
        handle.truncate(0)
        handle.write(f"pid {os.getpid()}")
        handle.flush()
        self._handle = handle
        return self

    def __exit__(self, *exc: object) -> None:
        self._handle.close()  # releases the lock
        self._handle = None


@dataclass
class SweepOutcome:
    """What a sweep call did: cell names by what happened to them."""

    total: int
    skipped: list[str] = field(default_factory=list)
    reused: dict[str, str] = field(default_factory=dict)
    """Cells copied from another sweep (``--reuse``) this call: name -> source folder."""
    resumed: list[str] = field(default_factory=list)
    extended: list[str] = field(default_factory=list)
    """Finished cells resumed to the grid's larger steps (``extend``), also in resumed."""
    finished: list[str] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)


def _record(
    folder: Path,
    grid: SweepGrid,
    cells: list[Cell],
    backend: str,
    reused: dict[str, str] | None = None,
    extend: bool = False,
) -> None:
    """Write ``sweep.json``; refuse a folder that holds a sweep of another grid (but
    for its steps, with ``extend``: each such call joins the record's ``extended``).

    ``reused`` (cell name -> source folder) joins the record's ``reused`` map, which
    keeps the cells reused by earlier calls too.
    """
    path = folder / "sweep.json"
    mine = grid.to_dict()
    earlier: dict[str, str] = {}
    extensions: list[dict[str, Any]] = []
    if path.exists():
        try:
            previous = json.loads(path.read_text())
            theirs = previous["grid"]
            earlier = dict(previous.get("reused", {}))
            extensions = list(previous.get("extended", []))
        except (OSError, ValueError, KeyError, TypeError) as err:
            raise HoilError(f"{path}: unreadable sweep record ({err})") from None
        changed = sorted(k for k in mine if theirs.get(k) != json.loads(json.dumps(mine[k])))
        steps_only = bool(changed) and set(changed) <= STEP_KEYS
        if changed and not (extend and steps_only):
            hint = " (--extend continues its cells to more steps)" if steps_only else ""
            raise HoilError(
                f"{folder}: holds a sweep of another grid ({', '.join(changed)}){hint}; "
                "use another --out or the same settings"
            )
        if changed:
            extensions.append({
                "from": {key: theirs.get(key) for key in changed},
                "to": {key: mine[key] for key in changed},
                "date": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            })  # fmt: skip
    record = {
        "grid": mine,
        "cells": [cell.name for cell in cells],
        "command": " ".join(sys.argv),
        "backend": backend,
        "reused": {**earlier, **(reused or {})},
        **({"extended": extensions} if extensions else {}),
        "versions": versions(),
        "updated": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
    atomic_write_text(path, json.dumps(record, indent=2))


def prepare_datasets(cells: list[Cell], log: Callable[[str], None]) -> None:
    """Make (or verify) each distinct dataset of the cells, one after another."""
    from hoil.data.datasets import (
        evolving_policy,
        load_demonstrations,
        load_evolving,
        load_reference,
    )

    wanted: dict[tuple, Callable[[], Any]] = {}
    for cell in cells:
        c, d = cell.config, cell.config.data
        wanted[("demos", c.env, d.demos, c.seed, d.expert, d.sampled_actions)] = lambda c=c, d=d: (
            load_demonstrations(c.env, d.demos, c.seed, d.expert, sampled=d.sampled_actions)
        )
        pi1 = evolving_policy(d.pi1, d.expert)
        wanted[("evolving", c.env, d.evolving, c.seed, pi1, d.sampled_actions)] = (
            lambda c=c, d=d, p=pi1: load_evolving(
                c.env, d.evolving, c.seed, p, sampled=d.sampled_actions
            )
        )
        if d.reference:
            wanted[("reference", c.env, d.reference, c.seed)] = lambda c=c, d=d: load_reference(
                c.env, d.reference, c.seed
            )
    for load in wanted.values():
        load()
    log(f"datasets ready: {len(wanted)}")


class _Progress:
    """done/total and an ETA from this call's pace (a tqdm bar on a terminal)."""

    def __init__(self, total: int, done: int, bar: bool, log: Callable[[str], None]) -> None:
        self.total, self.done, self.started_with = total, done, done
        self.started = time.monotonic()
        self.log = log
        self.bar = None
        if bar:
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=done, unit="cell", desc="sweep",
                            dynamic_ncols=True)  # fmt: skip

    def eta(self) -> str:
        ran = self.done - self.started_with
        if ran == 0:
            return "?"
        seconds = (time.monotonic() - self.started) / ran * (self.total - self.done)
        return f"{seconds / 60:.1f} min" if seconds >= 60 else f"{seconds:.0f} s"

    def step(self, message: str) -> None:
        self.done += 1
        line = f"[{self.done}/{self.total}] {message}  (ETA {self.eta()})"
        if self.bar is not None:
            self.bar.update(1)
            self.bar.write(line, file=sys.stderr)
        else:
            self.log(line)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _summary_text(summary: dict[str, Any]) -> str:
    text = f"step {summary['step']:,.0f}, return {summary['eval/return_mean']:.1f}"
    score = summary.get("eval/normalised")
    if score is not None and not math.isnan(score):
        text += f" ({score:.2f} normalised)"
    return text


def run_sweep(
    grid: SweepGrid,
    folder: Path,
    workers: int | None = None,
    backend: str = "local",
    address: str | None = None,
    cpus_per_task: int = 1,
    progress: bool = False,
    log: Callable[[str], None] | None = None,
    reuse: list[Path] | None = None,
    extend: bool = False,
) -> SweepOutcome:
    """Run (or continue) the sweep of ``grid`` in ``folder``; see the module docstring.

    Cells that fail are reported in the outcome (their traceback in the cell's
    ``error.txt``) while the other cells go on. ``reuse``: sweep folders whose finished
    cells of the same config are copied instead of trained. ``extend``: the grid may
    ask for more steps than the folder's; finished cells are continued to them.
    """
    from hoil.experiments.sweeps.backends import run_local, run_ray
    from hoil.experiments.sweeps.reuse import (
        check_done_cell,
        check_sources,
        extends,
        reuse_cells,
    )

    def say(message: str) -> None:
        (log or (lambda m: print(m, file=sys.stderr, flush=True)))(message)

    folder = Path(folder)
    cells = grid.cells()
    sources = check_sources(reuse or [])
    with SweepLock(folder):
        reopened = [  # checked, every one, before anything is written
            cell for cell in cells
            if extend and cell_state(folder / cell.name) == "done"
            and extends(cell, folder / cell.name)
        ]  # fmt: skip
        _record(folder, grid, cells, backend, extend=extend)
        for cell in reopened:  # resumed from its last checkpoint to the grid's steps
            (folder / cell.name / DONE).unlink()
        outcome = SweepOutcome(total=len(cells), extended=[cell.name for cell in reopened])
        outcome.reused = reuse_cells(cells, folder, sources, say)
        if outcome.reused:
            _record(folder, grid, cells, backend, outcome.reused)
        tasks = []
        for cell in cells:
            state = cell_state(folder / cell.name)
            if state == "done":
                check_done_cell(cell, folder / cell.name)
                outcome.skipped.append(cell.name)
                continue
            if state == "started":
                outcome.resumed.append(cell.name)
            tasks.append((cell.name, cell.config.to_dict(), str(folder / cell.name)))
        say(
            f"{folder}: {len(cells)} cells: {len(outcome.skipped)} done (skipped"
            + (f"; {len(outcome.reused)} reused now" if outcome.reused else "")
            + f"), {len(outcome.resumed)} to resume"
            + (f" ({len(outcome.extended)} extended)" if outcome.extended else "")
            + f", {len(tasks) - len(outcome.resumed)} new"
        )
        if not tasks:
            return outcome
        prepare_datasets([c for c in cells if c.name in {t[0] for t in tasks}], say)
        bar = _Progress(len(cells), len(outcome.skipped), progress, say)

        def on_done(name: str, summary: dict[str, Any] | None, error: BaseException | None) -> None:
            if error is None:
                assert summary is not None
                outcome.finished.append(name)
                (folder / name / "error.txt").unlink(missing_ok=True)  # of an earlier try
                bar.step(f"{name}: {_summary_text(summary)}")
                return
            outcome.failed[name] = f"{type(error).__name__}: {error}"
            trace = "".join(traceback.format_exception(error))
            atomic_write_text(folder / name / "error.txt", trace)
            bar.step(f"{name}: FAILED: {outcome.failed[name]}")

        try:
            if backend == "local":
                run_local(tasks, on_done, min(workers or os.cpu_count() or 1, len(tasks)))
            elif backend == "ray":
                run_ray(tasks, on_done, address, cpus_per_task)
            else:
                raise HoilError(f"unknown backend {backend!r}; known: local, ray")
        finally:
            bar.close()
    return outcome
