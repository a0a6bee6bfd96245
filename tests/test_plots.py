"""Run figures: the learning curve and the H/O/N curves from metric rows, and the
style every figure shares (labels in words, a colour per method, bootstrap bands,
PDF and SVG beside the PNG)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from matplotlib.colors import to_hex, to_rgb

from hoil.experiments.plots import (
    LABELS,
    METHOD_COLOURS,
    REFERENCE_COLOUR,
    axis_label,
    bootstrap_interval,
    discriminator_figure,
    figure_paths,
    has_discriminator,
    has_hon,
    learning_curve_figure,
    method_colour,
    plot_hon,
    plot_learning_curve,
    read_metrics,
)

PNG = b"\x89PNG\r\n\x1a\n"


def _rows() -> list[dict[str, float]]:
    rows = []
    for i, step in enumerate((100, 200, 300)):
        row = {"step": step, "eval/return_mean": 10.0 * i, "eval/return_std": 1.0,
               "oracle/queries_used": 5.0 * i}  # fmt: skip
        for k, share in zip("HON", (0.2, 0.5, 0.3), strict=True):
            row[f"hon/accuracy_{k}"] = math.nan if i == 0 and k == "H" else 0.5
            row[f"hon/percentage_{k}"] = share
        rows.append(row)
    return rows


def test_figures_are_pngs_and_replace_old_ones(tmp_path: Path) -> None:
    path = tmp_path / "curve.png"
    path.write_bytes(b"old")
    assert plot_learning_curve(_rows(), path, "t", {"expert": 30.0, "random": 0.0}) == path
    assert path.read_bytes()[:8] == PNG
    assert has_hon(_rows())
    plot_hon(_rows(), tmp_path / "hon.png", "t")  # an empty region's nan accuracy is drawn
    assert (tmp_path / "hon.png").read_bytes()[:8] == PNG
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_pdf_and_svg_are_written_beside_the_png_and_redraw_the_same(tmp_path: Path) -> None:
    path = tmp_path / "curve.png"
    plot_learning_curve(_rows(), path, "t", {"expert": 30.0}, method="iwre")
    pdf, svg, png = figure_paths(path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["curve.pdf", "curve.png", "curve.svg"]
    assert (pdf.read_bytes()[:5], png.read_bytes()[:8]) == (b"%PDF-", PNG)
    assert b"<svg" in svg.read_bytes()[:1000]
    before = [p.read_bytes() for p in (pdf, svg, png)]
    plot_learning_curve(_rows(), path, "t", {"expert": 30.0}, method="iwre")
    assert [p.read_bytes() for p in (pdf, svg, png)] == before  # no dates, no random ids
    from PIL import Image

    with Image.open(png) as image:  # print resolution
        assert min(image.info["dpi"]) >= 199


def test_every_method_has_its_own_colour() -> None:
    from hoil.algorithms.registry import METHODS

    colours = [to_rgb(method_colour(name)) for name in METHODS]
    assert set(METHODS) <= set(METHOD_COLOURS)
    assert len(set(colours)) == len(METHODS)
    assert to_rgb(REFERENCE_COLOUR) not in colours  # grey is the references'
    assert method_colour("a-new-method") == method_colour("a-new-method")  # stable fallback


def test_axis_labels_are_words() -> None:
    for key in [*LABELS, "hon/accuracy_H", "hon/percentage_N", "eval/some_new_metric"]:
        assert "/" not in axis_label(key) and "_" not in axis_label(key), key
    assert axis_label("step") == "env steps"
    assert axis_label("eval/normalised") == "normalised return"


def test_the_learning_curve_legend_holds_both_axes_and_queries_start_at_0() -> None:
    fig = learning_curve_figure(_rows(), "iwre on Hopper", {"expert": 30.0, "random": 0.0}, "iwre")
    ax, twin = fig.axes
    assert twin.get_ylim()[0] == 0
    assert (ax.get_xlabel(), ax.get_ylabel(), twin.get_ylabel()) == (
        "env steps", "return (true reward)", "queries used")  # fmt: skip
    (legend,) = fig.legends  # one legend, of the figure, beside the axes
    labels = [t.get_text() for t in legend.get_texts()]
    assert "queries used (right axis)" in labels and "expert (30)" in labels
    assert "random (0)" in labels
    assert not ax.get_legend() and not twin.get_legend()  # none on the data
    assert to_hex(ax.get_lines()[0].get_color()) == METHOD_COLOURS["iwre"]


def test_bootstrap_interval_is_narrower_than_the_seeds_and_holds_the_mean() -> None:
    values = [0.0, 1.0, 2.0, 3.0, 4.0]
    low, high = bootstrap_interval(values)
    assert 0.0 < low < 2.0 < high < 4.0
    assert bootstrap_interval(values) == (low, high)  # seeded: the same figure redrawn
    assert bootstrap_interval([*values, math.nan]) == (low, high)  # nan ignored
    # three seeds: within the seeds' range (it reaches it: each extreme resampled
    # thrice is 1/27 > 2.5% likely) and holds the mean
    low, high = bootstrap_interval([1.0, 2.0, 6.0])
    assert 1.0 <= low < 3.0 < high <= 6.0
    assert all(math.isnan(v) for v in bootstrap_interval([5.0]))


@pytest.mark.parametrize("reps", [200, 5000])
def test_bootstrap_interval_of_many_seeds_is_near_the_normal_one(reps: int) -> None:
    values = [float(v) for v in range(20)]  # mean 9.5, std of the mean 5.77 / sqrt(20)
    low, high = bootstrap_interval(values, reps=reps)
    half = 1.96 * 5.766 / math.sqrt(20)
    assert low == pytest.approx(9.5 - half, abs=0.5) and high == pytest.approx(9.5 + half, abs=0.5)


def test_read_metrics_reads_empty_cells_as_nan(tmp_path: Path) -> None:
    path = tmp_path / "metrics.csv"
    path.write_text("step,eval/return_mean,hon/accuracy_H\n100,1.5,\n200,2.5,0.25\n")
    rows = read_metrics(path)
    assert rows[1] == {"step": 200.0, "eval/return_mean": 2.5, "hon/accuracy_H": 0.25}
    assert math.isnan(rows[0]["hon/accuracy_H"])
    assert not has_hon(rows)


def test_the_discriminator_figure_shows_d_w2_and_the_queries_against_the_budget() -> None:
    """D_w2's mean on the learner's samples and its two accuracies (left, 0 to 1), the
    queries used against those released (right, from 0); only rows with D_w2's numbers."""
    assert not has_discriminator(_rows())  # PPO-L, BC: no D_w2
    rows = [{**r, "disc/d_learner_mean": 0.3 + 0.01 * i, "disc/accuracy_expert_side": 0.6,
             "disc/accuracy_learner_side": 0.8, "oracle/queries_allowed": 25.0 * (i + 1)}
            for i, r in enumerate(_rows())]  # fmt: skip
    assert has_discriminator(rows)
    fig = discriminator_figure(rows, "iwre on Qbert")
    left, right = fig.axes
    assert fig.get_suptitle() == "iwre on Qbert"
    assert (left.get_title(), right.get_title()) == ("the learner-view discriminator", "queries")
    assert left.get_ylim() == (-0.02, 1.02) and right.get_ylim()[0] == 0
    d_w2 = left.get_lines()[0]
    assert list(d_w2.get_ydata()) == [0.3, 0.31, 0.32]
    queries = {line.get_label(): list(line.get_ydata()) for line in right.get_lines()}
    assert queries == {"queries allowed": [25.0, 50.0, 75.0], "queries used": [0.0, 5.0, 10.0]}
    (legend,) = fig.legends
    labels = [t.get_text() for t in legend.get_texts()]
    assert "learner-view discriminator on the learner's samples (mean)" in labels
