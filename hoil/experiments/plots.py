"""Figures of one run, from its metric rows (the learning curve, IWRE's H/O/N curves),
and the style every hoil figure shares, so that a figure can go into a paper as drawn.

The run figures take the rows :class:`hoil.experiments.run.Run` writes to
``metrics.csv`` (one dict per evaluation, keys such as ``step``,
``eval/return_mean``, ``hon/accuracy_H``). The shared style lives here, in one place
for the run figures and a sweep's (:mod:`hoil.experiments.results.figures`):

* :func:`axis_label`: a metric key in words (``eval/return_mean``: "return (true
  reward)"), so that no axis shows a key;
* :data:`METHOD_COLOURS`: one fixed colour per method, the same in every figure;
  :func:`styles_for` gives line styles (budgets) and markers (demonstrations);
* :func:`bootstrap_interval`: the 95% bootstrap confidence interval of a mean over
  seeds, seeded, so that a figure redrawn from the same runs is the same figure;
* :func:`reference_lines`, :func:`outside_legend`: grey reference lines, and one
  legend beside the axes rather than on the data;
* :func:`save_figure`: PNG (200 dpi), PDF and SVG side by side, each written
  atomically, so that a run killed while drawing keeps its previous figures.
"""

from __future__ import annotations

import csv
import io
import math
import statistics
import zlib
from collections.abc import Hashable, Iterable, Sequence
from pathlib import Path
from typing import Any

from hoil.io import atomic_write

HON_REGIONS = ("H", "O", "N")

LABELS: dict[str, str] = {
    "step": "env steps",
    "eval/return_mean": "return (true reward)",
    "eval/return_std": "return std over evaluation episodes",
    "eval/normalised": "normalised return",
    "eval/length_mean": "episode length",
    "eval/forward_distance": "x distance (m)",
    "eval/target_distance": "fingertip-target distance at the end (m)",
    "eval/expert_action_error": "expert-action error",
    "oracle/queries_used": "queries used",
    "oracle/queries_allowed": "queries allowed",
    "time/wall_s": "wall time (s)",
    "disc/d_learner_mean": "learner-view discriminator on the learner's samples (mean)",
    "disc/accuracy_expert_side": "its accuracy on its positives",
    "disc/accuracy_learner_side": "its accuracy on the learner's samples",
    "hon/accuracy": "accuracy",
    "hon/percentage": "share of states",
    "budget": "budget ratio (queries per env step)",
    "demos": "expert trajectories",
}
"""Every metric key (and sweep axis) a figure puts on an axis, in words: the one place
that names them, so that the run and the sweep figures say the same thing."""


def axis_label(key: str) -> str:
    """``key`` in words: from :data:`LABELS`, an H/O/N key with its region
    (``hon/accuracy_H``: "accuracy (region H)"), else the key's last part with
    spaces (``eval/foo_bar``: "foo bar"), never a key with a slash.

    >>> axis_label("eval/return_mean"), axis_label("hon/percentage_O"), axis_label("a/b_c")
    ('return (true reward)', 'share of states (region O)', 'b c')
    """
    if key in LABELS:
        return LABELS[key]
    stem, _, region = key.rpartition("_")
    if stem in LABELS and region in HON_REGIONS:
        return f"{LABELS[stem]} (region {region})"
    return key.rpartition("/")[2].replace("_", " ")


METHOD_COLOURS: dict[str, str] = {
    "iwre": "#d62728",  # red: the paper's method stands out
    "iwre-fill": "#ff9896",  # light red: IWRE spending the whole budget
    "iw": "#ff7f0e",  # orange
    "gail": "#1f77b4",  # blue
    "gail-rand": "#17becf",  # cyan
    "iw-rand": "#bcbd22",  # olive
    "gail-homogeneous": "#393b79",  # indigo
    "bc": "#8c564b",  # brown
    "lbc": "#e377c2",  # pink
    "ppo-l": "#9467bd",  # purple
    "tpil": "#2ca02c",  # green
    "gama": "#000000",  # black
}
"""One colour per hoil method (every name of :data:`hoil.algorithms.registry.METHODS`),
fixed by name rather than by the order a figure meets the methods in, so that a method
has the same colour in every figure. Grey is left to the reference lines."""

