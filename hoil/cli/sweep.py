"""``hoil sweep``: a grid of runs (envs x methods x budgets x demos x seeds),
from one of the paper's presets, a grid file or the flags; run in parallel
(local workers or Ray) and resumable: run the same command again to go on.

    hoil sweep [--preset budget-study] [--scale smoke] [--config FILE] [--seeds 0 1] ...
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from hoil.cli.parsing import (
    RUN_SETTING_FLAGS,
    _positive_int,
    add_cache_flag,
    add_setting_flags,
    settings_from_flags,
)
from hoil.config import merged, parse_assignments
from hoil.errors import HoilError

_GRID_LISTS = ("envs", "methods", "budget_ratios", "demos", "seeds")
_GRID_VALUES = ("steps", "atari_steps", "protocol")


def register(commands: argparse._SubParsersAction) -> None:
    """Add ``hoil sweep`` to ``commands``."""
    sweep = commands.add_parser(
        "sweep",
        help="a grid of runs (envs x methods x budgets x demos x seeds): parallel, resumable",
    )
    from hoil.experiments.sweeps.presets import PRESETS, SCALES

    sweep.add_argument("--preset", choices=PRESETS, help="one of the paper's experiments")
    sweep.add_argument("--scale", choices=SCALES, help="of the preset (default: smoke)")
    sweep.add_argument("--config", type=Path, help="grid file (.json or .toml; keys as the flags)")
    axes = (
        ("envs", "split names"),
        ("methods", "method names"),
        ("budget-ratios", "queries per env step ('inf')"),
        ("demos", "numbers of expert trajectories"),
        ("seeds", "run seeds"),
    )
    for flag, what in axes:
        sweep.add_argument(f"--{flag}", nargs="+", metavar="V", help=f"{what} (or comma-separated)")
    sweep.add_argument("--steps", type=_positive_int, help="env steps per run")
    sweep.add_argument("--atari-steps", type=_positive_int, help="env steps of Atari runs")
    sweep.add_argument("--protocol", help="default or paper (the paper's experts, pi_1, reward)")
    add_setting_flags(sweep, RUN_SETTING_FLAGS)
    sweep.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                       help="any run setting for every cell, as for hoil train "
                       "(ppo.learning_rate=1e-4; repeatable; over a file's settings)")  # fmt: skip
    sweep.add_argument("--out", type=Path, help="sweep folder (default: the cache's sweeps/)")
    add_cache_flag(sweep)
    sweep.add_argument("--workers", type=_positive_int, help="local workers (default: cores)")
    sweep.add_argument("--backend", choices=["local", "ray"], default="local")
    sweep.add_argument("--address", help="Ray cluster address (default: start a local Ray)")
    sweep.add_argument("--cpus-per-task", type=_positive_int, default=1,
                       help="Ray num_cpus (and torch threads) per cell")  # fmt: skip
    sweep.add_argument("--reuse", action="append", type=Path, default=[], metavar="SWEEP_DIR",
                       help="copy the cells this sweep finished with the same config "
                       "instead of training them (repeatable)")  # fmt: skip
    sweep.add_argument("--extend", action="store_true",
                       help="the grid may ask for more steps than the folder's: finished "
                       "cells go on from their last checkpoint to them")  # fmt: skip
    sweep.add_argument("--dry-run", action="store_true", help="list the cells, run nothing")
    sweep.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                       help="progress bar (default: when stderr is a terminal)")  # fmt: skip
    sweep.set_defaults(func=_cmd_sweep)


def _cmd_sweep(args: argparse.Namespace) -> None:
    from hoil.algorithms.registry import validate_method_options
    from hoil.experiments.sweeps.presets import build_grid
    from hoil.experiments.sweeps.sweep import run_sweep
    from hoil.paths import cache_dir

    overrides: dict[str, Any] = {}
    for key in _GRID_LISTS:
        items = getattr(args, key)
        if items is not None:  # "--seeds 0 1" and "--seeds 0,1" alike
            overrides[key] = [part for item in items for part in item.split(",") if part]
    for key in _GRID_VALUES:
        if getattr(args, key) is not None:
            overrides[key] = getattr(args, key)
    # the setting flags, then --set, over the preset's and the file's settings
    settings = merged(settings_from_flags(args, RUN_SETTING_FLAGS),
                      parse_assignments(args.set, "--set"))  # fmt: skip
    if settings:
        overrides["settings"] = settings
    grid, label = build_grid(args.preset, args.scale, args.config, overrides)
    for method, options in grid.method_options.items():  # also those of methods not run
        try:
            validate_method_options(method, options)
        except HoilError as err:
            raise HoilError(f"method_options: {err}") from None
    out = args.out or cache_dir() / "sweeps" / label
    if args.dry_run:
        cells = grid.cells()
        for cell in cells:
            print(cell.name)
        print(f"{len(cells)} cells; sweep folder: {out}")
        return
    show = sys.stderr.isatty() if args.progress is None else args.progress
    outcome = run_sweep(grid, out, args.workers, args.backend, args.address, args.cpus_per_task,
                        progress=show, reuse=args.reuse, extend=args.extend)  # fmt: skip
    print(
        f"{out}: {outcome.total} cells: {len(outcome.skipped)} were done, "
        f"{len(outcome.finished)} finished now ({len(outcome.resumed)} resumed, "
        f"{len(outcome.reused)} reused), "
        f"{len(outcome.failed)} failed; next: hoil report {out}"
    )
    if outcome.failed:
        name, error = next(iter(outcome.failed.items()))
        raise HoilError(
            f"{len(outcome.failed)} cell(s) failed, first {name}: {error} "
            "(traceback in its error.txt; run the same command again to retry)"
        )
