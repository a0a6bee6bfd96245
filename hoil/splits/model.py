"""Split definitions as typed, validated values, and their JSON schema.

A *split* says how one environment state is seen twice: by the expert (O_E) and
by the learner (O_L). Two kinds exist:

- :class:`IndexSplit` (MuJoCo): both views are disjoint subsets of the indices of
  the env's flat observation vector, ``o_E = obs[expert_indices]``,
  ``o_L = obs[learner_indices]``.
- :class:`AtariSplit`: the expert sees stacked, preprocessed grey frames, the
  learner the 128-byte console RAM of the very same step.

A split file (``observation_splits/*.json`` or a user's own) looks like::

    {"format": "hoil-observation-splits", "format_version": 1,
     "suite": "mujoco-v4", "description": "...", "source": "...",
     "splits": [{"name": "Hopper-v4", "kind": "indices", "env_id": "Hopper-v4",
                 "observation_size": 11, "expert_indices": [1, 3, 6, 7, 9, 10],
                 "learner_indices": [0, 2, 4, 5, 8],
                 "feature_names": ["rootz (torso height)", ...]}]}

Parsing is strict: an unknown field, a wrong type or an inconsistent index list
raises :class:`~hoil.errors.SplitError` with one line naming the file and the
field (``splits[0].expert_indices[3]``), so that a typo never becomes a silent
wrong run.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hoil.errors import SplitError
from hoil.io import atomic_write_text

FORMAT_NAME = "hoil-observation-splits"
FORMAT_VERSION = 1
_NAME_RE = re.compile(r"[A-Za-z][A-Za-z0-9_.]*-v\d+")  # used with fullmatch


@dataclass(frozen=True)
class IndexSplit:
    """An index split of a flat vector observation (MuJoCo).

    Attributes:
        name: registry name, ``<Family>-v<N>``, e.g. ``"Hopper-v5"``.
        env_id: the gymnasium id whose observation the indices address.
        observation_size: length of that env's observation vector.
        expert_indices: indices of O_E, sorted, unique; shape ``(d_E,)``.
        learner_indices: indices of O_L, sorted, unique, disjoint from O_E.
        feature_names: optional meaning of each of the ``observation_size``
            indices (empty when the file does not document them).
        source: where the indices come from (paper table, derivation).
        origin: the file it was read from (for error messages).
    """

    name: str
    env_id: str
    observation_size: int
    expert_indices: tuple[int, ...]
    learner_indices: tuple[int, ...]
    feature_names: tuple[str, ...] = ()
    source: str = ""
    origin: str = "<memory>"

    kind = "indices"

    @property
    def family(self) -> str:
        """The env family without version, e.g. ``"Hopper"``."""
        return self.name.rsplit("-v", 1)[0]

    @property
    def expert_shape(self) -> tuple[int, ...]:
        return (len(self.expert_indices),)

    @property
    def learner_shape(self) -> tuple[int, ...]:
        return (len(self.learner_indices),)

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "name": self.name,
            "kind": self.kind,
            "env_id": self.env_id,
            "observation_size": self.observation_size,
            "expert_indices": list(self.expert_indices),
            "learner_indices": list(self.learner_indices),
        }
        if self.feature_names:
            out["feature_names"] = list(self.feature_names)
        if self.source:
            out["source"] = self.source
        return out


@dataclass(frozen=True)
class AtariSplit:
    """Pixels for the expert, RAM for the learner, from one ALE instance.

    The expert view is the standard DQN preprocessing (Mnih et al. 2015, as in
    gymnasium's ``AtariPreprocessing``): up to ``noop_max`` no-op starts, frame
    skip ``frame_skip`` with max-pooling over the last two frames, grey,
    ``screen_size`` x ``screen_size``, ``frame_stack`` frames stacked first:
    shape ``(frame_stack, screen_size, screen_size)``, uint8. The learner view
    is the 128-byte RAM after the same step, shape ``(128,)``, uint8.

    Attributes:
        ale: keyword arguments for ``gymnasium.make(env_id, ...)`` that fix the
            ALE settings (``frameskip=1`` because the preprocessing skips,
            ``repeat_action_probability``, ``full_action_space``).
    """

    name: str
    env_id: str
    noop_max: int = 30
    frame_skip: int = 4
    screen_size: int = 84
    frame_stack: int = 4
    ale: tuple[tuple[str, Any], ...] = ()
    source: str = ""
    origin: str = "<memory>"

    kind = "atari"
    ram_size = 128

    @property
    def family(self) -> str:
        return self.name.rsplit("-v", 1)[0]

    @property
    def expert_shape(self) -> tuple[int, ...]:
        return (self.frame_stack, self.screen_size, self.screen_size)

    @property
    def learner_shape(self) -> tuple[int, ...]:
        return (self.ram_size,)

    @property
    def ale_kwargs(self) -> dict[str, Any]:
        return dict(self.ale)

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "name": self.name,
            "kind": self.kind,
            "env_id": self.env_id,
            "ale": self.ale_kwargs,
            "expert_view": {
                "type": "frames",
                "noop_max": self.noop_max,
                "frame_skip": self.frame_skip,
                "screen_size": self.screen_size,
                "frame_stack": self.frame_stack,
                "grayscale": True,
                "max_pool_last_two_frames": True,
                "shape": list(self.expert_shape),
                "dtype": "uint8",
            },
            "learner_view": {"type": "ram", "shape": [self.ram_size], "dtype": "uint8"},
        }
        if self.source:
            out["source"] = self.source
        return out


Split = IndexSplit | AtariSplit


@dataclass(frozen=True)
class SplitFile:
    """The parsed content of one split file."""

    path: str
    suite: str
    description: str
    source: str
    splits: tuple[Split, ...]

    def to_dict(self) -> dict[str, Any]:
        return {
            "format": FORMAT_NAME,
            "format_version": FORMAT_VERSION,
            "suite": self.suite,
            "description": self.description,
            "source": self.source,
            "splits": [self._split_dict(s) for s in self.splits],
        }

    def _split_dict(self, split: Split) -> dict[str, Any]:
        out = split.to_dict()
        if out.get("source") == self.source:
            del out["source"]  # inherited from the file; no need to repeat it
        return out


# --------------------------------------------------------------------------- parsing


class _Where:
    """Builds one-line error messages that name the file and the field."""

    def __init__(self, origin: str) -> None:
        self.origin = origin

    def fail(self, field: str, problem: str) -> SplitError:
        return SplitError(f"{self.origin}: {field}: {problem}")


def _require(obj: dict[str, Any], key: str, where: _Where, field: str) -> Any:
    if key not in obj:
        raise where.fail(field, f"missing required field {key!r}")
    return obj[key]


def _check_keys(obj: dict[str, Any], allowed: set[str], where: _Where, field: str) -> None:
    unknown = sorted(set(obj) - allowed)
    if unknown:
        raise where.fail(field, f"unknown field {unknown[0]!r} (allowed: {sorted(allowed)})")


def _as_str(value: Any, where: _Where, field: str) -> str:
    if not isinstance(value, str) or not value.strip():
        raise where.fail(field, f"expected a non-empty string, got {value!r}")
    return value


def _as_text(value: Any, where: _Where, field: str) -> str:
    """Free text: a string, possibly empty."""
    if not isinstance(value, str):
        raise where.fail(field, f"expected a string, got {value!r}")
    return value


def _as_int(value: Any, where: _Where, field: str, minimum: int | None = None) -> int:
    # bool is an int subclass and 3.0 is not an index: both are rejected.
    if isinstance(value, bool) or not isinstance(value, int):
        raise where.fail(field, f"expected an integer, got {value!r}")
    if minimum is not None and value < minimum:
        raise where.fail(field, f"must be >= {minimum}, got {value}")
    return value


def _as_object(value: Any, where: _Where, field: str) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise where.fail(field, f"expected an object, got {type(value).__name__}")
    return value


def _as_indices(value: Any, size: int, where: _Where, field: str) -> tuple[int, ...]:
    if not isinstance(value, list) or not value:
        raise where.fail(field, "expected a non-empty list of integer indices")
    seen: set[int] = set()
    for i, item in enumerate(value):
        index = _as_int(item, where, f"{field}[{i}]")
        if not 0 <= index < size:
            raise where.fail(
                f"{field}[{i}]", f"index {index} out of range for observation_size {size}"
            )
        if index in seen:
            raise where.fail(f"{field}[{i}]", f"duplicate index {index}")
        seen.add(index)
    return tuple(sorted(value))


def _parse_name(value: Any, where: _Where, field: str) -> str:
    name = _as_str(value, where, field)
    if not _NAME_RE.fullmatch(name):
        raise where.fail(field, f"name {name!r} must look like 'Family-vN', e.g. 'Hopper-v5'")
    return name


def _check_version(name: str, env_id: str, where: _Where, field: str) -> None:
    """The name's ``-vN`` must be the env id's: a split addresses one env version."""
    env_version = re.search(r"-v(\d+)$", env_id)
    name_version = name.rsplit("-v", 1)[1]
    if env_version and env_version.group(1) != name_version:
        raise where.fail(
            f"{field}.env_id",
            f"split {name!r} is for version v{name_version}, "
            f"but env_id {env_id!r} is v{env_version.group(1)}",
        )


def _parse_index_split(raw: dict[str, Any], where: _Where, field: str, src: str) -> IndexSplit:
    allowed = {
        "name",
        "kind",
        "env_id",
        "observation_size",
        "expert_indices",
        "learner_indices",
        "feature_names",
        "source",
    }
    _check_keys(raw, allowed, where, field)
    name = _parse_name(_require(raw, "name", where, field), where, f"{field}.name")
    env_id = _as_str(_require(raw, "env_id", where, field), where, f"{field}.env_id")
    _check_version(name, env_id, where, field)
    size = _as_int(
        _require(raw, "observation_size", where, field), where, f"{field}.observation_size", 1
    )
    expert = _as_indices(
        _require(raw, "expert_indices", where, field), size, where, f"{field}.expert_indices"
    )
    learner = _as_indices(
        _require(raw, "learner_indices", where, field), size, where, f"{field}.learner_indices"
    )
    overlap = sorted(set(expert) & set(learner))
    if overlap:
        raise where.fail(
            f"{field}.learner_indices",
            f"index {overlap[0]} is in both views; expert and learner views must be disjoint",
        )
    names: tuple[str, ...] = ()
    if "feature_names" in raw:
        value = raw["feature_names"]
        if not isinstance(value, list) or len(value) != size:
            raise where.fail(
                f"{field}.feature_names", f"expected a list of {size} strings (one per index)"
            )
        names = tuple(_as_str(v, where, f"{field}.feature_names[{i}]") for i, v in enumerate(value))
    source = _as_str(raw["source"], where, f"{field}.source") if "source" in raw else src
    return IndexSplit(name, env_id, size, expert, learner, names, source, where.origin)


def _parse_atari_split(raw: dict[str, Any], where: _Where, field: str, src: str) -> AtariSplit:
    _check_keys(
        raw,
        {"name", "kind", "env_id", "ale", "expert_view", "learner_view", "source"},
        where,
        field,
    )
    name = _parse_name(_require(raw, "name", where, field), where, f"{field}.name")
    env_id = _as_str(_require(raw, "env_id", where, field), where, f"{field}.env_id")
    _check_version(name, env_id, where, field)
    ale = _as_object(_require(raw, "ale", where, field), where, f"{field}.ale")
    _check_keys(
        ale, {"frameskip", "repeat_action_probability", "full_action_space"}, where, f"{field}.ale"
    )
    if _as_int(ale.get("frameskip", 1), where, f"{field}.ale.frameskip") != 1:
        raise where.fail(f"{field}.ale.frameskip", "must be 1: the preprocessing does the skip")
    sticky = ale.get("repeat_action_probability", 0.0)
    if isinstance(sticky, bool) or not isinstance(sticky, int | float) or not 0 <= sticky <= 1:
        raise where.fail(f"{field}.ale.repeat_action_probability", "expected a number in [0, 1]")
    if not isinstance(ale.get("full_action_space", False), bool):
        raise where.fail(f"{field}.ale.full_action_space", "expected true or false")
    view = _as_object(_require(raw, "expert_view", where, field), where, f"{field}.expert_view")
    vf = f"{field}.expert_view"
    _check_keys(
        view,
        {
            "type",
            "noop_max",
            "frame_skip",
            "screen_size",
            "frame_stack",
            "grayscale",
            "max_pool_last_two_frames",
            "shape",
            "dtype",
        },
        where,
        vf,
    )
    if view.get("type") != "frames":
        raise where.fail(f"{vf}.type", "expected 'frames'")
    if (
        view.get("grayscale", True) is not True
        or view.get("max_pool_last_two_frames", True) is not True
    ):
        raise where.fail(vf, "only grey, max-pooled frames are supported")
    noop = _as_int(view.get("noop_max", 30), where, f"{vf}.noop_max", 0)
    skip = _as_int(view.get("frame_skip", 4), where, f"{vf}.frame_skip", 1)
    screen = _as_int(view.get("screen_size", 84), where, f"{vf}.screen_size", 8)
    stack = _as_int(view.get("frame_stack", 4), where, f"{vf}.frame_stack", 1)
    shape = view.get("shape", [stack, screen, screen])
    if not _is_int_list(shape) or shape != [stack, screen, screen]:
        raise where.fail(f"{vf}.shape", f"expected [{stack}, {screen}, {screen}]")
    if view.get("dtype", "uint8") != "uint8":
        raise where.fail(f"{vf}.dtype", "expected 'uint8'")
    lf = f"{field}.learner_view"
    ram = _as_object(_require(raw, "learner_view", where, field), where, lf)
    _check_keys(ram, {"type", "shape", "dtype"}, where, lf)
    shape = ram.get("shape", [128])
    if ram.get("type") != "ram" or not _is_int_list(shape) or shape != [128]:
        raise where.fail(lf, "expected {'type': 'ram', 'shape': [128]}")
    if ram.get("dtype", "uint8") != "uint8":
        raise where.fail(f"{lf}.dtype", "expected 'uint8'")
    source = _as_str(raw["source"], where, f"{field}.source") if "source" in raw else src
    ale_items = tuple(sorted({"frameskip": 1, **ale}.items()))
    return AtariSplit(name, env_id, noop, skip, screen, stack, ale_items, source, where.origin)


def parse_split_file(data: Any, origin: str) -> SplitFile:
    """Validate the decoded JSON of one split file.

    Args:
        data: the object from ``json.load``.
        origin: a label for error messages, usually the file path.

    Raises:
        SplitError: one line naming ``origin`` and the offending field.
    """
    where = _Where(origin)
    root = _as_object(data, where, "<root>")
    _check_keys(
        root,
        {"format", "format_version", "suite", "description", "source", "splits"},
        where,
        "<root>",
    )
    if _require(root, "format", where, "<root>") != FORMAT_NAME:
        raise where.fail("format", f"expected {FORMAT_NAME!r}")
    version = _as_int(_require(root, "format_version", where, "<root>"), where, "format_version")
    if version != FORMAT_VERSION:
        raise where.fail("format_version", f"unsupported version {version} (this hoil reads 1)")
    suite = _as_str(_require(root, "suite", where, "<root>"), where, "suite")
    description = _as_text(root.get("description", ""), where, "description")
    source = _as_text(root.get("source", ""), where, "source")
    raw_splits = _require(root, "splits", where, "<root>")
    if not isinstance(raw_splits, list) or not raw_splits:
        raise where.fail("splits", "expected a non-empty list of splits")
    splits: list[Split] = []
    names: set[str] = set()
    for i, raw in enumerate(raw_splits):
        field = f"splits[{i}]"
        raw = _as_object(raw, where, field)
        kind = _require(raw, "kind", where, field)
        if kind == "indices":
            split: Split = _parse_index_split(raw, where, field, source)
        elif kind == "atari":
            split = _parse_atari_split(raw, where, field, source)
        else:
            raise where.fail(f"{field}.kind", f"expected 'indices' or 'atari', got {kind!r}")
        if split.name.lower() in names:  # names resolve case-insensitively
            raise where.fail(f"{field}.name", f"duplicate split name {split.name!r}")
        names.add(split.name.lower())
        splits.append(split)
    return SplitFile(origin, suite, description, source, tuple(splits))


def read_split_file(path: str | Path) -> SplitFile:
    """Read and validate a split file from disk (see :func:`parse_split_file`)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SplitError(f"{path}: no such split file") from None
    except (OSError, UnicodeDecodeError) as err:
        raise SplitError(f"{path}: cannot read split file ({err})") from None
    try:
        data = json.loads(
            text, parse_constant=_reject_constant, object_pairs_hook=_reject_duplicate_keys
        )
    except json.JSONDecodeError as err:
        raise SplitError(
            f"{path}: malformed JSON at line {err.lineno} column {err.colno}: {err.msg}"
        ) from None
    except (ValueError, RecursionError) as err:
        raise SplitError(f"{path}: malformed JSON: {err}") from None
    return parse_split_file(data, str(path))


def _is_int_list(value: Any) -> bool:
    return isinstance(value, list) and all(
        isinstance(v, int) and not isinstance(v, bool) for v in value
    )


def _reject_duplicate_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    keys = [k for k, _ in pairs]
    for key in keys:
        if keys.count(key) > 1:
            raise ValueError(f"duplicate key {key!r}")
    return dict(pairs)


def _reject_constant(name: str) -> float:
    # NaN / Infinity are not JSON; Python's json accepts them unless told not to.
    raise ValueError(f"non-standard constant {name}")


def write_split_file(split_file: SplitFile, path: str | Path) -> None:
    """Write a split file atomically (temporary file, then rename)."""
    atomic_write_text(Path(path), dumps_readable(split_file.to_dict()) + "\n")


def dumps_readable(value: Any, indent: str = "") -> str:
    """JSON with one field per line but each list of scalars on a single line."""
    inner = indent + "  "
    if isinstance(value, dict):
        fields = [f"{inner}{json.dumps(k)}: {dumps_readable(v, inner)}" for k, v in value.items()]
        return "{\n" + ",\n".join(fields) + "\n" + indent + "}"
    if isinstance(value, list) and any(isinstance(v, dict | list) for v in value):
        items = [inner + dumps_readable(v, inner) for v in value]
        return "[\n" + ",\n".join(items) + "\n" + indent + "]"
    return json.dumps(value)
