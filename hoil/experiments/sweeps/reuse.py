"""Finished cells shared between sweeps: copied, not trained again, when the config agrees.

A budget study shares its budget-0.25 cells with the method comparison, and the
comparison on five splits shares its Hopper cells with the Hopper comparison: at
13-20 minutes per 1M-step cell on 2 cores, training them twice costs hours.
``hoil sweep --reuse OTHER_SWEEP`` copies a cell that ``OTHER_SWEEP`` finished into
the new sweep when its run config is the very config of the new cell (every field,
the steps included, after both are read through :class:`RunConfig`, so that a field
added since with its default agrees).

What a config cannot say is the code that ran it: a method's defaults belong to
the revision. The copy keeps its own ``config.json`` (versions, hoil revision), so
``hoil report`` and ``scores.json`` list the revision that trained each row, and
``sweep.json`` records where every reused cell came from. The pinned-metrics tests
are what hold a method's defaults still between revisions.

A done cell whose config is not the grid's (copied in by hand, or left by an edited
run) is refused: a sweep never reports a run it did not ask for.
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Callable, Iterable
from dataclasses import replace
from pathlib import Path
from typing import Any

from hoil.errors import HoilError
from hoil.experiments.sweeps.cell import cell_state
from hoil.experiments.sweeps.grid import Cell


def recorded_config(run_dir: Path) -> dict[str, Any] | None:
    """The run config of ``run_dir/config.json`` as :class:`RunConfig` writes it (defaults
    of later fields filled in); ``None`` if the file is missing or unreadable."""
    from hoil.experiments.run.config import with_later_defaults

    try:
        return with_later_defaults(
            json.loads((Path(run_dir) / "config.json").read_text())["config"]
        )
    except (OSError, UnicodeError, ValueError, KeyError, TypeError, HoilError):
        return None


def config_differences(cell: Cell, run_dir: Path) -> list[str] | None:
    """The config fields in which the run of ``run_dir`` differs from ``cell``'s (dotted
    names; empty when they agree); ``None`` when the folder has no readable config."""
    from hoil.experiments.run.config import as_recorded, changed_fields

    theirs = recorded_config(run_dir)
    if theirs is None:
        return None
    return changed_fields(as_recorded(cell.config), theirs)


def check_done_cell(cell: Cell, run_dir: Path) -> None:
    """One-line error if the finished run in ``run_dir`` is not a run of ``cell``'s config."""
    changed = config_differences(cell, run_dir)
    if changed is None:
        raise HoilError(f"{run_dir}: finished, but its config.json is missing or unreadable")
    if changed:
        raise HoilError(
            f"{run_dir}: holds a finished run of another config ({', '.join(changed)}); "
            "move it away or use another --out"
        )


def extends(cell: Cell, run_dir: Path) -> bool:
    """Whether ``cell`` extends the finished run of ``run_dir``: their configs differ
    in ``schedule.steps`` alone. One-line error where the cell trains fewer segments
    (a run is extended, never cut: steps that round to the run's segments are no cut,
    as the run itself judges on resuming) or the run kept no checkpoint to go on from
    (an archived or reused copy)."""
    if config_differences(cell, run_dir) != ["schedule.steps"]:
        return False
    recorded = recorded_config(run_dir)
    assert recorded is not None  # config_differences read it
    theirs = recorded["schedule"]["steps"]
    trained = replace(cell.config, schedule=replace(cell.config.schedule, steps=theirs))
    if cell.config.segments[1] < trained.segments[1]:
        segment, segments = trained.segments
        raise HoilError(
            f"{run_dir}: finished at schedule.steps {theirs:,} ({segments * segment:,} "
            f"trained); the grid's {cell.config.schedule.steps:,} would cut it (a run is "
            "extended, never cut)"
        )
    if not (Path(run_dir) / "checkpoint" / "state.json").exists():
        raise HoilError(
            f"{run_dir}: finished without a checkpoint to go on from (an archived or "
            "reused copy), so it cannot be extended; train it in another --out"
        )
    return True


def check_sources(sources: Iterable[Path]) -> list[Path]:
    """The ``--reuse`` folders, each a sweep folder (with ``sweep.json``); one-line error
    otherwise."""
    checked = []
    for source in sources:
        source = Path(source)
        if not (source / "sweep.json").is_file():
            raise HoilError(f"--reuse {source}: not a sweep folder (no sweep.json)")
        checked.append(source)
    return checked


def reuse_cells(
    cells: Iterable[Cell],
    folder: Path,
    sources: Iterable[Path],
    log: Callable[[str], None] = lambda _: None,
) -> dict[str, str]:
    """Copy into ``folder`` each cell not yet begun there that one of ``sources`` has
    finished with the same config; returns ``{cell name: source folder}``.

    The copy is made beside its place and renamed into it, so an interruption leaves
    either no cell or a whole one (a half copy has no ``done.json`` and is ignored).
    """
    sources = list(sources)
    reused: dict[str, str] = {}
    for cell in cells:
        target = Path(folder) / cell.name
        if cell_state(target) != "new" or target.exists():
            continue
        for source in sources:
            candidate = source / cell.name
            if cell_state(candidate) != "done" or config_differences(cell, candidate) != []:
                continue
            partial = target.with_name(f".{target.name}.reusing")
            shutil.rmtree(partial, ignore_errors=True)
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copytree(candidate, partial, ignore=shutil.ignore_patterns(".run.lock"))
            os.replace(partial, target)
            reused[cell.name] = str(source)
            log(f"{cell.name}: reused from {source} ({_revision(candidate)})")
            break
    return reused


def _revision(run_dir: Path) -> str:
    """``hoil abc1234``: the revision that trained the run, as its config.json records it."""
    try:
        revision = json.loads((run_dir / "config.json").read_text())["versions"]["hoil_revision"]
    except (OSError, ValueError, KeyError, TypeError):
        revision = None
    return f"hoil {revision[:7]}" if isinstance(revision, str) else "revision not recorded"
