"""Methods by name, for configs and the command line."""

from __future__ import annotations

import dataclasses
import re
import typing
from collections.abc import Callable
from typing import Any

from hoil.algorithms.adversarial import PRESETS, Adversarial, AdversarialConfig
from hoil.algorithms.bc import BC
from hoil.algorithms.core import Method
from hoil.algorithms.gama import GAMA
from hoil.algorithms.lbc import LBC
from hoil.algorithms.ppo_l import PPOL
from hoil.algorithms.tpil import TPIL
from hoil.errors import OptionError


@dataclasses.dataclass(frozen=True)
class AdversarialPreset:
    """A registered name of the adversarial loop: its preset of :class:`AdversarialConfig`."""

    name: str
    config_class: typing.ClassVar[type] = AdversarialConfig

    @property
    def default_config(self) -> AdversarialConfig:
        return PRESETS[self.name]

    def __call__(self, config: AdversarialConfig | None = None) -> Method:
        return Adversarial(config or self.default_config, self.name)


_FIRST = ("gail", "iw", "iwre", "gail-rand", "iw-rand")
METHODS: dict[str, Callable[..., Method]] = {
    **{name: AdversarialPreset(name) for name in _FIRST},
    BC.name: BC,
    LBC.name: LBC,
    PPOL.name: PPOL,
    TPIL.name: TPIL,
    GAMA.name: GAMA,
    **{name: AdversarialPreset(name) for name in PRESETS if name not in _FIRST},
}
"""Every method by name: ``METHODS[name](config)`` builds one (nothing heavy happens
before ``setup``), so runs, grids and reports ask a built method what it is."""


def make_method(name: str, options: dict[str, Any] | None = None) -> Method:
    """A fresh method object, its config's defaults overridden by ``options``
    (nested dicts for nested configs: ``{"weighting": {"pretrain_steps": 50}}``)."""
    factory = _factory(name)
    config_class = getattr(factory, "config_class", None)
    if config_class is None:
        _check_no_options(name, options or {})
        return factory()
    base = getattr(factory, "default_config", None)
    return factory(build_config(config_class, options or {}, name, base))


def validate_method_options(name: str, options: dict[str, Any]) -> None:
    """Raise :class:`~hoil.errors.OptionError` (one line) unless ``name`` is a method
    and ``options`` (nested dicts, as :func:`make_method` takes them) are its config's
    fields, each of its type (int, float, bool, str, list of ints, nested group) and
    in its range. Builds only the config dataclass: no networks, no env, no data."""
    factory = _factory(name)
    config_class = getattr(factory, "config_class", None)
    if config_class is None:
        _check_no_options(name, options)
    else:
        build_config(config_class, options, name, getattr(factory, "default_config", None))


def _factory(name: str) -> Callable[[], Method]:
    try:
        return METHODS[name]
    except (KeyError, TypeError):
        known = ", ".join(sorted(METHODS))
        raise OptionError(f"unknown method {name!r}; known: {known}") from None


def _check_no_options(name: str, options: Any) -> None:
    if not isinstance(options, dict):
        raise OptionError(f"{name}: options must be a table of KEY = VALUE, got {options!r}")
    if options:
        raise OptionError(f"method {name} takes no options, got {', '.join(map(str, options))}")


def build_config(cls: type, options: dict[str, Any], where: str, base: Any = None) -> Any:
    """``cls(**options)`` for a (nested) config dataclass, each value checked against
    its field's type (and converted: ints to floats, integral floats to ints, lists to
    tuples), its range checked by the dataclass; one-line :class:`OptionError`\\ s that
    name ``where`` and the key. ``base``: an instance of ``cls`` whose values stand where
    ``options`` says nothing (a preset), instead of the dataclass's defaults."""
    if not isinstance(options, dict):
        raise OptionError(f"{where}: options must be a table of KEY = VALUE, got {options!r}")
    known = {f.name: f for f in dataclasses.fields(cls) if f.init}
    types = typing.get_type_hints(cls)
    values = {}
    for key, value in options.items():
        if key not in known:
            raise OptionError(f"{where}: unknown option {key!r}; known: {', '.join(known)}")
        nested_base = None if base is None else getattr(base, key)
        values[key] = _convert(types[key], value, f"{where}.{key}", nested_base)
    try:
        return cls(**values) if base is None else dataclasses.replace(base, **values)
    except (TypeError, ValueError) as err:  # OptionError from __post_init__ is a ValueError
        raise OptionError(f"{where}: {err}") from None


def _convert(kind: Any, value: Any, where: str, base: Any = None) -> Any:
    """``value`` as a field of type ``kind`` holds it, or a one-line OptionError."""
    if dataclasses.is_dataclass(kind):
        if isinstance(value, kind):  # type: ignore[arg-type]  # a config object (Python API)
            return value
        if not isinstance(value, dict):
            raise OptionError(
                f"{where} is a group of options (set {where.partition('.')[2]}.KEY=VALUE), "
                f"got {value!r}"
            )
        return build_config(kind, value, where, base)  # type: ignore[arg-type]
    if isinstance(value, dict):
        leaf = where.partition(".")[2]
        raise OptionError(f"{where} takes a value, not sub-options ({leaf}.{', '.join(value)})")
    if kind is bool:
        if not isinstance(value, bool):
            raise OptionError(f"{where}: expected true or false, got {value!r}")
        return value
    if kind is int:
        number = _number(value)
        if isinstance(number, float) and number.is_integer():
            number = int(number)  # 1e3
        if not isinstance(number, int):
            raise OptionError(f"{where}: expected an integer, got {value!r}")
        return number
    if kind is float:
        number = _number(value)
        try:
            return float(number)  # type: ignore[arg-type]
        except (TypeError, OverflowError):
            raise OptionError(f"{where}: expected a number, got {value!r}") from None
    if kind is str:
        if not isinstance(value, str):
            raise OptionError(f"{where}: expected a name, got {value!r}")
        return value
    if typing.get_origin(kind) is tuple:
        (item, *rest) = typing.get_args(kind)
        if not isinstance(value, list | tuple) or rest != [Ellipsis]:
            raise OptionError(f"{where}: expected a list like [100, 100], got {value!r}")
        return tuple(_convert(item, v, f"{where}[{i}]") for i, v in enumerate(value))
    raise OptionError(f"{where}: cannot be set as an option")  # no such field today


def _number(value: Any) -> int | float | None:
    """An int or float from a number or its text (``"3e-4"``); ``None`` if neither."""
    if isinstance(value, bool):
        return None
    if isinstance(value, int | float):
        return value
    if isinstance(value, str):  # digits and decimals only: int() and float() take "1_0"
        text = value.strip()
        if re.fullmatch(r"[+-]?[0-9]+", text):
            return int(text)
        if re.fullmatch(r"[+-]?([0-9]+(\.[0-9]*)?|\.[0-9]+)([eE][+-]?[0-9]+)?", text):
            return float(text)
    return None
