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
