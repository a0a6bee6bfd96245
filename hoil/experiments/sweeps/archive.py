"""A sweep's finished cells, less their checkpoints: small enough to commit, whole
enough to report and to reuse.

A sweep's run folders hold checkpoints (the learner, the discriminators, the
rollout state) that only a resume needs: megabytes per cell. A campaign of a few
hundred cells runs over many sessions on fresh machines, so what a session
finishes must outlive it in the repository. :func:`archive_sweep` copies each
done cell's record into another folder laid out as a sweep folder:

- ``config.json`` (the run config, versions, revision), ``metrics.csv`` (every
  evaluation), ``done.json`` (the summary, and what makes the cell *done*) and
  ``log.txt``;
- with ``policies=True`` also ``policy.zip`` and ``vecnormalize.pkl``, the final
  policy, so that ``hoil eval`` can replay and film it;
- ``sweep.json``: the source's, with an ``archived`` entry (the cells archived,
  when, what was left out).

The commands that ``sweep.json`` and each ``config.json`` record have their
absolute paths cut to their names, so that no machine's layout is committed.

``hoil report ARCHIVE`` reads it as it reads the sweep, and ``hoil sweep --reuse
ARCHIVE`` takes its cells as finished ones of the same config (checked field by
field, as for any source). Archiving again adds the cells finished since; a cell
already archived from a run of another config is refused, never overwritten.
"""

from __future__ import annotations

import json
import os
import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from hoil.errors import HoilError
from hoil.experiments.sweeps.cell import DONE, LOG, cell_state
from hoil.experiments.sweeps.reuse import recorded_config
from hoil.io import atomic_write_text

RECORD_FILES = ("config.json", "metrics.csv", DONE, LOG)
"""What every archived cell keeps: what ``hoil report`` and ``--reuse`` read."""
POLICY_FILES = ("policy.zip", "vecnormalize.pkl")
"""The final policy, kept with ``policies=True``."""


@dataclass
class ArchiveOutcome:
    """Cell names by what :func:`archive_sweep` did with them."""

    archived: list[str] = field(default_factory=list)
    unfinished: list[str] = field(default_factory=list)
    bytes_written: int = 0


def archive_sweep(
    sweep: Path,
    into: Path,
    policies: bool = False,
    log: Callable[[str], None] = lambda _: None,
) -> ArchiveOutcome:
    """Copy the done cells of the sweep folder ``sweep`` into ``into`` (see the module
    docstring); returns what was archived and what was not finished.

    Each cell is copied beside its place and renamed into it (an archived one moved
    aside first), so an interruption never leaves half a record in its place: the
    cell holds its old record, its new one, or none (a call again archives it).
    """
    sweep, into = Path(sweep), Path(into)
    record = _sweep_record(sweep)
    if into.resolve() == sweep.resolve() or sweep.resolve() in into.resolve().parents:
        raise HoilError(f"--into {into}: inside the sweep folder {sweep}; archive elsewhere")
    earlier = _earlier_archive(into)
    if earlier is not None and earlier.get("grid") != record.get("grid"):
        raise HoilError(f"{into}: holds the archive of another sweep; archive into another folder")
    files = RECORD_FILES + (POLICY_FILES if policies else ())
    outcome = ArchiveOutcome()
    for name in record["cells"]:
        source = sweep / name
        if cell_state(source) != "done":
            outcome.unfinished.append(name)
            continue
        target = into / name
        _check_same_run(source, target)
        partial = target.with_name(f".{target.name}.archiving")
        shutil.rmtree(partial, ignore_errors=True)
        partial.mkdir(parents=True)
        for file in files:
            if (source / file).is_file():
                _copy(source / file, partial / file)
                outcome.bytes_written += (partial / file).stat().st_size
        old = target.with_name(f".{target.name}.replaced")
        if target.exists():
            shutil.rmtree(old, ignore_errors=True)
            os.replace(target, old)
        os.replace(partial, target)
        shutil.rmtree(old, ignore_errors=True)
        outcome.archived.append(name)
        log(f"{name}: archived")
    done = set(outcome.archived) | set((earlier or {}).get("archived", {}).get("cells", []))
    archived = [name for name in record["cells"] if name in done]
    record["command"] = _without_paths(record.get("command", ""))
    record["archived"] = {
        "cells": archived,
        "kept": list(files),
        "left_out": "checkpoints, figures, SB3 logs" + ("" if policies else ", policies"),
        "date": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
    atomic_write_text(into / "sweep.json", json.dumps(record, indent=2))
    return outcome


def _copy(source: Path, target: Path) -> None:
    """Copy one file of a cell; a ``config.json``'s commands (the run's, each
    extension's) with their absolute paths cut (its run config, which ``--reuse``
    compares, stays as it is)."""
    if source.name != "config.json":
        shutil.copy2(source, target)
        return
    try:
        record = json.loads(source.read_text())
    except (OSError, ValueError) as err:
        raise HoilError(f"{source}: unreadable run config ({err})") from None
    if isinstance(record, dict):
        for entry in [record, *record.get("extended", [])]:
            if isinstance(entry, dict) and isinstance(entry.get("command"), str):
                entry["command"] = _without_paths(entry["command"])
    target.write_text(json.dumps(record, indent=2))


def _sweep_record(sweep: Path) -> dict:
    """The ``sweep.json`` of ``sweep``; one-line error if it is not a sweep folder."""
    path = sweep / "sweep.json"
    try:
        record = json.loads(path.read_text())
    except FileNotFoundError:
        raise HoilError(f"{sweep}: not a sweep folder (no sweep.json)") from None
    except (OSError, ValueError) as err:
        raise HoilError(f"{path}: unreadable sweep record ({err})") from None
    if not isinstance(record, dict) or not isinstance(record.get("cells"), list):
        raise HoilError(f"{path}: not a sweep record (no list of cells)")
    return record


def _earlier_archive(into: Path) -> dict | None:
    """The ``sweep.json`` an earlier call wrote into ``into`` (``None``: a new archive);
    one-line error if it is unreadable."""
    path = into / "sweep.json"
    if not path.exists():
        return None
    try:
        record = json.loads(path.read_text())
    except (OSError, ValueError) as err:
        raise HoilError(f"{path}: unreadable sweep record ({err})") from None
    if not isinstance(record, dict) or not isinstance(record.get("archived", {}), dict):
        raise HoilError(f"{path}: not a sweep record")
    return record


def _check_same_run(source: Path, target: Path) -> None:
    """One-line error if ``target`` holds an archived run of another config than
    ``source``'s (an archive folder reused for another sweep)."""
    if not (target / "config.json").exists():
        return
    if recorded_config(target) != recorded_config(source):
        raise HoilError(
            f"{target}: already holds an archived run of another config; "
            "archive into another folder"
        )


def _without_paths(command: str) -> str:
    """``command`` with each absolute path cut to its last part (``/x/y/hoil`` ->
    ``hoil``): a committed record names no machine's folders."""
    return " ".join(Path(word).name if word.startswith("/") else word for word in command.split())
