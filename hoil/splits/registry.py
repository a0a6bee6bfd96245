"""The built-in split files and name resolution.

Names resolve as follows (case-insensitive):

- ``"Hopper-v4"``: the built-in split of that exact name;
- ``"Hopper"``: the built-in split of that family with the highest version
  (v5 for MuJoCo: Gymnasium's maintained envs; v4 stays available);
- a path to a JSON file (``my_splits.json``, anything ending in ``.json`` or
  containing a path separator): the only split in that file, or
  ``my_splits.json#Hopper-v5`` to pick one of several.

A user's own split file therefore works wherever a split name does.
"""

from __future__ import annotations

import os
import re
from dataclasses import replace
from functools import cache
from pathlib import Path

from hoil.errors import SplitError
from hoil.splits.model import IndexSplit, Split, SplitFile, read_split_file


def builtin_splits_dir() -> Path:
    """The folder of the shipped split files.

    A wheel installs ``observation_splits/`` as ``hoil/observation_splits/``
    (``package-dir`` in pyproject.toml); a source checkout or an editable install
    reads the top-level folder of the repository.
    """
    package = Path(__file__).resolve().parents[1]
    for folder in (package / "observation_splits", package.parent / "observation_splits"):
        if any(folder.glob("*.json")):
            return folder
    raise SplitError(f"{package}: no built-in split files found; reinstall hoil")


@cache
def builtin_split_files() -> tuple[SplitFile, ...]:
    """Every split file shipped in ``observation_splits/``, parsed and validated."""
    return tuple(read_split_file(p) for p in sorted(builtin_splits_dir().glob("*.json")))


def list_splits() -> tuple[Split, ...]:
    """All built-in splits, in file then file-order."""
    return tuple(s for f in builtin_split_files() for s in f.splits)


def _version(split: Split) -> int:
    return int(split.name.rsplit("-v", 1)[1])


def _from_file(spec: str) -> Split:
    path, _, wanted = spec.partition("#")
    split_file = read_split_file(path)
    if wanted:
        for split in split_file.splits:
            if split.name.lower() == wanted.lower():
                return split
        names = ", ".join(s.name for s in split_file.splits)
        raise SplitError(f"{path}: no split named {wanted!r} (it has: {names})")
    if len(split_file.splits) > 1:
        names = ", ".join(s.name for s in split_file.splits)
        raise SplitError(
            f"{path}: holds {len(split_file.splits)} splits ({names}); pick one with {path}#NAME"
        )
    return split_file.splits[0]


FULL_SUFFIX = ".full"
_FULL_RE = re.compile(r"(?P<family>[A-Za-z][A-Za-z0-9_]*)\.full(?:-v(?P<version>\d+))?")
"""``Hopper.full`` / ``Hopper.full-v5``: the homogeneous split of a built-in index split."""


def homogeneous_split(split: IndexSplit) -> IndexSplit:
    """Both views are the full observation: the homogeneous setting of ordinary
    imitation learning, for sanity checks against the literature (GAIL)."""
    family, _, version = split.name.rpartition("-v")
    everything = tuple(range(split.observation_size))
    return replace(
        split,
        name=f"{family}{FULL_SUFFIX}-v{version}",
        expert_indices=everything,
        learner_indices=everything,
        source=f"homogeneous: both views are the full observation of {split.name}",
    )


def base_split_name(name: str) -> str:
    """The built-in split a homogeneous split derives from (``Hopper.full-v5`` -> ``Hopper-v5``)."""
    return name.replace(f"{FULL_SUFFIX}-v", "-v")


def load_split(spec: str | os.PathLike[str] | Split) -> Split:
    """Resolve a split name, family name or file path to a validated split.

    ``<name>.full`` (``Hopper.full``, ``Hopper.full-v5``) gives the homogeneous
    split of a built-in index split (:func:`homogeneous_split`).

    Raises:
        SplitError: unknown name, or any validation error of the file.
    """
    if isinstance(spec, os.PathLike):
        return _from_file(os.fspath(spec))
    if not isinstance(spec, str):
        return spec
    path = spec.partition("#")[0]
    if path.endswith(".json") or os.sep in path:  # a file; a bare word is a split name
        return _from_file(spec)
    full = _FULL_RE.fullmatch(spec)
    if full:
        base = load_split(full["family"] + (f"-v{full['version']}" if full["version"] else ""))
        if not isinstance(base, IndexSplit):
            raise SplitError(f"{spec}: only index splits have a homogeneous (.full) form")
        return homogeneous_split(base)
    splits = list_splits()
    key = spec.lower()
    for split in splits:
        if split.name.lower() == key:
            return split
    family = [s for s in splits if s.family.lower() == key]
    if family:
        return max(family, key=_version)
    known = ", ".join(sorted({s.family for s in splits}))
    raise SplitError(
        f"unknown split {spec!r}: not a file, and no built-in split of that name "
        f"(families: {known}; add -v4/-v5 for a version)"
    )
