"""Results of many run folders side by side: tables, figures and a sweep's report.

A run folder (see :mod:`hoil.experiments.run`) holds ``config.json`` and
``metrics.csv``; :func:`collect_runs` reads every one under a root. Runs that
differ only in their seed form a *cell group*: :func:`group_by` keys them by
(env, method, budget ratio), or also by the number of
demonstrations (a sweep's axes). :func:`write_report` writes a sweep's
figures and ``report.md``, whose score table gives the interquartile mean of
the final normalised scores with 95% stratified bootstrap confidence intervals,
computed by ``rliable`` (runs resampled within each env).
"""

from __future__ import annotations

import csv
import itertools
import json
import math
import statistics
import warnings
from collections import defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hoil.errors import HoilError
from hoil.experiments.plots import new_figure, save_figure
from hoil.io import atomic_write_text


@dataclass(frozen=True)
class RunResult:
    """One run folder's config and metric rows."""

    folder: Path
    config: dict[str, Any]
    rows: list[dict[str, float]]

    @property
    def group(self) -> tuple[str, str, float]:
        """(env, method, budget ratio): runs differing only in seed share a group."""
        return self.config["env"], self.config["method"], float(self.config["budget_ratio"])

    @property
    def cell(self) -> tuple[str, str, float, int]:
        """(env, method, budget ratio, demonstrations): a sweep cell less its seed."""
        return (*self.group, int(self.config.get("demos", 0)))

    @property
    def finished(self) -> bool:
        """Trained to its steps; an offline method (bc) evaluates once, at step 0."""
        from hoil.algorithms.registry import METHODS, make_method

        method = self.config["method"]
        offline = method in METHODS and make_method(method).offline
        return bool(self.rows) and (offline or self.rows[-1]["step"] >= self.config["steps"])

    def final(self, key: str = "eval/normalised") -> float:
        return self.rows[-1][key] if self.rows else math.nan


def collect_runs(root: Path, finished_only: bool = True) -> list[RunResult]:
    """Every run folder under ``root`` (any depth), sorted by folder name.

    A malformed run folder (a ``config.json`` that is not a run's, a ``metrics.csv``
    with a non-numeric cell or without the columns a report reads) is a one-line
    :class:`HoilError` naming the file, not a run left out: a report that silently
    dropped a cell would pool fewer seeds than the sweep ran, and say nothing."""
    results = []
    for config_path in sorted(Path(root).rglob("config.json")):
        folder = config_path.parent
        if not (folder / "metrics.csv").exists():
            continue
        result = RunResult(folder, _read_config(config_path), _read_metrics(folder / "metrics.csv"))
        if result.finished or not finished_only:
            results.append(result)
    return results


_CONFIG_TYPES: dict[str, tuple[tuple[type, ...], str]] = {
    "env": ((str,), "a split name"), "method": ((str,), "a method name"),
    "budget_ratio": ((int, float, str), "a number >= 0 or 'inf'"),
    "seed": ((int,), "an integer"), "steps": ((int, float), "a number"),
    "demos": ((int,), "an integer"),
}  # fmt: skip
"""The run config's keys a report reads, and their JSON types (``demos`` optional)."""
METRIC_COLUMNS = ("step", "eval/return_mean")
"""The columns every ``metrics.csv`` a report reads must have."""


def _read_config(path: Path) -> dict[str, Any]:
    """The ``config`` object of a run's ``config.json``, the keys a report reads checked."""
    fix = "fix or remove that run folder"
    try:
        record = json.loads(path.read_text())
    except (OSError, ValueError) as err:  # UnicodeDecodeError is a ValueError
        raise HoilError(f"{path}: not a run config ({err}); {fix}") from None
    config = record.get("config") if isinstance(record, dict) else None
    if not isinstance(config, dict):
        raise HoilError(f"{path}: not a run config (no 'config' object); {fix}")
    for key, (types, what) in _CONFIG_TYPES.items():
        value = config.get(key)
        if key == "demos" and value is None:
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
    return config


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


