"""Range checks of method options, for the config dataclasses' ``__post_init__``."""

from __future__ import annotations

import math

from hoil.errors import OptionError


def check_option_ranges(
    config: object,
    *,
    counts: tuple[str, ...] = (),
    positive: tuple[str, ...] = (),
    non_negative: tuple[str, ...] = (),
    fractions: tuple[str, ...] = (),
    layers: tuple[str, ...] = (),
) -> None:
    """Raise :class:`OptionError` for the first field of ``config`` (a method's config
    dataclass, from its ``__post_init__``) outside its range: ``counts`` integers >= 1,
    ``positive`` finite numbers > 0, ``non_negative`` finite numbers >= 0, ``fractions``
    numbers in (0, 1], ``layers`` sequences of integers >= 1 (hidden-layer widths;
    empty: no hidden layer). A field with another range is checked by its dataclass."""

    def number(value: object) -> bool:
        return isinstance(value, int | float) and not isinstance(value, bool)

    def count(value: object) -> bool:  # below 2**63: what a deque or a tensor size holds
        return isinstance(value, int) and not isinstance(value, bool) and 1 <= value < 2**63

    def fail(name: str, what: str) -> None:
        raise OptionError(f"{name} must be {what}, got {repr(getattr(config, name))[:40]}")

    for name in counts:
        value = getattr(config, name)
        if not count(value):
            huge = isinstance(value, int) and value >= 2**63
            fail(name, "an integer below 2**63" if huge else "an integer >= 1")
    for name in positive:
        value = getattr(config, name)
        if not (number(value) and math.isfinite(value) and value > 0):
            fail(name, "a finite number > 0")
    for name in non_negative:
        value = getattr(config, name)
        if not (number(value) and math.isfinite(value) and value >= 0):
            fail(name, "a finite number >= 0")
    for name in fractions:
        value = getattr(config, name)
        if not (number(value) and 0 < value <= 1):
            fail(name, "a number in (0, 1]")
    for name in layers:
        value = getattr(config, name)
        if not (isinstance(value, tuple | list) and all(count(v) for v in value)):
            fail(name, "a list of layer widths, integers >= 1 (e.g. [100, 100])")
