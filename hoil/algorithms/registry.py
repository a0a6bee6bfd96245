"""Methods by name, for configs and the command line."""

from __future__ import annotations

import dataclasses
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
from hoil.config import build_config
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

PAPER_METHODS: tuple[str, ...] = (*_FIRST, BC.name, LBC.name, PPOL.name, TPIL.name, GAMA.name)
"""The methods of the paper's comparison (Fig. 6), what the method-comparison preset
runs; the other registered names are variants (``iwre-fill``) and the homogeneous
baseline (``gail-homogeneous``)."""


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


def method_option_names(name: str) -> frozenset[str]:
    """The top-level option names of method ``name`` (its config's fields; none for
    a method without options)."""
    config_class = getattr(_factory(name), "config_class", None)
    if config_class is None:
        return frozenset()
    return frozenset(f.name for f in dataclasses.fields(config_class))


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
