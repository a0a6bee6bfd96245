"""Run figures: the learning curve and the H/O/N curves from metric rows."""

from __future__ import annotations

import math
from pathlib import Path

from hoil.experiments.plots import has_hon, plot_hon, plot_learning_curve, read_metrics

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
    plot_learning_curve(_rows(), path, "t", {"expert": 30.0, "random": 0.0})
    assert path.read_bytes()[:8] == PNG
    assert has_hon(_rows())
    plot_hon(_rows(), tmp_path / "hon.png", "t")  # an empty region's nan accuracy is drawn
    assert (tmp_path / "hon.png").read_bytes()[:8] == PNG
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_read_metrics_reads_empty_cells_as_nan(tmp_path: Path) -> None:
    path = tmp_path / "metrics.csv"
    path.write_text("step,eval/return_mean,hon/accuracy_H\n100,1.5,\n200,2.5,0.25\n")
    rows = read_metrics(path)
    assert rows[1] == {"step": 200.0, "eval/return_mean": 2.5, "hon/accuracy_H": 0.25}
    assert math.isnan(rows[0]["hon/accuracy_H"])
    assert not has_hon(rows)