_SPARE_COLOURS = ("#6b6ecf", "#b5cf6b", "#e7969c", "#7b4173", "#637939", "#843c39")

REFERENCE_COLOUR = "0.45"
REFERENCE_STYLES = {"random": ":", "stand still": "-.", "expert": "--"}
BAND_ALPHA = 0.18
LINE_STYLES: tuple[Any, ...] = ("-", "--", ":", "-.", (0, (5, 1, 1, 1)), (0, (1, 3)))
MARKERS = ("o", "s", "^", "D", "v", "P", "X")
REGION_COLOURS = {"H": "#1f77b4", "O": "#ff7f0e", "N": "#2ca02c"}
DPI = 200
FORMATS = ("pdf", "svg", "png")
"""The files :func:`save_figure` writes, the PNG last (the path it returns)."""


def method_colour(method: str) -> str:
    """The method's colour from :data:`METHOD_COLOURS`; a name not there (a method
    added since) gets a spare colour by a stable hash of its name, the same in every
    figure and every process."""
    if method in METHOD_COLOURS:
        return METHOD_COLOURS[method]
    return _SPARE_COLOURS[zlib.crc32(method.encode()) % len(_SPARE_COLOURS)]


def styles_for(values: Iterable[Hashable], styles: Sequence[Any] = LINE_STYLES) -> dict[Any, Any]:
    """A style per distinct value (line styles per budget, markers per demonstration
    count), in sorted order so that the smallest value always gets the first style.

    >>> styles_for([0.5, 0.25, 0.5])
    {0.25: '-', 0.5: '--'}
    """
    return {v: styles[i % len(styles)] for i, v in enumerate(sorted(set(values)))}


def finite_mean(values: Iterable[float]) -> float:
    """The mean of the values that are not ``nan`` (an empty H/O/N region logs nan);
    ``nan`` if none is."""
    finite = [v for v in values if not math.isnan(v)]
    return statistics.fmean(finite) if finite else math.nan


def bootstrap_interval(
    values: Sequence[float], confidence: float = 0.95, reps: int = 2000, seed: int = 0
) -> tuple[float, float]:
    """The percentile bootstrap confidence interval of the mean of ``values`` (one
    number per seed; ``nan`` ignored): ``reps`` resamples of the seeds with
    replacement, from a fixed ``seed``, so that a figure redrawn is the same figure.
    ``(nan, nan)`` for fewer than two values, which have no interval.

    numpy rather than rliable's ``get_interval_estimates`` (which the score table uses):
    a curve needs one interval per evaluation step, and rliable's resampling loop in
    Python would take seconds per curve. With three seeds the 95% interval reaches the
    smallest and largest seed (all three resampled as one, each 1/27 > 2.5% likely):
    it narrows from four seeds on."""
    import numpy as np

    finite = np.array([v for v in values if not math.isnan(v)], dtype=float)
    if len(finite) < 2:
        return math.nan, math.nan
    rng = np.random.default_rng(seed)
    means = finite[rng.integers(0, len(finite), size=(reps, len(finite)))].mean(axis=1)
    tail = (1 - confidence) / 2 * 100
    low, high = np.percentile(means, [tail, 100 - tail])
    return float(low), float(high)


INTERVAL_NOTES = {
    "band": "shaded: 95% bootstrap CI of the mean over seeds",
    "bars": "bars: 95% bootstrap CI of the mean over seeds",
}
"""The legend's entry saying what a figure's intervals are, by how they are drawn."""


def read_metrics(path: Path) -> list[dict[str, float]]:
    """The rows of a ``metrics.csv``, values as floats (empty cells: ``nan``)."""
    with open(path, newline="") as f:
        return [
            {k: float(v) if v not in ("", None) else math.nan for k, v in row.items()}
            for row in csv.DictReader(f)
        ]


