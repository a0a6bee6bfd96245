"""Settings as dataclass trees, and one way to override any of them.

hoil's settings are frozen dataclasses, nested: a run's
:class:`~hoil.experiments.run.RunConfig` holds its PPO settings
(:class:`~hoil.algorithms.core.PPOConfig`) and its method's options, each
method's config holds its discriminator's, and so on. One mechanism overrides
any field of such a tree from plain values (command-line text, a JSON or TOML
table, a run's own ``config.json``), each value checked against the field's
type and the dataclass's own range checks:

- :func:`parse_assignments`: ``["ppo.learning_rate=1e-4", "evaluation.episodes=5"]``
  -> a nested dict (values read as JSON, else as text), for ``hoil train
  --set``, ``hoil sweep --set`` and ``--option`` (a method's options);
- :func:`build_config`: ``cls`` (or a ``base`` instance) with a nested dict's
  values in place; one-line :class:`~hoil.errors.OptionError`\\ s naming the key.

A new setting is one field on its dataclass: it is then settable by ``--set``,
in a sweep's ``settings`` table and in config files, and recorded in
``config.json``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
import tomllib
import types
import typing
from pathlib import Path
from typing import Any

from hoil.errors import HoilError, OptionError

INTEGER = re.compile(r"[+-]?[0-9]+")
"""Integer text: digits only (``int()`` would also take ``"1_0"``)."""
DECIMAL = re.compile(r"[+-]?([0-9]+(\.[0-9]*)?|\.[0-9]+)([eE][+-]?[0-9]+)?")
"""A plain decimal: no underscores, no hex, no ``nan``/``inf`` spellings."""
_INFINITY = frozenset({"inf", "+inf", "infinity"})


def parse_assignments(pairs: list[str], flag: str = "--set") -> dict[str, Any]:
    """``["weighting.pretrain_steps=50", ...]`` -> nested dict (values as JSON, else text).

    A key given twice, or both as a value and as a group (``update_every=1`` and
    ``update_every.x=2``), is an error; the values' types and ranges are checked
    by :func:`build_config` against the dataclass they are for. A JSON number too
    large for a float (``1e309``) is an error, not infinity (write ``inf``).
    """
    options: dict[str, Any] = {}
    for pair in pairs:
        key, sep, text = pair.partition("=")
        parts = key.split(".")
        if not sep or not all(part.strip() for part in parts):
            raise OptionError(f"{flag} expects KEY=VALUE (KEY like a.b), got {pair!r}")
        try:
            value = json.loads(text, parse_float=_finite_float, parse_constant=_text_constant)
        except ValueError:
            value = text
        node = options
        for depth, part in enumerate(parts[:-1]):
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise OptionError(
                    f"{flag} {pair!r}: {'.'.join(parts[: depth + 1])} was given a value, "
                    "so it has no sub-options"
                )
        if isinstance(node.get(parts[-1]), dict):
            raise OptionError(f"{flag} {pair!r}: {key} already has sub-options ({key}.KEY=...)")
        if parts[-1] in node:
            raise OptionError(f"{flag} {key} given twice (the second: {pair!r})")
        node[parts[-1]] = value
    return options


def merged(base: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    """``base`` with ``overrides`` in place, nested tables merged key by key."""
    out = dict(base)
    for key, value in overrides.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merged(out[key], value)
        else:
            out[key] = value
    return out


def _finite_float(text: str) -> Any:
    value = float(text)
    return text if math.isinf(value) else value  # kept as text: refused where a number goes


def _text_constant(text: str) -> Any:
    # NaN stays a number, for the field's range check to name; Infinity and -Infinity
    # become text, which a float field reads as inf (or refuses) like any other text.
    return math.nan if text == "NaN" else text


def read_table_file(path: str | Path, what: str, holding: str = "settings") -> dict[str, Any]:
    """The table of a ``.toml`` or ``.json`` file (any other suffix: JSON), with
    one-line :class:`~hoil.errors.HoilError`\\ s naming the file: unreadable, not
    valid, not a table. A number too large for a float (``1e309``) is refused, not
    read as infinity, and so are JSON's ``NaN``/``Infinity`` (write ``"inf"``)."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as err:
        raise HoilError(f"{path}: cannot read the {what} ({err.strerror})") from None
    except UnicodeError:
        raise HoilError(f"{path}: the {what} is not text") from None
    try:
        if path.suffix == ".toml":
            raw = tomllib.loads(text, parse_float=_file_float)
        else:
            raw = json.loads(text, parse_float=_file_float, parse_constant=_file_constant)
    except (ValueError, tomllib.TOMLDecodeError) as err:
        kind = "TOML" if path.suffix == ".toml" else "JSON"
        raise HoilError(f"{path}: not valid {kind} ({err})") from None
    if not isinstance(raw, dict):
        raise HoilError(f"{path}: expected a table of {holding}")
    return raw


