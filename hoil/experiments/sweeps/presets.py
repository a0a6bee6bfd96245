"""The paper's experiments as sweep grids, each at three scales.

- ``budget-study`` (the paper's Fig. 11): budget ratios 0, 0.1, 0.25, 0.4, 0.5
  for the methods that query: iwre, gail-rand, iw-rand, tpil, gama.
- ``method-comparison`` (Fig. 6): every method except ``gail-homogeneous``
  (which needs a ``.full`` split); ``lbc`` runs at budget ratio ``inf`` (its
  ``unlimited_budget_only``).
- ``demonstrations`` (Fig. 12): 4, 10 and 20 expert trajectories, iwre.

Scales:

- ``smoke``: seconds per cell (a CI check that the whole path works), Hopper, one seed.
- ``quick``: the whole preset in about an hour on 2 cores: Hopper, 2 or 3 seeds,
  1.5e5 to 5e5 steps per cell, 20k-step segments, 5 evaluation episodes (sized
  from a measured cell: iwre on Hopper, 1e5 steps, 65 s on one core of a busy
  machine; gama took 25% longer than iwre; evaluations lengthen as returns grow).
- ``paper``: the paper's protocol: every shipped env (5 MuJoCo, 3 Atari), 5 seeds,
  4e7 env steps on MuJoCo and 2e7 on Atari, the run defaults otherwise.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import replace
from pathlib import Path
from typing import Any

from hoil.errors import HoilError
from hoil.experiments.sweeps.grid import SweepGrid

PAPER_BUDGETS = (0.0, 0.1, 0.25, 0.4, 0.5)
QUERYING_METHODS = ("iwre", "gail-rand", "iw-rand", "tpil", "gama")
MUJOCO_ENVS = ("Hopper", "Swimmer", "Walker2d", "Humanoid", "Reacher")
ATARI_ENVS = ("Qbert", "ChopperCommand", "Kangaroo")
SCALES = ("smoke", "quick", "paper")


def comparison_methods() -> tuple[str, ...]:
    """Fig. 6's methods: the registry's HOIL methods (not the homogeneous-only), in its order."""
    from hoil.algorithms.registry import METHODS, make_method

    return tuple(name for name in METHODS if not make_method(name).homogeneous_only)


def _axes(preset: str) -> dict[str, tuple]:
    """The paper's axes of ``preset`` (the scales shrink some of them)."""
    if preset == "budget-study":
        return {"methods": QUERYING_METHODS, "budget_ratios": PAPER_BUDGETS, "demos": (20,)}
    if preset == "method-comparison":
        return {"methods": comparison_methods(), "budget_ratios": (0.25,), "demos": (20,)}
    if preset == "demonstrations":
        return {"methods": ("iwre",), "budget_ratios": (0.25,), "demos": (4, 10, 20)}
    raise HoilError(f"unknown preset {preset!r}; known: {', '.join(PRESETS)}")


PRESETS = ("budget-study", "method-comparison", "demonstrations")

_SMOKE = SweepGrid(envs=("Hopper",), seeds=(0,), steps=1024, segment_steps=512, eval_episodes=1,
                   evolving=2, n_envs=2)  # fmt: skip
_QUICK = SweepGrid(envs=("Hopper",), segment_steps=20_000, eval_episodes=5)
_QUICK_SIZE = {  # (seeds, steps): about 2 core-hours of cells at the measured pace
    "budget-study": ((0, 1), 150_000),  # 50 cells
    "method-comparison": ((0, 1, 2), 250_000),  # 30 cells
    "demonstrations": ((0, 1, 2), 500_000),  # 9 cells
}


def preset_grid(preset: str, scale: str = "smoke") -> SweepGrid:
    """The grid of ``preset`` at ``scale`` (one-line errors for unknown names)."""
    axes = _axes(preset)
    if scale == "smoke":
        if preset == "budget-study":
            axes["budget_ratios"] = (0.0, 0.25, 0.5)
        axes["demos"] = (2, 4) if preset == "demonstrations" else (2,)
        return replace(_SMOKE, **axes)
    if scale == "quick":
        seeds, steps = _QUICK_SIZE[preset]
        return replace(_QUICK, **axes, seeds=seeds, steps=steps)
    if scale == "paper":
        return SweepGrid(envs=MUJOCO_ENVS + ATARI_ENVS, seeds=(0, 1, 2, 3, 4), steps=40_000_000,
                         atari_steps=20_000_000, **axes)  # fmt: skip
    raise HoilError(f"unknown scale {scale!r}; known: {', '.join(SCALES)}")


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
