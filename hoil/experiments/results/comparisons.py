"""One method against the others, env by env: IQMs and rliable's probability of improvement.

The pooled score table (:func:`~hoil.experiments.results.tables.score_table`) averages
over envs; a claim such as "IWRE above every baseline on every split" is per env.
:func:`env_comparisons` gives, for each env (and budget and demonstration count) in
which ``method`` ran, every method's IQM of the final normalised score with its 95%
bootstrap CI, and ``P(method > other)``, the probability that a run of ``method``
scores above a run of the other (Agarwal et al. 2021; Mann-Whitney's U over
``runs_x * runs_y``), with its 95% CI. The best baseline is the other method of
highest IQM among those that learn without the true reward: PPO-L's reward is the
env's own, so it is a reference, not a baseline.
"""

from __future__ import annotations

import math
import warnings
from collections import defaultdict
from collections.abc import Sequence
from typing import Any

from hoil.experiments.results.collect import RunResult, budget_label, group_by


def _learns_true_reward(method: str) -> bool:
    from hoil.algorithms.registry import make_method
    from hoil.errors import HoilError

    try:
        return bool(make_method(method).uses_true_reward)
    except HoilError:  # a run of a method this hoil no longer knows
        return False


def env_comparisons(
    results: Sequence[RunResult],
    method: str = "iwre",
    key: str = "eval/normalised",
    reps: int = 10_000,
    seed: int = 0,
) -> list[dict[str, Any]]:
    """Per (env, budget, demos) in which ``method`` has runs, one row per method of
    that cell (``method`` first, then by IQM, highest first) with ``env``, ``budget``,
    ``demos``, ``method``, ``runs``, ``iqm``, ``iqm_low``, ``iqm_high``, ``true_reward``,
    ``best_baseline`` and, for the others, ``p_improvement`` (P(``method`` > it)),
    ``p_low`` and ``p_high``; ``reps`` bootstrap resamples, seeded. Runs without
    ``key`` (no zoo card) are left out; an empty list if ``method`` has none."""
    import numpy as np
    from rliable import library as rly
    from rliable import metrics

    cells: dict[tuple[str, float, int], dict[str, np.ndarray]] = defaultdict(dict)
    for (env, name, budget, demos), runs in group_by(results).items():
        scores = [r.final(key) for r in runs if key in r.rows[-1]]
        scores = [s for s in scores if not math.isnan(s)]
        if scores:
            cells[(env, budget, demos)][name] = np.array(scores, dtype=np.float64)[:, None]
    rows: list[dict[str, Any]] = []
    for (env, budget, demos), by_method in sorted(cells.items()):
        if method not in by_method:
            continue
        ours = by_method[method]
        pairs = {name: [ours, theirs] for name, theirs in by_method.items() if name != method}
        with warnings.catch_warnings():  # arch deprecates the RandomState rliable passes
            warnings.simplefilter("ignore", FutureWarning)
            iqm, iqm_ci = rly.get_interval_estimates(
                dict(by_method),
                lambda x: np.array([metrics.aggregate_iqm(x)]),
                reps=reps,
                random_state=np.random.RandomState(seed),
            )
            p, p_ci = (
                rly.get_interval_estimates(
                    pairs,
                    metrics.probability_of_improvement,
                    reps=reps,
                    random_state=np.random.RandomState(seed),
                )
                if pairs
                else ({}, {})
            )
        cell = []
        for name, scores in by_method.items():
            row: dict[str, Any] = {
                "env": env,
                "budget": budget,
                "demos": demos,
                "method": name,
                "runs": len(scores),
                "iqm": float(iqm[name][0]),
                "iqm_low": float(iqm_ci[name][0, 0]),
                "iqm_high": float(iqm_ci[name][1, 0]),
                "true_reward": _learns_true_reward(name),
                "best_baseline": False,
            }
            if name in p:
                row |= {
                    "p_improvement": float(np.squeeze(p[name])),
                    "p_low": float(np.squeeze(p_ci[name][0])),
                    "p_high": float(np.squeeze(p_ci[name][1])),
                }
            cell.append(row)
        cell.sort(key=lambda r: (r["method"] != method, -r["iqm"], r["method"]))
        baselines = [r for r in cell if r["method"] != method and not r["true_reward"]]
        if baselines:
            baselines[0]["best_baseline"] = True
        rows += cell
    return rows


def comparisons_markdown(rows: Sequence[dict[str, Any]], method: str, reps: int) -> str:
    """:func:`env_comparisons`'s rows as one markdown table per (env, budget, demos)."""
    if not rows:
        return f"No run of {method} with a normalised score.\n"
    out: list[str] = []
    cell: tuple[Any, ...] | None = None
    for r in rows:
        if (r["env"], r["budget"], r["demos"]) != cell:
            cell = (r["env"], r["budget"], r["demos"])
            if out:
                out.append("")
            out += [
                f"**{r['env']}**, budget {budget_label(r['budget'])}, {r['demos']} demonstrations",
                "",
                f"| method | runs | IQM | 95% CI (IQM) | P({method} > method) | 95% CI (P) |",
                "| --- | --- | --- | --- | --- | --- |",
            ]
        tag = "best baseline" if r["best_baseline"] else "true reward" if r["true_reward"] else ""
        name = f"{r['method']} ({tag})" if tag else r["method"]
        improvement = (
            f"{r['p_improvement']:.2f} | [{r['p_low']:.2f}, {r['p_high']:.2f}]"
            if "p_improvement" in r
            else "- | -"
        )
        out.append(
            f"| {name} | {r['runs']} | {r['iqm']:.3f} | [{r['iqm_low']:.3f}, {r['iqm_high']:.3f}] "
            f"| {improvement} |"
        )
    return (
        "\n".join(out)
        + f"\n\nP({method} > X): the probability that a run of {method} ends above a run of X "
        f"on that env (rliable's probability of improvement); CIs from {reps:,} bootstrap "
        "resamples of the runs, percentile method. The best baseline is the method of "
        "highest IQM that does not learn from the true reward.\n"
    )
