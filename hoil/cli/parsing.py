"""What every ``hoil`` command shares: the one-line usage errors, the argument
types (integers in range, seeds, thread counts, names) and ``--option KEY=VALUE``."""

from __future__ import annotations

import argparse
import json
import os
import re
from typing import Any, NoReturn

from hoil.errors import HoilError


class _OneLineParser(argparse.ArgumentParser):
    """argparse, but a usage error is one line (the usage stays in ``--help``)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"hoil: error: {message} (see '{self.prog} --help')\n")


def _int_at_least(minimum: int, what: str, maximum: int | None = None, why: str = ""):
    def parse(text: str) -> int:
        if not re.fullmatch(r"[+-]?[0-9]+", text.strip()):  # int() would take "1_0"
            raise argparse.ArgumentTypeError(f"expected a {what} integer, got {text!r}")
        value = int(text)
        if value < minimum:
            raise argparse.ArgumentTypeError(f"expected a {what} integer, got {value}")
        if maximum is not None and value > maximum:
            raise argparse.ArgumentTypeError(f"expected at most {maximum:,}{why}, got {value:,}")
        return value

    return parse


def _name(text: str) -> str:
    if not text.strip():
        raise argparse.ArgumentTypeError(f"expected a name or a path, got {text!r}")
    return text


_positive_int = _int_at_least(1, "positive")
_seed = _int_at_least(0, "non-negative", 2**32 - 1, " (the seeds numpy takes)")
_threads = _int_at_least(
    1, "positive", 4 * (os.cpu_count() or 1), " (4 per CPU core of this machine)"
)
_reps = _int_at_least(1, "positive", 1_000_000)  # 10^8 resamples take minutes


def _options(pairs: list[str]) -> dict[str, Any]:
    """``["weighting.pretrain_steps=50", ...]`` -> nested dict (values as JSON, else text).

    A key given twice, or both as a value and as a group (``update_every=1`` and
    ``update_every.x=2``), is an error; the values' types and ranges are the
    method's to check (:func:`~hoil.algorithms.registry.validate_method_options`)."""
    options: dict[str, Any] = {}
    for pair in pairs:
        key, sep, text = pair.partition("=")
        parts = key.split(".")
        if not sep or not all(part.strip() for part in parts):
            raise HoilError(f"--option expects KEY=VALUE (KEY like a.b), got {pair!r}")
        try:
            value = json.loads(text)
        except ValueError:
            value = text
        node = options
        for depth, part in enumerate(parts[:-1]):
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise HoilError(
                    f"--option {pair!r}: {'.'.join(parts[: depth + 1])} was given a value, "
                    "so it has no sub-options"
                )
        if isinstance(node.get(parts[-1]), dict):
            raise HoilError(f"--option {pair!r}: {key} already has sub-options ({key}.KEY=...)")
        if parts[-1] in node:
            raise HoilError(f"--option {key} given twice (the second: {pair!r})")
        node[parts[-1]] = value
    return options