def _file_float(text: str) -> float:
    value = float(text)
    if math.isinf(value):
        raise ValueError(f"number {text} is too large for a float (write 'inf' if you mean it)")
    return value


def _file_constant(text: str) -> float:
    raise ValueError(f"{text} is not a number a config may hold (write 'inf' as a string)")


def build_config(cls: type, options: dict[str, Any], where: str, base: Any = None) -> Any:
    """``cls(**options)`` for a (nested) config dataclass, each value checked against
    its field's type (and converted: ints to floats, integral floats to ints, lists to
    tuples), its range checked by the dataclass; one-line :class:`OptionError`\\ s that
    name ``where`` and the key. ``base``: an instance of ``cls`` whose values stand where
    ``options`` says nothing (a preset, a run's defaults), instead of the dataclass's."""
    if not isinstance(options, dict):
        raise OptionError(f"{where}: options must be a table of KEY = VALUE, got {options!r}")
    known = {f.name: f for f in dataclasses.fields(cls) if f.init}
    hints = typing.get_type_hints(cls)
    values = {}
    for key, value in options.items():
        if key not in known:
            raise OptionError(f"{where}: unknown option {key!r}; known: {', '.join(known)}")
        nested_base = None if base is None else getattr(base, key)
        values[key] = _convert(hints[key], value, _join(where, key), nested_base)
    try:
        return cls(**values) if base is None else dataclasses.replace(base, **values)
    except (TypeError, ValueError) as err:  # OptionError from __post_init__ is a ValueError
        raise OptionError(f"{where}: {err}") from None


def _join(where: str, key: str) -> str:
    """``iwre.weighting`` + ``clip``; after a flag, a space: ``--set ppo.gamma``."""
    return f"{where} {key}" if where.startswith("--") and " " not in where else f"{where}.{key}"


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
    origin, args = typing.get_origin(kind), typing.get_args(kind)
    if origin in (typing.Union, types.UnionType) and type(None) in args:  # X | None
        if value is None or (isinstance(value, str) and value.strip().lower() in ("none", "null")):
            return None
        (inner,) = [arg for arg in args if arg is not type(None)]
        return _convert(inner, value, where, base)
    if origin is dict:  # a free table (a run's method options: their method checks them)
        if not isinstance(value, dict):
            raise OptionError(f"{where}: expected a table of KEY = VALUE, got {value!r}")
        return merged(dict(base or {}), value)  # nested tables merged key by key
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
        number = _number(value, infinity=True)
        if number is None:
            raise OptionError(f"{where}: expected a number, got {value!r}")
        return float(number)
    if kind is str:
        if not isinstance(value, str):
            raise OptionError(f"{where}: expected a name, got {value!r}")
        return value
    if origin is tuple:
        (item, *rest) = args
        if not isinstance(value, list | tuple) or rest != [Ellipsis]:
            raise OptionError(f"{where}: expected a list like [100, 100], got {value!r}")
        return tuple(_convert(item, v, f"{where}[{i}]") for i, v in enumerate(value))
    raise OptionError(f"{where}: cannot be set as an option")  # no such field today


def _number(value: Any, infinity: bool = False) -> int | float | None:
    """An int or float from a number or its text (``"3e-4"``; ``"inf"`` where
    ``infinity``); ``None`` if neither, and for text too large for a float (``1e309``)."""
    if isinstance(value, bool):
        return None
    if isinstance(value, int | float):
        return value
    if isinstance(value, str):  # digits and decimals only: int() and float() take "1_0"
        text = value.strip()
        if INTEGER.fullmatch(text):
            return int(text)
        if DECIMAL.fullmatch(text) and not math.isinf(float(text)):
            return float(text)
        if infinity and text.lower() in _INFINITY:
            return math.inf
    return None
