"""Figures of one run, from its metric rows: the learning curve and IWRE's H/O/N curves.

Both take the rows :class:`hoil.experiments.run.Run` writes to ``metrics.csv``
(one dict per evaluation, keys such as ``step``, ``eval/return_mean``,
``hon/accuracy_H``) and write a PNG atomically, so a run killed while drawing
keeps its previous figure.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from hoil.io import atomic_write

HON_REGIONS = ("H", "O", "N")


def read_metrics(path: Path) -> list[dict[str, float]]:
    """The rows of a ``metrics.csv``, values as floats (empty cells: ``nan``)."""
    with open(path, newline="") as f:
        return [
            {k: float(v) if v not in ("", None) else math.nan for k, v in row.items()}
            for row in csv.DictReader(f)
        ]


def new_figure(ncols: int = 1) -> tuple[Any, Any]:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    fig, axes = plt.subplots(1, ncols, figsize=(5.5 * ncols, 3.8), squeeze=False)
    return fig, axes[0]


def save_figure(fig: Any, path: Path) -> Path:
    from matplotlib import pyplot as plt

    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    plt.close(fig)
    atomic_write(path, lambda f: f.write(buffer.getvalue()))
    return path


def plot_learning_curve(
    rows: Sequence[dict[str, float]],
    path: Path,
    title: str,
    references: dict[str, float] | None = None,
) -> Path:
    """Evaluation return (mean +- std over the evaluation episodes) against env steps,
    with horizontal lines at ``references`` (``{"expert": 3439.0, "random": 18.1}``),
    and the queries used on a second axis."""
    fig, (ax,) = new_figure()
    steps = [r["step"] for r in rows]
    mean = [r["eval/return_mean"] for r in rows]
    std = [r.get("eval/return_std", 0.0) for r in rows]
    ax.plot(steps, mean, marker="o", ms=3, label="return")
    low = [m - s for m, s in zip(mean, std, strict=True)]
    high = [m + s for m, s in zip(mean, std, strict=True)]
    ax.fill_between(steps, low, high, alpha=0.2)
    for (name, value), style in zip((references or {}).items(), ("--", ":", "-."), strict=False):
        ax.axhline(value, color="grey", ls=style, lw=1, label=name)
    ax.set_xlabel("learner env steps")
    ax.set_ylabel("true return (evaluation)")
    ax.set_title(title)
    queries = [r.get("oracle/queries_used", math.nan) for r in rows]
    if any(q > 0 for q in queries):
        twin = ax.twinx()
        twin.plot(steps, queries, color="tab:red", lw=1, alpha=0.6, label="queries used")
        twin.set_ylabel("queries used", color="tab:red")
    ax.legend(loc="upper left", fontsize=8)
    return save_figure(fig, path)


def has_hon(rows: Sequence[dict[str, float]]) -> bool:
    """Whether the rows carry H/O/N diagnostics."""
    return bool(rows) and all(f"hon/percentage_{k}" in rows[0] for k in HON_REGIONS)


def plot_hon(rows: Sequence[dict[str, float]], path: Path, title: str) -> Path:
    """The supplement's section-5 curves: Accuracy_H/O/N (left) and Percentage_H/O/N
    (right) against env steps."""
    fig, (left, right) = new_figure(2)
    steps = [r["step"] for r in rows]
    for region in HON_REGIONS:
        left.plot(steps, [r[f"hon/accuracy_{region}"] for r in rows], marker="o", ms=3,
                  label=region)  # fmt: skip
        right.plot(steps, [r[f"hon/percentage_{region}"] for r in rows], marker="o", ms=3,
                   label=region)  # fmt: skip
    for ax, what in ((left, "Accuracy"), (right, "Percentage")):
        ax.set_xlabel("learner env steps")
        ax.set_ylabel(what)
        ax.set_ylim(-0.02, 1.02)
        ax.set_title(f"{title}: {what}_H/O/N")
        ax.legend(fontsize=8)
    return save_figure(fig, path)