def new_figure(ncols: int = 1, nrows: int = 1) -> tuple[Any, list[Any]]:
    """A figure and its axes (a flat list, row by row), laid out by matplotlib's
    constrained layout, which makes room for a legend placed outside the axes.
    A bare :class:`~matplotlib.figure.Figure`, not pyplot's: nothing global to
    close, and no backend to pick in a headless run."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(5.0 * ncols + 1.5, 3.4 * nrows), layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False)
    return fig, list(axes.ravel())


def reference_lines(ax: Any, references: dict[str, float], spec: str = ".0f") -> None:
    """Grey horizontal lines at ``references`` (``{"random": 18.1, "expert": 3439.0}``),
    each labelled with its name and value, so a curve reads against what a random,
    a standing and the expert policy earn."""
    for i, (name, value) in enumerate(references.items()):
        style = REFERENCE_STYLES.get(name, LINE_STYLES[1 + i % (len(LINE_STYLES) - 1)])
        label = f"{name} ({format(value, spec)})"
        ax.axhline(value, color=REFERENCE_COLOUR, ls=style, lw=1, label=label, zorder=1)


def outside_legend(fig: Any, axes: Sequence[Any], interval: str | None = None) -> Any:
    """One legend for the figure, right of the axes (off the data): the labelled
    artists of every axes (twin axes included), each label once, and with ``interval``
    (``band`` or ``bars``) an entry saying what the intervals drawn are
    (:data:`INTERVAL_NOTES`). ``None`` when nothing is labelled."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles, labels = [], []
    for ax in axes:
        for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
            if label not in labels:
                handles.append(handle)
                labels.append(label)
    if interval is not None:
        bar = Line2D([], [], color="0.5", marker="|", ms=10, ls="none")
        handles.append(Patch(color="0.5", alpha=BAND_ALPHA * 2) if interval == "band" else bar)
        labels.append(INTERVAL_NOTES[interval])
    if not handles:
        return None
    return fig.legend(handles, labels, loc="outside right upper", fontsize=7, frameon=False)


def figure_paths(path: Path) -> list[Path]:
    """The files :func:`save_figure` writes for ``path`` (``curve.png``):
    ``curve.pdf``, ``curve.svg`` and ``curve.png``, for a caller that lists or removes
    them."""
    return [path.with_suffix(f".{fmt}") for fmt in FORMATS]


def _figure_bytes(fig: Any, fmt: str) -> bytes:
    """``fig`` as ``fmt`` bytes, the same bytes for the same figure: no creation date
    in the PDF or SVG, SVG ids from a fixed salt; TrueType fonts in the PDF (venues
    reject Type 3 fonts)."""
    import matplotlib

    metadata = {"pdf": {"CreationDate": None}, "svg": {"Date": None}}.get(fmt, {})
    buffer = io.BytesIO()
    with matplotlib.rc_context({"svg.hashsalt": "hoil", "pdf.fonttype": 42}):
        fig.savefig(buffer, format=fmt, dpi=DPI, bbox_inches="tight", pad_inches=0.05,
                    metadata=metadata)  # fmt: skip
    return buffer.getvalue()


def save_figure(fig: Any, path: Path) -> Path:
    """Write ``fig`` to ``path`` (a PNG, :data:`DPI` dots per inch) and, beside it, as
    PDF and SVG for a paper (:func:`figure_paths`); the saved area grows to hold a
    legend outside the axes. Each file is written atomically. Returns ``path``."""
    for target in figure_paths(path):
        data = _figure_bytes(fig, target.suffix[1:])
        atomic_write(target, lambda f, data=data: f.write(data))
    return path


def learning_curve_figure(
    rows: Sequence[dict[str, float]],
    title: str,
    references: dict[str, float] | None = None,
    method: str | None = None,
) -> Any:
    """The figure :func:`plot_learning_curve` saves, for a caller (a test) to inspect."""
    fig, (ax,) = new_figure()
    steps = [r["step"] for r in rows]
    mean = [r["eval/return_mean"] for r in rows]
    std = [r.get("eval/return_std", 0.0) for r in rows]
    colour = method_colour(method) if method else "C0"
    ax.plot(steps, mean, color=colour, marker="o", ms=3, label="mean over evaluation episodes")
    low = [m - s for m, s in zip(mean, std, strict=True)]
    high = [m + s for m, s in zip(mean, std, strict=True)]
    ax.fill_between(steps, low, high, color=colour, alpha=BAND_ALPHA,
                    label="± 1 std over evaluation episodes", lw=0)  # fmt: skip
    reference_lines(ax, references or {})
    ax.set(xlabel=axis_label("step"), ylabel=axis_label("eval/return_mean"), title=title)
    axes = [ax]
    queries = [r.get("oracle/queries_used", math.nan) for r in rows]
    if any(q > 0 for q in queries):
        twin = ax.twinx()
        twin.plot(steps, queries, color="0.15", lw=1, label="queries used (right axis)")
        twin.set_ylabel(axis_label("oracle/queries_used"))
        twin.set_ylim(bottom=0)
        axes.append(twin)
    outside_legend(fig, axes)
    return fig


