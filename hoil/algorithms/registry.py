"""Methods by name, for configs and the command line."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import MISSING
from typing import Any

from hoil.algorithms.bc import BC
from hoil.algorithms.core import Method
from hoil.algorithms.gail import GAIL, HomogeneousGAIL
from hoil.algorithms.gama import GAMA
from hoil.algorithms.iw import IW
from hoil.algorithms.iwre import IWRE
from hoil.algorithms.lbc import LBC
from hoil.algorithms.ppo_l import PPOL
from hoil.algorithms.rand import GAILRand, IWRand
from hoil.algorithms.tpil import TPIL
from hoil.errors import HoilError

METHODS: dict[str, Callable[[], Method]] = {
    GAIL.name: GAIL,
    IW.name: IW,
    IWRE.name: IWRE,
    GAILRand.name: GAILRand,
    IWRand.name: IWRand,
    BC.name: BC,
    LBC.name: LBC,
    PPOL.name: PPOL,
    TPIL.name: TPIL,
    GAMA.name: GAMA,
    HomogeneousGAIL.name: HomogeneousGAIL,
}


def make_method(name: str, options: dict[str, Any] | None = None) -> Method:
    """A fresh method object, its config's defaults overridden by ``options``
    (nested dicts for nested configs: ``{"weighting": {"pretrain_steps": 50}}``)."""
    try:
        factory = METHODS[name]
    except KeyError:
        raise HoilError(f"unknown method {name!r}; known: {', '.join(sorted(METHODS))}") from None
    config_class = getattr(factory, "config_class", None)
    if config_class is None:
        if options:
            raise HoilError(f"method {name} takes no options, got {sorted(options)}")
        return factory()
    return factory(build_config(config_class, options or {}, name))  # type: ignore[call-arg]


def build_config(cls: type, options: dict[str, Any], where: str) -> Any:
    """``cls(**options)`` for a (nested) dataclass, with one-line errors for bad keys."""
    known = {f.name: f for f in dataclasses.fields(cls)}
    values = {}
    for key, value in options.items():
        if key not in known:
            raise HoilError(f"{where}: unknown option {key!r}; known: {', '.join(known)}")
        default = cls.__dataclass_fields__[key]
        nested = default.default_factory if default.default_factory is not MISSING else None
        if isinstance(value, dict) and nested is not None and dataclasses.is_dataclass(nested()):
            values[key] = build_config(type(nested()), value, f"{where}.{key}")
        else:
            values[key] = tuple(value) if isinstance(value, list) else value
    try:
        return cls(**values)
    except (TypeError, ValueError) as err:
        raise HoilError(f"{where}: {err}") from None
