"""A sweep's grid: envs x methods x budget ratios x numbers of demonstrations x seeds.

A :class:`SweepGrid` holds the axes and the settings shared by every cell; its
:meth:`~SweepGrid.cells` expands it into :class:`Cell` objects, each an
ordinary :class:`~hoil.experiments.run.RunConfig` plus the folder, relative to
the sweep folder, that its run lives in (``Hopper-v5/iwre/b0.25/demos20/seed0``).
Expanding builds every cell's ``RunConfig``, so a bad env, method, budget or
option fails before any run starts, with the run config's one-line error.

Grids come from presets (:mod:`hoil.experiments.sweeps.presets`), from a JSON or TOML
file with the field names below as keys, and from flags, applied in that order.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from hoil.config import INTEGER, merged, read_table_file
from hoil.errors import HoilError

_AXES = ("envs", "methods", "budget_ratios", "demos", "seeds")


@dataclass(frozen=True)
class Cell:
    """One run of a sweep: its config and its folder relative to the sweep folder."""

    name: str
    config: Any  # RunConfig (imported lazily: it pulls in torch)


@dataclass(frozen=True)
class SweepGrid:
    """The axes of a sweep and the run settings its cells share."""

    envs: tuple[str, ...] = ("Hopper",)
    methods: tuple[str, ...] = ("iwre",)
    budget_ratios: tuple[float, ...] = (0.25,)
    demos: tuple[int, ...] = (20,)
    seeds: tuple[int, ...] = (0,)
    steps: int = 1_000_000
    """Env steps of each run (MuJoCo and any index split): its ``schedule.steps``."""
    atari_steps: int | None = None
    """Env steps of the runs on Atari splits (``None``: ``steps``)."""
    protocol: str = "default"
    """A bundle of settings under ``settings`` (:mod:`hoil.experiments.run.protocols`:
    ``paper`` is the paper's experts, pi_1 and reward)."""
    method_options: dict[str, dict[str, Any]] = field(default_factory=dict)
    """Per method, overrides of its config: ``{"iwre": {"update_every": 1}}``."""
    settings: dict[str, Any] = field(default_factory=dict)
    """Every other run setting, for every cell: the keys of a run's ``config.json``,
    nested (``{"data": {"evolving": 2}, "ppo": {"n_envs": 2}}``), checked against
    :class:`~hoil.experiments.run.RunConfig` as the cells are made. The axes'
    own keys (env, method, budget_ratio, seed, data.demos, schedule.steps) are not
    settings."""

    # ------------------------------------------------------------ building

    @classmethod
    def from_dict(cls, raw: dict[str, Any], where: str = "grid") -> SweepGrid:
        """A grid from plain values (a config file, flags): lists for the axes,
        ``"inf"`` allowed as a budget ratio; one-line errors naming ``where``."""
        return cls().updated(raw, where)

    def updated(self, raw: dict[str, Any], where: str = "grid") -> SweepGrid:
        """This grid with the fields in ``raw`` replaced (validated, see :meth:`from_dict`);
        ``settings`` are merged into this grid's, key by key."""
        known = {f.name for f in fields(self)}
        unknown = sorted(set(raw) - known)
        if unknown:
            raise HoilError(
                f"{where}: unknown key(s) {', '.join(unknown)}; known: {', '.join(sorted(known))} "
                "(other run settings go in the settings table, nested as in a run's "
                "config.json: settings.data.evolving)"
            )
        values: dict[str, Any] = {}
        for key, value in raw.items():
            values[key] = _parse_field(key, value, f"{where}: {key}")
        if "settings" in values:  # a file's or the flags' settings go over the preset's
            values["settings"] = merged(self.settings, values["settings"])
        return replace(self, **values)

    @classmethod
    def from_file(cls, path: Path, base: SweepGrid | None = None) -> tuple[SweepGrid, dict]:
        """``(grid, extra)`` from a ``.json`` or ``.toml`` file; ``extra`` holds its
        ``preset`` and ``scale`` keys (applied by the caller before the file's own)."""
        raw = read_table_file(path, "sweep config", "grid keys")
        extra = {k: raw.pop(k) for k in ("preset", "scale") if k in raw}
        return (base or cls()).updated(raw, str(path)), extra

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON values (``inf`` as the string ``"inf"``), for ``sweep.json``."""
        out = asdict(self)
        out["budget_ratios"] = ["inf" if math.isinf(b) else b for b in self.budget_ratios]
        for axis in _AXES:
            out[axis] = list(out[axis])
        if not out["settings"]:  # the grids of sweeps from before settings existed
            del out["settings"]
        if out["protocol"] == "default":  # ... and before protocols
            del out["protocol"]
        return out

    # ----------------------------------------------------------- expanding

    def steps_for(self, split: Any) -> int:
        if split.kind == "atari" and self.atari_steps is not None:
            return self.atari_steps
        return self.steps

    def cells(self) -> list[Cell]:
        """Every cell, env-major then method, budget, demos, seed; duplicates dropped."""
        from hoil.algorithms.registry import make_method
        from hoil.splits import load_split

        _refuse_axis_settings(self.settings)
        cells: dict[str, Cell] = {}
        for env in self.envs:
            split = load_split(env)
            for method in self.methods:
                base = self._base_config(method, split.name)
                # a method that reads every expert view (LBC) runs at budget inf only
                unlimited = make_method(method).unlimited_budget_only
                budgets = (math.inf,) if unlimited else self.budget_ratios
                for budget, demos, seed in itertools.product(budgets, self.demos, self.seeds):
                    name = cell_name(split.name, method, budget, demos, seed)
                    if name in cells:
                        continue
                    axes = {
                        "env": split.name,
                        "method": method,
                        "method_options": self.method_options.get(method, {}),
                        "budget_ratio": budget,
                        "seed": seed,
                        "data": {"demos": demos},
                        "schedule": {"steps": self.steps_for(split)},
                    }
                    cells[name] = Cell(name, base.overridden(axes, name))
        if not cells:
            raise HoilError("the sweep grid is empty (an axis has no values)")
        return list(cells.values())

    def _base_config(self, method: str, env: str) -> Any:
        """The run config every cell of ``method`` on ``env`` starts from: the
        protocol's settings, then the grid's ``settings``."""
        from hoil.experiments.run import RunConfig
        from hoil.experiments.run.protocols import protocol_settings

        # the method first: its options (the protocol's) are checked against its config
        protocol = {"method": method, **protocol_settings(self.protocol, method, env)}
        return RunConfig().overridden(protocol, "protocol").overridden(self.settings, "settings")


_AXIS_SETTINGS = {"env": "envs", "method": "methods", "method_options": "method_options",
                  "budget_ratio": "budget_ratios", "seed": "seeds", "data.demos": "demos",
                  "schedule.steps": "steps"}  # fmt: skip


def _refuse_axis_settings(settings: dict[str, Any]) -> None:
    for key, axis in _AXIS_SETTINGS.items():
        group, _, leaf = key.rpartition(".")
        table = settings.get(group, {}) if group else settings
        if isinstance(table, dict) and leaf in table:
            raise HoilError(f"settings: {key} is set by the grid's {axis}, not by settings")


def cell_name(env: str, method: str, budget: float, demos: int, seed: int) -> str:
    """``Hopper-v5/iwre/b0.25/demos20/seed0`` (``binf`` for an unlimited budget)."""
    return f"{env}/{method}/b{_budget_text(budget)}/demos{demos}/seed{seed}"


def _budget_text(budget: float) -> str:
    return "inf" if math.isinf(budget) else f"{budget:g}"


def _parse_field(key: str, value: Any, where: str) -> Any:
    if key in _AXES:
        items = value if isinstance(value, list | tuple) else [value]
        if not items:
            raise HoilError(f"{where}: needs at least one value")
        parse = {"envs": _text, "methods": _method, "budget_ratios": _budget, "demos": _positive,
                 "seeds": _seed}[key]  # fmt: skip
        return tuple(parse(item, where) for item in items)
    if key == "steps":
        return _positive(value, where)
    if key == "atari_steps":
        return None if value is None else _positive(value, where)
    if key == "protocol":
        from hoil.experiments.run.protocols import PROTOCOLS

        if value not in PROTOCOLS:
            raise HoilError(f"{where}: expected one of {', '.join(PROTOCOLS)}, got {value!r}")
        return value
    if key == "settings":  # its values are checked against RunConfig as the cells are made
        if not isinstance(value, dict):
            raise HoilError(f"{where}: expected a table of run settings, got {value!r}")
        return dict(value)
    if not isinstance(value, dict) or not all(isinstance(v, dict) for v in value.values()):
        raise HoilError(f"{where}: expected a table of method -> options, got {value!r}")
    return {str(k): dict(v) for k, v in value.items()}  # method_options


def _text(value: Any, where: str) -> str:
    if not isinstance(value, str) or not value:
        raise HoilError(f"{where}: expected a name, got {value!r}")
    return value


def _method(value: Any, where: str) -> str:
    from hoil.algorithms.registry import METHODS

    name = _text(value, where)
    if name not in METHODS:
        raise HoilError(f"{where}: unknown method {name!r}; known: {', '.join(sorted(METHODS))}")
    return name


def _budget(value: Any, where: str) -> float:
    from hoil.oracle import Budget

    if isinstance(value, bool) or not isinstance(value, int | float | str):
        raise HoilError(f"{where}: expected a number or 'inf', got {value!r}")
    try:
        return Budget.parse(value).ratio
    except HoilError as err:
        raise HoilError(f"{where}: {err}") from None


def _positive(value: Any, where: str) -> int:
    return _integer(value, where, 1, "positive")


def _seed(value: Any, where: str) -> int:
    return _integer(value, where, 0, "non-negative")


def _integer(value: Any, where: str, minimum: int, what: str) -> int:
    if isinstance(value, float) and value.is_integer():
        value = int(value)  # 4e7 in a config file
    if isinstance(value, str) and INTEGER.fullmatch(value.strip()):
        value = int(value)  # digits only: int() would also take "1_0"
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise HoilError(f"{where}: expected a {what} integer, got {value!r}")
    return value