def plot_learning_curve(
    rows: Sequence[dict[str, float]],
    path: Path,
    title: str,
    references: dict[str, float] | None = None,
    method: str | None = None,
) -> Path:
    """Evaluation return (mean, a band of +- one std over the evaluation episodes)
    against env steps, in ``method``'s colour, grey lines at ``references``
    (``{"expert": 3439.0, "random": 18.1}``), and the queries used on a second axis
    from 0; one legend for both axes, beside them. Saved by :func:`save_figure`."""
    return save_figure(learning_curve_figure(rows, title, references, method), path)


def has_discriminator(rows: Sequence[dict[str, float]]) -> bool:
    """Whether the rows carry D_w2's numbers (the adversarial methods)."""
    return bool(rows) and any("disc/d_learner_mean" in r for r in rows)


def discriminator_figure(rows: Sequence[dict[str, float]], title: str) -> Any:
    """The figure :func:`plot_discriminator` saves."""
    fig, (left, right) = new_figure(2)
    steps = [r["step"] for r in rows]
    for key, colour in (("disc/d_learner_mean", "C0"), ("disc/accuracy_expert_side", "C2"),
                        ("disc/accuracy_learner_side", "C3")):  # fmt: skip
        left.plot(steps, [r.get(key, math.nan) for r in rows], marker="o", ms=3,
                  color=colour, label=axis_label(key))  # fmt: skip
    left.axhline(0.5, color="0.6", lw=0.8, ls=":")
    left.set(
        xlabel=axis_label("step"),
        ylim=(-0.02, 1.02),
        title="the learner-view discriminator",
    )
    for key, style in (("oracle/queries_allowed", "--"), ("oracle/queries_used", "-")):
        right.plot(steps, [r.get(key, math.nan) for r in rows], ls=style, color="0.15",
                   label=axis_label(key))  # fmt: skip
    right.set(xlabel=axis_label("step"), ylabel="queries", title="queries")
    right.set_ylim(bottom=0)
    fig.suptitle(title)  # once above both: a run's name in each title overlapped
    outside_legend(fig, [left, right])
    return fig


def plot_discriminator(rows: Sequence[dict[str, float]], path: Path, title: str) -> Path:
    """D_w2's mean output on the learner's samples and its accuracy on each side (left;
    a dotted line at 0.5), and the queries used against those released (right), against
    env steps: whether the learner-view discriminator keeps a signal and the queries go
    on being made."""
    return save_figure(discriminator_figure(rows, title), path)


def has_hon(rows: Sequence[dict[str, float]]) -> bool:
    """Whether the rows carry H/O/N diagnostics."""
    return bool(rows) and all(f"hon/percentage_{k}" in rows[0] for k in HON_REGIONS)


def hon_figure(rows: Sequence[dict[str, float]], title: str) -> Any:
    """The figure :func:`plot_hon` saves."""
    fig, (left, right) = new_figure(2)
    steps = [r["step"] for r in rows]
    for region in HON_REGIONS:
        colour = REGION_COLOURS[region]
        left.plot(steps, [r[f"hon/accuracy_{region}"] for r in rows], marker="o", ms=3,
                  color=colour, label=f"region {region}")  # fmt: skip
        right.plot(steps, [r[f"hon/percentage_{region}"] for r in rows], marker="o", ms=3,
                   color=colour, label=f"region {region}")  # fmt: skip
    for ax, key in ((left, "hon/accuracy"), (right, "hon/percentage")):
        ax.set(xlabel=axis_label("step"), ylabel=axis_label(key), ylim=(-0.02, 1.02),
               title=f"{title}: {axis_label(key)}")  # fmt: skip
    outside_legend(fig, [left])
    return fig


def plot_hon(rows: Sequence[dict[str, float]], path: Path, title: str) -> Path:
    """The supplement's section-5 curves: Accuracy_H/O/N (left) and Percentage_H/O/N
    (right, the share of states in each region) against env steps."""
    return save_figure(hon_figure(rows, title), path)
