"""Many run folders read back: :func:`collect_runs` reads every run folder under a root.

A run folder (see :mod:`hoil.experiments.run`) holds ``config.json`` and
``metrics.csv``. Runs that differ only in their seed form a *cell group*:
:func:`group_by` keys them by (env, method, budget ratio), or also by the number
of demonstrations (a sweep's axes). A malformed run folder is a one-line error
naming the file.
"""

from __future__ import annotations

import csv
import json
import math
import statistics
from collections import defaultdict
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hoil.errors import HoilError

HON_REGIONS = ("H", "O", "N")


def budget_label(budget: float) -> str:
    """A budget ratio as tables and figures write it (``0.25``, ``inf``)."""
    return "inf" if math.isinf(budget) else f"{budget:g}"


@dataclass(frozen=True)
class RunResult:
    """One run folder's config and metric rows."""

    folder: Path
    config: dict[str, Any]
    rows: list[dict[str, float]]
    revision: str | None = None
    """The hoil revision that trained it (``config.json``'s versions)."""

    @property
    def group(self) -> tuple[str, str, float]:
        """(env, method, budget ratio): runs differing only in seed share a group."""
        return self.config["env"], self.config["method"], float(self.config["budget_ratio"])

    @property
    def cell(self) -> tuple[str, str, float, int]:
        """(env, method, budget ratio, demonstrations): a sweep cell less its seed."""
        return (*self.group, int(self.setting("data.demos") or 0))

    @property
    def finished(self) -> bool:
        """Trained to its steps; an offline method (bc) evaluates once, at step 0."""
        from hoil.algorithms.registry import METHODS, make_method

        method = self.config["method"]
        offline = method in METHODS and make_method(method).offline
        steps = self.setting("schedule.steps")
        return bool(self.rows) and (offline or self.rows[-1]["step"] >= steps)

    def setting(self, key: str) -> Any:
        """A run setting by its ``--set`` key (``data.demos``); ``None`` if not recorded."""
        return config_value(self.config, key)

    def final(self, key: str = "eval/normalised") -> float:
        return self.rows[-1][key] if self.rows else math.nan


LATE_EVALUATIONS = 5
"""How many of a run's last evaluations :func:`late_and_peak` averages."""


def late_and_peak(run: RunResult, key: str = "eval/normalised") -> tuple[float, float]:
    """The mean of ``key`` over the run's last :data:`LATE_EVALUATIONS` evaluations and
    its highest value over the run (``nan`` where never logged): the final
    evaluation beside what the run reached and what it kept, so that a run that
    collapsed at the end, or whose final episodes were lucky, shows."""
    values = [row[key] for row in run.rows if not math.isnan(row.get(key, math.nan))]
    if not values:
        return math.nan, math.nan
    return statistics.fmean(values[-LATE_EVALUATIONS:]), max(values)


SCORES = {
    "final": "the final evaluation",
    f"last{LATE_EVALUATIONS}": f"the mean of the last {LATE_EVALUATIONS} evaluations",
}
"""The scores a report can rank runs by (``hoil report --score``), and what each is.
``final`` is the paper's measure. One evaluation of a few episodes at one step is
noisy: between neighbouring budgets, three runs a side ranked by it cannot tell
which is higher (Walker2d's IWRE at budgets 0.01 and 0.03). The mean of a run's
last evaluations averages that noise away, at the price of weighing in where the
run stood a little before the end."""


def check_score(score: str) -> None:
    """A one-line :class:`HoilError` unless ``score`` is one of :data:`SCORES`."""
    if score not in SCORES:
        raise HoilError(f"unknown score {score!r}; known: {', '.join(SCORES)}")


def run_score(run: RunResult, key: str = "eval/normalised", score: str = "final") -> float:
    """A run's ``score`` of ``key`` (one of :data:`SCORES`): its final evaluation's
    value, or the mean of its last :data:`LATE_EVALUATIONS`; ``nan`` where never
    logged."""
    check_score(score)
    if score == "final":
        return run.rows[-1].get(key, math.nan) if run.rows else math.nan
    return late_and_peak(run, key)[0]


def collect_runs(root: Path, finished_only: bool = True) -> list[RunResult]:
    """Every run folder under ``root`` (any depth), sorted by folder name.

    A malformed run folder (a ``config.json`` that is not a run's, a ``metrics.csv``
    with a non-numeric cell or without the columns a report reads) is a one-line
    :class:`HoilError` naming the file, not a run left out: a report that silently
    dropped a cell would pool fewer seeds than the sweep ran, and say nothing.

    Hidden folders (a name starting with ``.``) are not read: they are copies on their
    way in or out (``--reuse``'s and ``hoil archive``'s, left by an interruption),
    which would count a run twice."""
    results = []
    for config_path in sorted(Path(root).rglob("config.json")):
        folder = config_path.parent
        if not (folder / "metrics.csv").exists() or _hidden(folder, Path(root)):
            continue
        config, revision = _read_config(config_path)
        result = RunResult(folder, config, _read_metrics(folder / "metrics.csv"), revision)
        if result.finished or not finished_only:
            results.append(result)
    return results


