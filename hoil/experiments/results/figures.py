"""Figures of many runs: mean curves over seeds with 95% bootstrap confidence bands,
final scores against the budget or the demonstrations, H/O/N curves, query efficiency.

Every figure draws a method in its colour (:data:`~hoil.experiments.plots.METHOD_COLOURS`),
a budget ratio (or a demonstration count) in a line style where the figure varies it,
the card's references as grey lines where it shows returns, and its legend beside
the axes. A line of one seed has no band: its legend says so, and a warning names it.
Each ``*_figure`` function builds a figure (for a caller or a test to inspect); each
``plot_*`` saves them (PNG, PDF and SVG: :func:`~hoil.experiments.plots.save_figure`).
"""

from __future__ import annotations

import math
import warnings
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from hoil.experiments.plots import (
    BAND_ALPHA,
    MARKERS,
    axis_label,
    bootstrap_interval,
    finite_mean,
    method_colour,
    new_figure,
    outside_legend,
    reference_lines,
    save_figure,
    styles_for,
)
from hoil.experiments.results.collect import HON_REGIONS, RunResult, budget_label, group_by
from hoil.zoo.shipped import reference_returns

Cell = tuple[str, str, float, int]
HATCHES = ("", "//", "..", "xx", "\\\\", "++")


def _safe(name: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-._" else "_" for ch in name)


def _curve(runs: Sequence[RunResult], key: str) -> tuple[list[float], list[list[float]]]:
    """The steps of a group's evaluations and, per step, ``key`` of each seed (up to
    the fewest evaluations any seed has; runs of one config evaluate at the same steps)."""
    n = min(len(r.rows) for r in runs)
    steps = [runs[0].rows[i]["step"] for i in range(n)]
    return steps, [[r.rows[i].get(key, math.nan) for r in runs] for i in range(n)]


def _seeds(columns: Sequence[Sequence[float]]) -> str:
    """How many seeds a line pools (``4 seeds``, ``2-4 seeds``), or that it has no
    interval (``1 seed: no interval``)."""
    counts = sorted({len(c) for c in columns})
    if counts[-1] < 2:
        return "1 seed: no interval"
    return f"{counts[0]}-{counts[-1]} seeds" if len(counts) > 1 else f"{counts[0]} seeds"


class _Lines:
    """The lines of one figure: each the mean over seeds with its 95% bootstrap
    confidence interval of the mean (a band, or error bars at sparse points), and a
    record of the lines with points of one seed, which have no interval."""

    def __init__(self, name: str, interval: str = "band") -> None:
        self.name, self.interval = name, interval
        self.drawn = False  # whether any interval was drawn
        self.lacking: dict[str, None] = {}  # labels of lines without one, in order

    def draw(
        self, ax: Any, xs: Sequence[float], columns: Sequence[Sequence[float]], label: str,
        **style: Any,
    ) -> None:  # fmt: skip
        """The line of ``columns`` (per x, the values of the seeds) and its interval."""
        means = [finite_mean(c) for c in columns]
        ax.plot(xs, means, label=f"{label} ({_seeds(columns)})", **style)
        alone = [x for x, c in zip(xs, columns, strict=True) if len(c) < 2]
        if alone:
            where = "" if len(alone) == len(xs) else f" at {', '.join(f'{x:g}' for x in alone)}"
            self.lacking[label + where] = None
        if len(alone) == len(xs):
            return
        lows, highs = zip(*(bootstrap_interval(c) for c in columns), strict=True)
        colour = style.get("color")
        if self.interval == "band":
            ax.fill_between(xs, lows, highs, color=colour, alpha=BAND_ALPHA, lw=0)
        else:
            errors = [[m - lo for m, lo in zip(means, lows, strict=True)],
                      [hi - m for m, hi in zip(means, highs, strict=True)]]  # fmt: skip
            ax.errorbar(xs, means, yerr=errors, color=colour, ls="none", capsize=3, lw=1)
        self.drawn = True

    def finish(self, fig: Any, axes: Sequence[Any]) -> None:
        """The figure's legend (saying what the intervals are), and a warning naming
        the lines without an interval."""
        outside_legend(fig, axes, self.interval if self.drawn else None)
        if self.lacking:
            warnings.warn(
                f"{self.name}: one seed, so no confidence interval drawn, for "
                + "; ".join(self.lacking),
                stacklevel=3,
            )


def _label(method: str, budget: float, demos: int, varying: tuple[bool, bool]) -> str:
    """A line's legend entry: its method, and its budget ratio and demonstrations
    where the figure varies them (``iwre, budget 0.25, 20 demos``)."""
    parts = [method]
    if varying[0]:
        parts.append(f"budget {budget_label(budget)}")
    if varying[1]:
        parts.append(f"{demos} demos")
    return ", ".join(parts)


class _CellStyle:
    """Colour by method, line style by budget ratio, marker by demonstrations, for the
    cell groups of one figure (styles only where the figure varies them)."""

    def __init__(self, cells: Sequence[Cell]) -> None:
        budgets, demos = {c[2] for c in cells}, {c[3] for c in cells}
        self.varying = (len(budgets) > 1, len(demos) > 1)
        self.line_styles = styles_for(budgets) if self.varying[0] else {}
        self.markers = styles_for(demos, MARKERS) if self.varying[1] else {}

    def __call__(self, cell: Cell) -> dict[str, Any]:
        _, method, budget, demos = cell
        return {"color": method_colour(method), "ls": self.line_styles.get(budget, "-"),
                "marker": self.markers.get(demos, "o"), "ms": 3}  # fmt: skip

    def label(self, cell: Cell) -> str:
        return _label(cell[1], cell[2], cell[3], self.varying)


def _references(results: Sequence[RunResult], env: str, key: str) -> dict[str, float]:
    """The card's references of ``env`` (random, stand still, the runs' expert) in
    ``key``'s units: returns, or normalised (random 0, expert 1); none for other keys
    or an env without a card."""
    if key not in ("eval/return_mean", "eval/normalised"):
        return {}
    expert = next((r.setting("data.expert") for r in results if r.cell[0] == env), None)
    references = reference_returns(env, expert or "expert")
    if key == "eval/return_mean" or not references:
        return references
    low, high = references["random"], references["expert"]
    return {name: (value - low) / (high - low) for name, value in references.items()}


def _reference_spec(key: str) -> str:
    return ".2f" if key == "eval/normalised" else ".0f"


def mean_curves_figure(
    results: Sequence[RunResult], title: str, key: str = "eval/normalised"
) -> Any:
    """The figure :func:`plot_mean_curves` saves."""
    fig, (ax,) = new_figure()
    groups = group_by(results, "group")
    envs = sorted({env for env, _, _ in groups})
    line_styles = styles_for(b for _, _, b in groups) if len({b for *_, b in groups}) > 1 else {}
    markers = styles_for(envs, MARKERS)
    lines = _Lines(title)
    for (env, method, budget), runs in groups.items():
        label = f"{method}, budget {budget_label(budget)}" + (f", {env}" if len(envs) > 1 else "")
        style = {"color": method_colour(method), "ls": line_styles.get(budget, "-"),
                 "marker": markers[env], "ms": 3}  # fmt: skip
        lines.draw(ax, *_curve(runs, key), label, **style)
    references = _references(results, envs[0], key) if len(envs) == 1 else {}
    if key == "eval/normalised" and len(envs) > 1:
        references = {"random": 0.0, "expert": 1.0}  # every env's, normalised
    reference_lines(ax, references, _reference_spec(key))
    ax.set(xlabel=axis_label("step"), ylabel=axis_label(key), title=title)
    lines.finish(fig, [ax])
    return fig


def plot_mean_curves(
    results: Sequence[RunResult], path: Path, title: str, key: str = "eval/normalised"
) -> Path:
    """Per group (env, method, budget; demonstrations pooled), ``key`` against env
    steps: the mean over seeds and its 95% bootstrap confidence band (evaluations at
    the same steps, as runs of one config have); a marker per env where several are."""
    return save_figure(mean_curves_figure(results, title, key), path)


def env_curves_figure(results: Sequence[RunResult], env: str, key: str = "eval/return_mean") -> Any:
    """The figure of ``env`` that :func:`plot_env_curves` saves."""
    fig, (ax,) = new_figure()
    groups = {cell: runs for cell, runs in group_by(results).items() if cell[0] == env}
    style = _CellStyle(list(groups))
    lines = _Lines(f"curves-{env}")
    for cell, runs in groups.items():
        lines.draw(ax, *_curve(runs, key), style.label(cell), **style(cell))
    reference_lines(ax, _references(results, env, key), _reference_spec(key))
    ax.set(xlabel=axis_label("step"), ylabel=axis_label(key), title=env)
    lines.finish(fig, [ax])
    return fig


def plot_env_curves(
    results: Sequence[RunResult], out: Path, key: str = "eval/return_mean"
) -> list[Path]:
    """Per env, ``curves-<env>.png`` (and .pdf, .svg): ``key`` against env steps per
    cell group, the mean over seeds with its 95% bootstrap confidence band, and the
    card's references."""
    return [
        save_figure(env_curves_figure(results, env, key), out / f"curves-{_safe(env)}.png")
        for env in sorted({r.cell[0] for r in results})
    ]


def _final_lines(
    results: Sequence[RunResult], env: str, axis: str, key: str
) -> dict[tuple[str, float], dict[float, list[float]]]:
    """Per (method, value of the other axis), per value of ``axis``, the final ``key``
    of each seed; only lines of two or more points (an unlimited budget, ``inf``, has
    no place on the axis)."""
    index, other = (2, 3) if axis == "budget" else (3, 2)
    lines: dict[tuple[str, float], dict[float, list[float]]] = defaultdict(dict)
    for cell, runs in group_by(results).items():
        if cell[0] == env and not math.isinf(cell[index]):
            finals = [r.rows[-1].get(key, math.nan) for r in runs]
            lines[(cell[1], cell[other])][cell[index]] = finals
    return {k: v for k, v in sorted(lines.items()) if len(v) >= 2}


def final_against_figure(
    results: Sequence[RunResult], env: str, axis: str, key: str = "eval/return_mean"
) -> Any | None:
    """The figure of ``env`` that :func:`plot_final_against` saves; ``None`` if no line
    of ``env`` has two points."""
    points_of = _final_lines(results, env, axis, key)
    if not points_of:
        return None
    fig, (ax,) = new_figure()
    others = {other for _, other in points_of}
    line_styles = styles_for(others) if len(others) > 1 else {}
    lines = _Lines(f"{axis}-{env}", interval="bars")  # sparse points: error bars
    for (method, other), points in points_of.items():
        xs = sorted(points)
        budget, demos = (0.0, int(other)) if axis == "budget" else (other, 0)
        varying = (axis == "demos" and len(others) > 1, axis == "budget" and len(others) > 1)
        label = _label(method, budget, demos, varying)
        style = {"color": method_colour(method), "ls": line_styles.get(other, "-"),
                 "marker": "o", "ms": 4}  # fmt: skip
        lines.draw(ax, xs, [points[x] for x in xs], label, **style)
    reference_lines(ax, _references(results, env, key), _reference_spec(key))
    ylabel = f"final {axis_label(key)}"
    ax.set(xlabel=axis_label(axis), ylabel=ylabel, title=env)
    lines.finish(fig, [ax])
    return fig


def plot_final_against(
    results: Sequence[RunResult], axis: str, out: Path, key: str = "eval/return_mean"
) -> list[Path]:
    """Per env, the final ``key`` against ``axis`` (``budget`` or ``demos``), one line
    per method (a line style per value of the other axis), the mean over seeds with its
    95% bootstrap confidence band, and the card's references; only envs where some
    line has two or more points (unlimited budgets, ``inf``, are left out)."""
    paths = []
    for env in sorted({r.cell[0] for r in results}):
        fig = final_against_figure(results, env, axis, key)
        if fig is not None:
            paths.append(save_figure(fig, out / f"{axis}-{_safe(env)}.png"))
    return paths


def hon_curves_figure(results: Sequence[RunResult], env: str) -> Any:
    """The figure of ``env`` that :func:`plot_hon_curves` saves."""
    logged = [r for r in results if r.cell[0] == env and r.rows and "hon/accuracy_H" in r.rows[0]]
    fig, axes = new_figure(len(HON_REGIONS), nrows=2)
    groups = group_by(logged)
    style = _CellStyle(list(groups))
    lines = _Lines(f"hon-{env}")
    for cell, runs in groups.items():
        for row, what in enumerate(("accuracy", "percentage")):
            for column, region in enumerate(HON_REGIONS):
                ax = axes[row * len(HON_REGIONS) + column]
                curve = _curve(runs, f"hon/{what}_{region}")
                lines.draw(ax, *curve, style.label(cell), **style(cell))
    for i, ax in enumerate(axes):
        what = ("accuracy", "percentage")[i // len(HON_REGIONS)]
        ax.set(xlabel=axis_label("step"), ylabel=axis_label(f"hon/{what}"), ylim=(-0.02, 1.02))
        if i < len(HON_REGIONS):
            ax.set_title(f"region {HON_REGIONS[i]}")
    fig.suptitle(env)
    lines.finish(fig, axes[:1])
    return fig


def plot_hon_curves(results: Sequence[RunResult], out: Path) -> list[Path]:
    """Per env with H/O/N diagnostics logged (``hon/accuracy_H`` ...), ``hon-<env>.png``:
    one column per region, Accuracy (top) and Percentage (the share of states, bottom)
    against env steps per cell group, means over seeds with 95% bootstrap bands."""
    logged = {r.cell[0] for r in results if r.rows and "hon/accuracy_H" in r.rows[0]}
    return [
        save_figure(hon_curves_figure(results, env), out / f"hon-{_safe(env)}.png")
        for env in sorted(logged)
    ]


def _has(run: RunResult, key: str) -> bool:
    return bool(run.rows) and not math.isnan(run.rows[-1].get(key, math.nan))


def efficiency_rows(results: Sequence[RunResult]) -> tuple[list[dict[str, Any]], str]:
    """The query-efficiency rows (:func:`~hoil.experiments.results.tables.query_efficiency`)
    a figure compares envs by, and their key: of the normalised return where runs have
    it (an env's returns do not compare with another's), else of the return. Envs with
    budgets but no normalised score are left out, with a warning."""
    from hoil.experiments.results.tables import query_efficiency

    returns = query_efficiency(results, "eval/return_mean")
    normalised = query_efficiency([r for r in results if _has(r, "eval/normalised")],
                                  "eval/normalised")  # fmt: skip
    if not normalised:
        return returns, "eval/return_mean"
    left_out = sorted({r["env"] for r in returns} - {r["env"] for r in normalised})
    if left_out:
        warnings.warn(
            f"query efficiency: {', '.join(left_out)} left out (no normalised score)",
            stacklevel=2,
        )
    return normalised, "eval/normalised"


def _per_budget(row: dict[str, Any]) -> float:
    """A row's area divided by the budget ratios' range: the mean ``key`` over the
    budget ratios run (1 for the expert's normalised return at every budget)."""
    span = max(row["budgets"]) - min(row["budgets"])
    return row["area"] / span if span > 0 else math.nan


def query_efficiency_figure(results: Sequence[RunResult]) -> Any:
    """The figure :func:`plot_query_efficiency` saves."""
    rows, key = efficiency_rows(results)
    fig, (ax,) = new_figure()
    envs = sorted({r["env"] for r in rows})
    bars = sorted({(r["method"], r["demos"]) for r in rows})
    demos = {d for _, d in bars}
    hatches = styles_for(demos, HATCHES) if len(demos) > 1 else {}
    width = 0.8 / max(len(bars), 1)
    for j, (method, count) in enumerate(bars):
        values = {
            r["env"]: _per_budget(r) for r in rows if (r["method"], r["demos"]) == (method, count)
        }
        ax.bar([i + j * width for i in range(len(envs))],
               [values.get(env, math.nan) for env in envs], width,
               color=method_colour(method), hatch=hatches.get(count, ""), edgecolor="white",
               label=method if len(demos) == 1 else f"{method}, {count} demos")  # fmt: skip
    ax.set_xticks([i + 0.4 - width / 2 for i in range(len(envs))], envs)
    if key == "eval/normalised":
        reference_lines(ax, {"random": 0.0, "expert": 1.0})
    ylabel = f"final {axis_label(key)},\nmean over the budget ratios run (trapezoid rule)"
    ax.set(ylabel=ylabel, title="query efficiency")
    outside_legend(fig, [ax])
    return fig


def plot_query_efficiency(results: Sequence[RunResult], path: Path) -> Path:
    """Bars per env and method: the area under the final normalised return (mean over
    seeds) against the budget ratio, divided by the budget ratios' range, so that envs
    and budget ranges compare (the expert earns 1, a random policy 0); the return's
    where no run has a normalised score (:func:`efficiency_rows`)."""
    return save_figure(query_efficiency_figure(results), path)
