"""Figures of many runs: mean curves with min-max bands over seeds, final scores
against the budget or the demonstrations, H/O/N curves, query efficiency."""

from __future__ import annotations

import math
import statistics
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from hoil.experiments.plots import new_figure, save_figure
from hoil.experiments.results.collect import HON_REGIONS, RunResult, budget_label, group_by
from hoil.zoo.shipped import reference_returns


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


def _varying(results: Sequence[RunResult]) -> tuple[bool, bool, bool]:
    """Whether the method, the budget and the demonstrations vary in ``results``."""
    cells = {r.cell for r in results}
    return tuple(len({c[i] for c in cells}) > 1 for i in (1, 2, 3))  # type: ignore[return-value]


def _label(method: str, budget: float, demos: int, varying: tuple[bool, bool, bool]) -> str:
    parts = [method] if varying[0] or not (varying[1] or varying[2]) else []
    if varying[1]:
        parts.append(f"b{budget_label(budget)}")
    if varying[2]:
        parts.append(f"d{demos}")
    return " ".join(parts)


def _band(ax: Any, xs: Sequence[float], columns: Sequence[Sequence[float]], label: str) -> None:
    """The mean over seeds as a line, the seeds' min to max as a band."""
    ax.plot(xs, [statistics.fmean(c) for c in columns], marker="o", ms=3, label=label)
    ax.fill_between(xs, [min(c) for c in columns], [max(c) for c in columns], alpha=0.15)


def _reference_lines(ax: Any, references: dict[str, float]) -> None:
    """Grey horizontal lines at the card's references (random, stand still, expert)."""
    for (name, value), style in zip(references.items(), (":", "-.", "--"), strict=False):
        ax.axhline(value, color="grey", ls=style, lw=1, label=name)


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
        if key == "eval/return_mean":
            expert = next(r.setting("data.expert") for r in results if r.cell[0] == env)
            _reference_lines(ax, reference_returns(env, expert or "expert"))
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
        if key == "eval/return_mean":
            expert = next(r.setting("data.expert") for r in results if r.cell[0] == env)
            _reference_lines(ax, reference_returns(env, expert or "expert"))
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
