"""What every ``hoil`` command shares: the one-line usage errors, the argument
types (integers in range, seeds, thread counts, names) and ``--option KEY=VALUE``."""

from __future__ import annotations

import argparse
import contextlib
import os
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NoReturn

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


@dataclass(frozen=True)
class SettingFlag:
    """A flag that sets one run setting: ``--evolving 5`` is ``--set data.evolving=5``."""

    flag: str
    path: str
    """The setting's key in a run's ``config.json`` (``data.evolving``)."""
    help: str
    parse: Callable[[str], Any] | None = _positive_int
    """The flag's argument type (``None``: a switch, ``store_true``)."""

    @property
    def dest(self) -> str:
        return self.flag.lstrip("-").replace("-", "_")


RUN_SETTING_FLAGS = (
    SettingFlag("--evolving", "data.evolving", "pi_1 trajectories (both views)"),
    SettingFlag("--expert", "data.expert", "expert, paper or a policy .npz", _name),
    SettingFlag("--pi1", "data.pi1", "pi1, mixture:DELTA or a policy .npz", _name),
    SettingFlag("--segment-steps", "schedule.segment_steps", "env steps between evaluations"),
    SettingFlag("--eval-episodes", "evaluation.episodes", "evaluation episodes per segment"),
    SettingFlag("--diagnostics", "evaluation.diagnostics", "log H/O/N curves (privileged)", None),
    SettingFlag("--n-envs", "ppo.n_envs", "parallel sub-envs"),
)
"""The run settings with flags of their own in ``hoil train`` and ``hoil sweep``
(every other setting: ``--set KEY=VALUE``). A new flag is one line here."""


def add_setting_flags(parser: argparse.ArgumentParser, flags: tuple[SettingFlag, ...]) -> None:
    """Add ``flags`` to ``parser``, each defaulting to "not given" (the config's default)."""
    for setting in flags:
        help_text = f"{setting.help} ({setting.path})"
        if setting.parse is None:
            parser.add_argument(setting.flag, dest=setting.dest, action="store_const",
                                const=True, default=None, help=help_text)  # fmt: skip
        else:
            parser.add_argument(setting.flag, dest=setting.dest, type=setting.parse,
                                default=None, help=help_text)  # fmt: skip


def settings_from_flags(args: argparse.Namespace, flags: tuple[SettingFlag, ...]) -> dict[str, Any]:
    """The given ``flags``' values as nested run settings (``{"data": {"evolving": 5}}``)."""
    settings: dict[str, Any] = {}
    for setting in flags:
        value = getattr(args, setting.dest)
        if value is None:
            continue
        *groups, leaf = setting.path.split(".")
        node = settings
        for group in groups:
            node = node.setdefault(group, {})
        node[leaf] = value
    return settings


def add_cache_flag(parser: argparse.ArgumentParser) -> None:
    """``--cache DIR``: the cache folder of this command (datasets, runs, sweeps, zoo
    runs); :func:`cache_folder` puts it in place while the command runs."""
    parser.add_argument("--cache", type=Path, default=None,
                        help="cache folder (default: $HOIL_CACHE, else ~/.cache/hoil)")  # fmt: skip


@contextlib.contextmanager
def cache_folder(folder: Path | None) -> Iterator[None]:
    """``$HOIL_CACHE`` set to ``folder`` (if given) for the block, and back after it:
    everything that reads the cache, sweep workers included, then sees one folder."""
    from hoil.paths import CACHE_ENV

    if folder is None:
        yield
        return
    before = os.environ.get(CACHE_ENV)
    os.environ[CACHE_ENV] = str(Path(folder).expanduser().resolve())
    try:
        yield
    finally:
        if before is None:
            os.environ.pop(CACHE_ENV, None)
        else:
            os.environ[CACHE_ENV] = before