def _hidden(folder: Path, root: Path) -> bool:
    """Whether a part of ``folder`` below ``root`` is a hidden name (``.x.reusing``)."""
    return any(part.startswith(".") for part in folder.relative_to(root).parts)


_CONFIG_TYPES: dict[str, tuple[tuple[type, ...], str]] = {
    "env": ((str,), "a split name"), "method": ((str,), "a method name"),
    "budget_ratio": ((int, float, str), "a number >= 0 or 'inf'"),
    "seed": ((int,), "an integer"), "schedule.steps": ((int, float), "a number"),
    "data.demos": ((int,), "an integer"),
}  # fmt: skip
"""The run config's keys a report reads, and their JSON types (``data.demos`` optional)."""
METRIC_COLUMNS = ("step", "eval/return_mean")
"""The columns every ``metrics.csv`` a report reads must have."""


def config_value(config: dict[str, Any], key: str) -> Any:
    """``config``'s value at the dotted ``key`` (``data.demos``), ``None`` if absent.
    A config.json from before the settings were grouped has it at the top level."""
    node: Any = config
    for part in key.split("."):
        if not isinstance(node, dict) or part not in node:
            return config.get(key.rpartition(".")[2])
        node = node[part]
    return node


def _read_config(path: Path) -> tuple[dict[str, Any], str | None]:
    """The ``config`` object of a run's ``config.json``, the keys a report reads checked,
    and the hoil revision it records."""
    fix = "fix or remove that run folder"
    try:
        record = json.loads(path.read_text())
    except (OSError, ValueError) as err:  # UnicodeDecodeError is a ValueError
        raise HoilError(f"{path}: not a run config ({err}); {fix}") from None
    config = record.get("config") if isinstance(record, dict) else None
    if not isinstance(config, dict):
        raise HoilError(f"{path}: not a run config (no 'config' object); {fix}")
    for key, (types, what) in _CONFIG_TYPES.items():
        value = config_value(config, key)
        if key == "data.demos" and value is None:
            continue
        ok = not isinstance(value, bool) and isinstance(value, types) and value != ""
        if ok and key == "budget_ratio":
            try:
                ok = float(value) >= 0  # False for nan
            except ValueError:
                ok = False
        if not ok:
            raise HoilError(
                f"{path}: config.{key} should be {what}, got {json.dumps(value)[:40]}; {fix}"
            )
    versions = record.get("versions")
    revision = versions.get("hoil_revision") if isinstance(versions, dict) else None
    return config, revision if isinstance(revision, str) else None


def _read_metrics(path: Path) -> list[dict[str, float]]:
    """The rows of a ``metrics.csv``, values as floats (empty cells: ``nan``); one-line
    errors naming the file for a cell that is not a number, a ragged row or a missing
    column."""
    fix = "fix or remove that run folder"
    try:
        with open(path, newline="") as handle:
            lines = list(csv.reader(handle))
    except (OSError, ValueError, csv.Error) as err:
        raise HoilError(f"{path}: unreadable metrics ({err}); {fix}") from None
    if not lines:
        return []  # written before a first evaluation: an unfinished run
    header, *body = lines
    missing = [c for c in METRIC_COLUMNS if c not in header]
    if missing:
        raise HoilError(f"{path}: no {', '.join(missing)} column; {fix}")
    if len(set(header)) != len(header) or "" in header:
        raise HoilError(f"{path}: a column name is empty or repeated; {fix}")
    rows = []
    hon = [f"hon/{what}_{region}" for what in ("accuracy", "percentage") for region in HON_REGIONS]
    if any(c.startswith("hon/") for c in header) and not set(hon) <= set(header):
        raise HoilError(f"{path}: H/O/N columns, but not all of {', '.join(hon)}; {fix}")
    for number, cells in enumerate(body, start=2):
        if not cells:
            continue  # a blank line
        if len(cells) != len(header):
            raise HoilError(
                f"{path}: line {number} has {len(cells)} cells, the header {len(header)}; {fix}"
            )
        row = {}
        for column, cell in zip(header, cells, strict=True):
            try:
                row[column] = float(cell) if cell != "" else math.nan
            except ValueError:
                raise HoilError(
                    f"{path}: line {number}, column {column}: {cell[:40]!r} is not a number; {fix}"
                ) from None
        rows.append(row)
    return rows


def group_by(results: Iterable[RunResult], by: str = "cell") -> dict[Any, list[RunResult]]:
    """Runs grouped by their ``cell`` (env, method, budget, demonstrations) or their
    ``group`` (the same less the demonstrations), in key order, each sorted by seed."""
    groups: dict[Any, list[RunResult]] = defaultdict(list)
    for result in results:
        groups[getattr(result, by)].append(result)
    return {k: sorted(v, key=lambda r: r.config["seed"]) for k, v in sorted(groups.items())}