def final_scores_markdown(
    results: Sequence[RunResult], order: Sequence[str] = (), key: str = "eval/normalised"
) -> str:
    """A markdown table: per (env, method, budget), the final ``key`` of each seed,
    their mean and their spread (min to max), the final return's mean, the queries
    used and the wall time. Methods appear in ``order`` first."""
    lines = [
        "| env | method | budget | seeds | final normalised (mean) | per seed | min - max "
        "| final return (mean) | queries used (mean) | wall min (mean) |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    rank = {name: i for i, name in enumerate(order)}

    def position(group: tuple[str, str, float]) -> tuple[Any, ...]:
        env, method, budget = group
        return env, rank.get(method, len(rank)), method, budget

    groups = sorted(group_by(results, "group").items(), key=lambda kv: position(kv[0]))
    for (env, method, budget), runs in groups:
        runs = sorted(runs, key=lambda r: r.config["seed"])
        scores = [r.final(key) for r in runs]
        seeds = [r.config["seed"] for r in runs]
        per_seed = ", ".join(f"{s:.3f} (s{seed})" for s, seed in zip(scores, seeds, strict=True))
        returns = statistics.fmean(r.final("eval/return_mean") for r in runs)
        queries = statistics.fmean(r.final("oracle/queries_used") for r in runs)
        wall = statistics.fmean(r.final("time/wall_s") for r in runs) / 60
        lines.append(
            f"| {env} | {method} | {budget:g} | {len(runs)} | {statistics.fmean(scores):.3f} "
            f"| {per_seed} | {min(scores):.3f} - {max(scores):.3f} | {returns:.1f} "
            f"| {queries:,.0f} | {wall:.1f} |"
        )
    return "\n".join(lines) + "\n"


def plot_mean_curves(
    results: Sequence[RunResult], path: Path, title: str, key: str = "eval/normalised"
) -> Path:
    """Per group, ``key`` against env steps: the mean over seeds, a band from the
    seeds' min to max (evaluations at the same steps, as runs of one config have)."""
    fig, (ax,) = new_figure()
    for (env, method, budget), runs in group_by(results, "group").items():
        label = f"{method} b{budget:g} on {env} ({len(runs)} seeds)"
        n = min(len(r.rows) for r in runs)
        steps = [runs[0].rows[i]["step"] for i in range(n)]
        values = [[r.rows[i][key] for r in runs] for i in range(n)]
        ax.plot(steps, [statistics.fmean(v) for v in values], label=label)
        ax.fill_between(steps, [min(v) for v in values], [max(v) for v in values], alpha=0.15)
    ax.set_xlabel("learner env steps")
    ax.set_ylabel(key)
    ax.set_title(title)
    ax.legend(fontsize=7)
    return save_figure(fig, path)


# ----------------------------------------------------------------- a sweep

Cell = tuple[str, str, float, int]
"""(env, method, budget ratio, demonstrations)."""
HON_REGIONS = ("H", "O", "N")


def _budget_label(budget: float) -> str:
    return "inf" if math.isinf(budget) else f"{budget:g}"


def score_table(
    results: Sequence[RunResult], key: str = "eval/normalised", reps: int = 10_000, seed: int = 0
) -> list[dict[str, Any]]:
    """Per algorithm (method, budget, demos) over the envs (tasks) it ran on: the
    interquartile mean and the mean of the final ``key``, and 95% stratified
    bootstrap confidence intervals of the IQM (``reps`` resamples, seeded), by
    ``rliable``. Each env contributes its first ``runs`` seeds, ``runs`` being
    the fewest seeds any of the algorithm's envs has (rliable's score matrix is
    runs x tasks). Runs without ``key`` (no zoo card) are left out."""
    import numpy as np
    from rliable import library as rly
    from rliable import metrics

    per_algorithm: dict[tuple[str, float, int], dict[str, list[float]]] = defaultdict(dict)
    for (env, method, budget, demos), runs in group_by(results).items():
        scores = [r.final(key) for r in runs if key in r.rows[-1]]
        scores = [s for s in scores if not math.isnan(s)]
        if scores:
            per_algorithm[(method, budget, demos)][env] = scores
    rows = []
    for (method, budget, demos), tasks in sorted(per_algorithm.items()):
        n_runs = min(len(scores) for scores in tasks.values())
        envs = sorted(tasks)
        matrix = np.array([[tasks[env][i] for env in envs] for i in range(n_runs)])

        def aggregates(x: np.ndarray) -> np.ndarray:
            return np.array([metrics.aggregate_iqm(x), metrics.aggregate_mean(x)])

        with warnings.catch_warnings():  # arch deprecates the RandomState rliable passes
            warnings.simplefilter("ignore", FutureWarning)
            point, interval = rly.get_interval_estimates(
                {"a": matrix}, aggregates, reps=reps, random_state=np.random.RandomState(seed)
            )
        rows.append(
            {
                "method": method,
                "budget": budget,
                "demos": demos,
                "tasks": envs,
                "runs": n_runs,
                "iqm": float(point["a"][0]),
                "iqm_low": float(interval["a"][0, 0]),
                "iqm_high": float(interval["a"][1, 0]),
                "mean": float(point["a"][1]),
            }
        )
    return rows


def trapezoid_area(xs: Sequence[float], ys: Sequence[float]) -> float:
    """The area under ``ys`` over ``xs`` (sorted by x), by the trapezoid rule."""
    points = sorted(zip(xs, ys, strict=True))
    return sum((x1 - x0) * (y0 + y1) / 2 for (x0, y0), (x1, y1) in itertools.pairwise(points))


def query_efficiency(
    results: Sequence[RunResult], key: str = "eval/return_mean"
) -> list[dict[str, Any]]:
    """Per (env, method, demos) with two or more finite budget ratios: the area
    under the final ``key`` (mean over seeds) against the budget ratio, by the
    trapezoid rule over the budget ratios the sweep ran."""
    curves: dict[tuple[str, str, int], dict[float, float]] = defaultdict(dict)
    for (env, method, budget, demos), runs in group_by(results).items():
        if not math.isinf(budget):
            curves[(env, method, demos)][budget] = statistics.fmean(r.final(key) for r in runs)
    return [
        {
            "env": env,
            "method": method,
            "demos": demos,
            "budgets": sorted(points),
            "area": trapezoid_area(list(points), list(points.values())),
        }
        for (env, method, demos), points in sorted(curves.items())
        if len(points) >= 2
    ]


def _varying(results: Sequence[RunResult]) -> tuple[bool, bool, bool]:
    """Whether the method, the budget and the demonstrations vary in ``results``."""
    cells = {r.cell for r in results}
    return tuple(len({c[i] for c in cells}) > 1 for i in (1, 2, 3))  # type: ignore[return-value]


def _label(method: str, budget: float, demos: int, varying: tuple[bool, bool, bool]) -> str:
    parts = [method] if varying[0] or not (varying[1] or varying[2]) else []
    if varying[1]:
        parts.append(f"b{_budget_label(budget)}")
    if varying[2]:
        parts.append(f"d{demos}")
    return " ".join(parts)


def _band(ax: Any, xs: Sequence[float], columns: Sequence[Sequence[float]], label: str) -> None:
    """The mean over seeds as a line, the seeds' min to max as a band."""
    ax.plot(xs, [statistics.fmean(c) for c in columns], marker="o", ms=3, label=label)
    ax.fill_between(xs, [min(c) for c in columns], [max(c) for c in columns], alpha=0.15)


def _safe(name: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-._" else "_" for ch in name)


def plot_env_curves(
    results: Sequence[RunResult], out: Path, key: str = "eval/return_mean"
) -> list[Path]:
    """Per env, ``curves-<env>.png``: ``key`` against env steps per cell group,
    the mean over seeds with a min-max band over seeds."""
    varying, paths = _varying(results), []
    for env in sorted({r.cell[0] for r in results}):
        fig, (ax,) = new_figure()
        for (e, method, budget, demos), runs in group_by(results).items():
            if e != env:
                continue
            n = min(len(r.rows) for r in runs)
            steps = [runs[0].rows[i]["step"] for i in range(n)]
            label = f"{_label(method, budget, demos, varying)} ({len(runs)} seeds)"
            _band(ax, steps, [[r.rows[i][key] for r in runs] for i in range(n)], label)
        ax.set(xlabel="learner env steps", ylabel=key, title=f"{env}: learning curves")
        ax.legend(fontsize=6)
        paths.append(save_figure(fig, out / f"curves-{_safe(env)}.png"))
    return paths


def plot_final_against(
    results: Sequence[RunResult], axis: str, out: Path, key: str = "eval/return_mean"
) -> list[Path]:
    """Per env, the final ``key`` against ``axis`` (``budget`` or ``demos``), one line
    per method (and per value of the other axis), mean over seeds with a min-max
    band; only envs where some line has two or more points (unlimited budgets,
    ``inf``, have no place on the axis and are left out)."""
    index, other = (2, 3) if axis == "budget" else (3, 2)
    varying, paths = _varying(results), []
    for env in sorted({r.cell[0] for r in results}):
        lines: dict[tuple[str, float], dict[float, list[float]]] = defaultdict(dict)
        for cell, runs in group_by(results).items():
            if cell[0] == env and not math.isinf(cell[index]):
                lines[(cell[1], cell[other])][cell[index]] = [r.final(key) for r in runs]
        lines = {k: v for k, v in lines.items() if len(v) >= 2}
        if not lines:
            continue
        fig, (ax,) = new_figure()
        for (method, other_value), points in sorted(lines.items()):
            xs = sorted(points)
            budget, demos = (0.0, other_value) if axis == "budget" else (other_value, 0)
            keep = (varying[0], axis != "budget" and varying[1], axis == "budget" and varying[2])
            label = _label(method, budget, int(demos), keep)
            _band(ax, xs, [points[x] for x in xs], label)
        xlabel = (
            "budget ratio (queries per env step)" if axis == "budget" else "expert trajectories"
        )
        ax.set(xlabel=xlabel, ylabel=f"final {key}", title=f"{env}: final {key} against {axis}")
        ax.legend(fontsize=7)
        paths.append(save_figure(fig, out / f"{axis}-{_safe(env)}.png"))
    return paths


def plot_hon_curves(results: Sequence[RunResult], out: Path) -> list[Path]:
    """Per env with H/O/N diagnostics logged (``hon/accuracy_H`` ...), ``hon-<env>.png``:
    one panel per region, Accuracy (solid, min-max band over seeds) and Percentage
    (dashed) against env steps, per cell group."""
    logged = [r for r in results if r.rows and "hon/accuracy_H" in r.rows[0]]
    varying, paths = _varying(results), []
    for env in sorted({r.cell[0] for r in logged}):
        fig, axes = new_figure(len(HON_REGIONS))
        for (e, method, budget, demos), runs in group_by(logged).items():
            if e != env:
                continue
            n = min(len(r.rows) for r in runs)
            steps = [runs[0].rows[i]["step"] for i in range(n)]
            label = _label(method, budget, demos, varying)
            for ax, region in zip(axes, HON_REGIONS, strict=True):
                accuracy = [[r.rows[i][f"hon/accuracy_{region}"] for r in runs] for i in range(n)]
                _band(ax, steps, accuracy, f"{label} accuracy")
                share = [
                    statistics.fmean(r.rows[i][f"hon/percentage_{region}"] for r in runs)
                    for i in range(n)
                ]
                ax.plot(steps, share, ls="--", lw=1, label=f"{label} percentage")
        for ax, region in zip(axes, HON_REGIONS, strict=True):
            ax.set(xlabel="learner env steps", ylim=(-0.02, 1.02), title=f"{env}: region {region}")
            ax.legend(fontsize=6)
        paths.append(save_figure(fig, out / f"hon-{_safe(env)}.png"))
    return paths


def plot_query_efficiency(rows: Sequence[dict[str, Any]], path: Path) -> Path:
    """Bars: the area under final return against budget ratio, per method, per env."""
    fig, (ax,) = new_figure()
    envs = sorted({r["env"] for r in rows})
    labels = sorted({(r["method"], r["demos"]) for r in rows})
    width = 0.8 / max(len(labels), 1)
    for j, (method, demos) in enumerate(labels):
        heights = [
            next(
                (
                    r["area"]
                    for r in rows
                    if (r["env"], r["method"], r["demos"]) == (env, method, demos)
                ),
                math.nan,
            )
            for env in envs
        ]
        ax.bar(
            [i + j * width for i in range(len(envs))],
            heights,
            width,
            label=method if len({d for _, d in labels}) == 1 else f"{method} d{demos}",
        )
    ax.set_xticks([i + 0.4 - width / 2 for i in range(len(envs))], envs)
    ax.set(ylabel="area under final return vs budget ratio", title="query efficiency")
    ax.legend(fontsize=7)
    return save_figure(fig, path)


def _number(value: float, spec: str = ".3f") -> str:
    return "-" if value is None or math.isnan(value) else format(value, spec)


def cells_markdown(results: Sequence[RunResult]) -> str:
    """Per cell group: seeds, final return (mean, min - max), normalised score
    (mean), queries used (mean) and wall minutes (mean)."""
    lines = [
        "| env | method | budget | demos | seeds | final return (mean) | min - max "
        "| normalised (mean) | queries used (mean) | wall min (mean) |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for (env, method, budget, demos), runs in group_by(results).items():
        returns = [r.final("eval/return_mean") for r in runs]
        normalised = [r.rows[-1].get("eval/normalised", math.nan) for r in runs]
        queries = statistics.fmean(r.rows[-1].get("oracle/queries_used", math.nan) for r in runs)
        wall = statistics.fmean(r.rows[-1].get("time/wall_s", math.nan) for r in runs) / 60
        lines.append(
            f"| {env} | {method} | {_budget_label(budget)} | {demos} | {len(runs)} "
            f"| {statistics.fmean(returns):.1f} | {min(returns):.1f} - {max(returns):.1f} "
            f"| {_number(statistics.fmean(normalised))} | {_number(queries, ',.0f')} "
            f"| {_number(wall, '.1f')} |"
        )
    return "\n".join(lines) + "\n"


def scores_markdown(rows: Sequence[dict[str, Any]], reps: int) -> str:
    lines = [
        "| method | budget | demos | envs (tasks) | runs per env | IQM | 95% CI (IQM) | mean |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        lines.append(
            f"| {r['method']} | {_budget_label(r['budget'])} | {r['demos']} "
            f"| {', '.join(r['tasks'])} | {r['runs']} | {r['iqm']:.3f} "
            f"| [{r['iqm_low']:.3f}, {r['iqm_high']:.3f}] | {r['mean']:.3f} |"
        )
    return (
        "\n".join(lines)
        + "\n\nIQM: the mean of the middle 50% of the final scores of all runs on all envs; "
        f"95% CIs: {reps:,} stratified bootstrap resamples (runs resampled within each "
        "env), percentile method, by rliable.\n"
    )


def write_report(root: Path, out: Path | None = None, reps: int = 10_000) -> list[Path]:
    """``report.md`` and the figures of the runs under ``root`` (a sweep folder),
    written into ``out`` (default ``root``); returns their paths, report first.
    Only finished runs count; the report says how many unfinished ones it left out."""
    root = Path(root)
    out = Path(out) if out is not None else root
    if not root.is_dir():
        raise HoilError(f"{root}: no such sweep folder")
    if out.exists() and not out.is_dir():
        raise HoilError(f"--out {out}: not a folder")
    every = collect_runs(root, finished_only=False)
    results = [r for r in every if r.finished]
    if not results:
        raise HoilError(f"{root}: no finished run folder (config.json + metrics.csv) under it")
    figures = plot_env_curves(results, out)
    figures += plot_final_against(results, "budget", out)
    figures += plot_final_against(results, "demos", out)
    figures += plot_hon_curves(results, out)
    efficiency = query_efficiency(results)
    if efficiency:
        figures.append(plot_query_efficiency(efficiency, out / "query-efficiency.png"))
    scores = score_table(results, reps=reps)
    text = [
        f"# Sweep report: {root.name}",
        "",
        f"{len(results)} finished runs in {len(group_by(results))} cell groups (seeds pooled)"
        + (
            f"; {len(every) - len(results)} unfinished runs left out."
            if len(every) > len(results)
            else "."
        ),
        "",
        "## Normalised scores (final evaluation)",
        "",
        scores_markdown(scores, reps)
        if scores
        else "No run has a normalised score (no zoo card).\n",
        "## Final results per cell",
        "",
        cells_markdown(results),
    ]
    if efficiency:
        text += [
            "## Query efficiency",
            "",
            "Area under the final return (mean over seeds) against the budget ratio, "
            "trapezoid rule over the budget ratios run.",
            "",
            "| env | method | demos | budget ratios | area |",
            "| --- | --- | --- | --- | --- |",
            *(
                f"| {r['env']} | {r['method']} | {r['demos']} | "
                f"{', '.join(f'{b:g}' for b in r['budgets'])} | {r['area']:.2f} |"
                for r in efficiency
            ),
            "",
        ]
    text += ["## Figures", "", *(f"![{p.stem}]({p.name})" for p in figures), ""]
    report = out / "report.md"
    atomic_write_text(report, "\n".join(text))
    return [report, *figures]
