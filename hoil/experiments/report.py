"""Results of many run folders side by side: final scores per method and mean curves.

A run folder (see :mod:`hoil.experiments.run`) holds ``config.json`` and
``metrics.csv``; :func:`collect_runs` reads every one under a root, and the
functions below group them by (env, method, budget ratio) over seeds.
"""

from __future__ import annotations

import json
import math
import statistics
from collections import defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hoil.errors import HoilError
from hoil.experiments.plots import new_figure, read_metrics, save_figure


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
    def finished(self) -> bool:
        return bool(self.rows) and self.rows[-1]["step"] >= self.config["steps"]

    def final(self, key: str = "eval/normalised") -> float:
        return self.rows[-1][key] if self.rows else math.nan


def collect_runs(root: Path, finished_only: bool = True) -> list[RunResult]:
    """Every run folder under ``root`` (any depth), sorted by folder name."""
    results = []
    for config_path in sorted(Path(root).rglob("config.json")):
        folder = config_path.parent
        if not (folder / "metrics.csv").exists():
            continue
        try:
            config = json.loads(config_path.read_text())["config"]
        except (ValueError, KeyError) as err:
            raise HoilError(f"{config_path}: not a run config ({err})") from None
        result = RunResult(folder, config, read_metrics(folder / "metrics.csv"))
        if result.finished or not finished_only:
            results.append(result)
    return results


def by_group(results: Iterable[RunResult]) -> dict[tuple[str, str, float], list[RunResult]]:
    groups: dict[tuple[str, str, float], list[RunResult]] = defaultdict(list)
    for result in results:
        groups[result.group].append(result)
    return dict(groups)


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

    groups = sorted(by_group(results).items(), key=lambda kv: position(kv[0]))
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
    for (env, method, budget), runs in sorted(by_group(results).items()):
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
