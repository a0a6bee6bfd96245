"""The versions behind a run, recorded with every result so that it can be reproduced."""

from __future__ import annotations

import platform
from importlib import metadata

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
    return found
