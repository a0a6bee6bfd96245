"""What every ``hoil`` command shares: the one-line usage errors, the argument
types (integers in range, seeds, thread counts, names) and ``--option KEY=VALUE``."""

from __future__ import annotations

import argparse
import os
from typing import NoReturn

from hoil.config import INTEGER


class _OneLineParser(argparse.ArgumentParser):
    """argparse, but a usage error is one line (the usage stays in ``--help``)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"hoil: error: {message} (see '{self.prog} --help')\n")


def _int_at_least(minimum: int, what: str, maximum: int | None = None, why: str = ""):
    def parse(text: str) -> int:
        if not INTEGER.fullmatch(text.strip()):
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
