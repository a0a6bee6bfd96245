"""Where hoil keeps what it generates: the cache folder (datasets, zoo runs)."""

from __future__ import annotations

import os
from pathlib import Path

CACHE_ENV = "HOIL_CACHE"


def cache_dir() -> Path:
    """``$HOIL_CACHE``, else ``$XDG_CACHE_HOME/hoil``, else ``~/.cache/hoil``."""
    if os.environ.get(CACHE_ENV):
        return Path(os.environ[CACHE_ENV]).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base).expanduser() / "hoil"


def datasets_dir(cache: Path | None = None) -> Path:
    """``<cache>/minari``, where hoil keeps its datasets: a Minari root, so with
    ``MINARI_DATASETS_PATH`` set to it ``minari`` lists and loads them by id. Not
    ``<cache>/datasets``, which holds the layout before Minari ids (folders without a
    version), one Minari's listing cannot parse."""
    return (cache or cache_dir()) / "minari"
