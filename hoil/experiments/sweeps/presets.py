"""The paper's experiments as sweep grids, each at three scales, from ``presets.toml``.

- ``budget-study`` (the paper's Fig. 11): budget ratios 0, 0.1, 0.25, 0.4, 0.5
  for the methods that query: iwre, gail-rand, iw-rand, tpil, gama.
- ``method-comparison`` (Fig. 6): the paper's methods (``PAPER_METHODS``: not the
  variants such as ``iwre-fill``, nor ``gail-homogeneous``, which needs a ``.full``
  split); ``lbc`` runs at budget ratio ``inf`` (its
  ``unlimited_budget_only``).
- ``demonstrations`` (Fig. 12): 4, 10 and 20 expert trajectories, iwre.

Scales: ``smoke`` (seconds per cell, a CI check), ``quick`` (the whole preset in
about an hour on 2 cores), ``paper`` (the paper's protocol). The tables, and
why each number is what it is, are data: ``presets.toml`` beside this module.
"""

from __future__ import annotations

import hashlib
import json
import tomllib
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any

from hoil.config import merged
from hoil.errors import HoilError
from hoil.experiments.sweeps.grid import SweepGrid

EVERY_HOIL_METHOD = "every-hoil-method"


@cache
def _tables() -> dict[str, Any]:
    text = resources.files("hoil.experiments.sweeps").joinpath("presets.toml").read_text()
    return tomllib.loads(text)


PRESETS = tuple(_tables()["presets"])
SCALES = tuple(_tables()["scales"])


def comparison_methods() -> tuple[str, ...]:
    """Fig. 6's methods (:data:`~hoil.algorithms.registry.PAPER_METHODS`), in the
    registry's order: not its variants or the homogeneous-only baseline."""
    from hoil.algorithms.registry import PAPER_METHODS

    return PAPER_METHODS


def preset_grid(preset: str, scale: str = "smoke") -> SweepGrid:
    """The grid of ``preset`` at ``scale`` (one-line errors for unknown names)."""
    tables = _tables()
    if preset not in tables["presets"]:
        raise HoilError(f"unknown preset {preset!r}; known: {', '.join(PRESETS)}")
    if scale not in tables["scales"]:
        raise HoilError(f"unknown scale {scale!r}; known: {', '.join(SCALES)}")
    table = tables["presets"][preset]
    own = {key: value for key, value in table.items() if key not in SCALES}
    keys = merged(merged(tables["scales"][scale], own), table.get(scale, {}))
    if keys.get("methods") == EVERY_HOIL_METHOD:
        keys["methods"] = list(comparison_methods())
    return SweepGrid.from_dict(keys, f"presets.toml: {preset}.{scale}")


def build_grid(
    preset: str | None,
    scale: str | None,
    config_file: Path | None,
    overrides: dict[str, Any],
) -> tuple[SweepGrid, str]:
    """``(grid, label)``: the preset's grid (or the defaults), then the config
    file's keys, then ``overrides`` (flags). The label names the default sweep
    folder: ``budget-study-smoke``, or with a hash of the grid when a file or a
    flag changed it, so that another grid never lands in a preset's folder."""
    extra: dict[str, Any] = {}
    if config_file is not None:
        _, extra = SweepGrid.from_file(config_file)
    preset = preset or extra.get("preset")
    scale = scale or extra.get("scale")
    if scale is not None and preset is None:
        raise HoilError(f"scale {scale!r} needs a preset (--preset {' or '.join(PRESETS)})")
    scale = scale or "smoke"
    grid = preset_grid(preset, scale) if preset else SweepGrid()
    if config_file is not None:
        grid, _ = SweepGrid.from_file(config_file, base=grid)
    grid = grid.updated(overrides, "flags")
    base = f"{preset}-{scale}" if preset else (Path(config_file).stem if config_file else "sweep")
    if config_file is None and not overrides and preset:
        return grid, base
    digest = hashlib.sha256(json.dumps(grid.to_dict(), sort_keys=True).encode()).hexdigest()
    return grid, f"{base}-{digest[:8]}"
