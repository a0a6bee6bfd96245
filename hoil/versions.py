"""The versions behind a run, recorded with every result so that it can be reproduced."""

from __future__ import annotations

import platform
import subprocess
from importlib import metadata
from pathlib import Path

_PACKAGES = (
    "hoil",
    "torch",
    "numpy",
    "gymnasium",
    "mujoco",
    "ale-py",
    "stable_baselines3",
    "minari",
)


def versions() -> dict[str, str]:
    """``{package: version}`` of the packages hoil's numbers depend on, plus Python."""
    found = {"python": platform.python_version()}
    for name in _PACKAGES:
        try:
            found[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            found[name] = "not installed"
    found["hoil_revision"] = revision()
    return found


def revision() -> str:
    """The git commit of the hoil source in use (``+dirty`` with uncommitted changes),
    or ``unknown`` outside a git checkout (an installed wheel)."""
    source = Path(__file__).resolve().parent
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=source, capture_output=True,
                                text=True, timeout=10, check=True).stdout.strip()  # fmt: skip
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                               cwd=source, capture_output=True, text=True, timeout=10,
                               check=True).stdout.strip()  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return commit + ("+dirty" if dirty else "")
