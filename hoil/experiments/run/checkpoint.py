"""A run's checkpoint: saved at the end of every segment, read back and checked on a resume.

Checkpoint folder (``<run>/checkpoint/``)::

    model-NNNNN.zip        the PPO learner (weights, optimiser)
    normalizer-NNNNN.pkl   the observation and return normalisers
    method-NNNNN.pt        the method's state (discriminators, buffers, ...)
    oracle-NNNNN.npz       the query oracle (budget, counters, the views it holds)
    rng-NNNNN.pt           every random generator (torch, numpy, python, the method's)
    sb3-NNNNN.pkl          SB3's logger state (see :mod:`hoil.experiments.run.logs`)
    state.json             segment, step, metric rows, each file's SHA-256; written
                           last, so a checkpoint is complete once it names its files

Every file is checked against its checksum before it is read; an unusable file
is a one-line :class:`~hoil.errors.HoilError` that names it.
"""

from __future__ import annotations

import hashlib
import io
import json
import pickle
import random
from pathlib import Path
from typing import Any

import numpy as np
import torch

from hoil.errors import HoilError
from hoil.experiments.run.logs import check_logger_state
from hoil.io import atomic_write, atomic_write_text


def rng_state(generator: torch.Generator) -> dict[str, Any]:
    return {
        "torch": torch.get_rng_state(),
        "numpy": np.random.get_state(),
        "python": random.getstate(),
        "method": generator.get_state(),
    }


def set_rng_state(state: dict[str, Any], generator: torch.Generator) -> None:
    torch.set_rng_state(state["torch"])
    np.random.set_state(state["numpy"])
    random.setstate(state["python"])
    generator.set_state(state["method"])


def torch_bytes(obj: Any) -> bytes:
    buffer = io.BytesIO()
    torch.save(obj, buffer)
    return buffer.getvalue()


def sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def state_checksum(state: dict[str, Any]) -> str:
    """The checksum of ``state.json``'s own content (every key but ``checksum``)."""
    content = {k: v for k, v in state.items() if k != "checksum"}
    return sha256(json.dumps(content, sort_keys=True).encode("utf-8"))


def one_line(err: BaseException) -> str:
    lines = str(err).strip().splitlines()
    first = lines[0].strip() if lines else ""
    first = first if len(first) <= 200 else first[:197] + "..."
    return f"{type(err).__name__}: {first}" if first else type(err).__name__


def save_checkpoint(
    out: Path,
    segment: int,
    rows: list[dict[str, Any]],
    model: Any,
    method: Any,
    oracle: Any,
    generator: torch.Generator,
    log_state: dict[str, Any],
    sb3_rows: int,
) -> None:
    """The checkpoint of ``segment`` into ``out/checkpoint``: every file, then
    ``state.json``, then the previous checkpoint's files are removed."""
    ckpt = out / "checkpoint"
    ckpt.mkdir(exist_ok=True)
    venv = model.get_env()
    tag = f"{segment:05d}"
    files = {
        f"model-{tag}.zip": None,
        f"normalizer-{tag}.pkl": pickle.dumps((venv.obs_rms, venv.ret_rms)),
        f"method-{tag}.pt": torch_bytes(method.state_dict()),
        f"rng-{tag}.pt": torch_bytes(rng_state(generator)),
        f"sb3-{tag}.pkl": pickle.dumps(log_state),
    }
    buffer = io.BytesIO()
    model.save(buffer)
    files[f"model-{tag}.zip"] = buffer.getvalue()
    for name, data in files.items():
        atomic_write(ckpt / name, lambda handle, data=data: handle.write(data))
    oracle.save(ckpt / f"oracle-{tag}.npz")
    checksums = {name: sha256(data) for name, data in files.items()}
    checksums[f"oracle-{tag}.npz"] = sha256((ckpt / f"oracle-{tag}.npz").read_bytes())
    state = {
        "segment": segment,
        "step": model.num_timesteps,
        "tag": tag,
        "rows": rows,
        "sb3_rows": sb3_rows,
        "files": checksums,
    }
    state["checksum"] = state_checksum(state)
    atomic_write_text(ckpt / "state.json", json.dumps(state, indent=1))
    for old in ckpt.iterdir():  # the previous checkpoint's files
        if old.name != "state.json" and tag not in old.name:
            old.unlink(missing_ok=True)


def write_offline_state(out: Path, row: dict[str, Any]) -> None:
    """The ``state.json`` of an offline run's one row: it marks the run finished."""
    state = {"segment": 0, "step": 0, "tag": "offline", "rows": [row], "offline": True,
             "files": {}}  # fmt: skip
    state["checksum"] = state_checksum(state)
    atomic_write_text(out / "checkpoint" / "state.json", json.dumps(state, indent=1))


def read_state(out: Path, offline: bool) -> dict[str, Any]:
    """``out/checkpoint/state.json``, checked (one-line errors that name it);
    ``offline``: whether the run's method is offline."""
    path = out / "checkpoint" / "state.json"
    try:
        state = json.loads(path.read_text())
        if not isinstance(state, dict):
            raise ValueError("not a JSON object")
        if "checksum" in state and state["checksum"] != state_checksum(state):
            raise ValueError("its content does not match its checksum")
        segment, step, tag, rows = state["segment"], state["step"], state["tag"], state["rows"]
        was_offline = state.get("offline", False)
        if not isinstance(segment, int) or isinstance(segment, bool) or segment < 0:
            raise ValueError(f"segment {segment!r}")
        if not isinstance(step, int) or isinstance(step, bool) or step < 0:
            raise ValueError(f"step {step!r}")
        if tag != ("offline" if was_offline else f"{segment:05d}"):
            raise ValueError(f"tag {tag!r} of segment {segment}")
        if not isinstance(rows, list) or len(rows) != segment + 1:
            raise ValueError(f"{segment + 1} metric rows expected")
        if not all(isinstance(row, dict) for row in rows):
            raise ValueError("a metric row is not a JSON object")
        if was_offline != offline:
            raise ValueError("a checkpoint of an offline method" if was_offline else "not offline")
        if not isinstance(state.get("files", {}), dict):
            raise ValueError("files is not a JSON object")
    except Exception as err:  # whatever it is, the file is unusable
        raise HoilError(f"{path}: unreadable checkpoint ({one_line(err)})") from None
    return state


def load_checkpoint(
    out: Path,
    state: dict[str, Any],
    model: Any,
    method: Any,
    oracle: Any,
    generator: torch.Generator,
) -> tuple[int, list[dict[str, Any]], dict[str, Any] | None]:
    """Restore the learner from the checkpoint of ``state``: each file is checked
    against its checksum, then read; an error names the file and is one line.
    Returns the next segment, the metric rows and SB3's logger state (``None``
    in checkpoints of old)."""
    ckpt, tag = out / "checkpoint", state["tag"]
    checksums = state.get("files", {})  # absent in checkpoints of old: not checked

    def read(name: str, load: Any) -> Any:
        path = ckpt / name
        try:
            data = path.read_bytes()
            if name in checksums and sha256(data) != checksums[name]:
                raise HoilError("its content does not match its checksum in state.json")
            return load(data, path)
        except Exception as err:  # whatever it is, the file is unusable
            reason = str(err) if isinstance(err, HoilError) else one_line(err)
            if reason.startswith(str(path)):  # an error that names the file already
                raise HoilError(reason.splitlines()[0]) from None
            raise HoilError(f"{path}: unreadable checkpoint ({reason})") from None

    venv = model.get_env()

    def load_model(data: bytes, path: Path) -> None:
        model.set_parameters(io.BytesIO(data), exact_match=True)

    def load_normalizer(data: bytes, path: Path) -> None:
        obs_rms, ret_rms = pickle.loads(data)
        venv.obs_rms, venv.ret_rms = obs_rms, ret_rms

    def load_method(data: bytes, path: Path) -> None:
        method.load_state_dict(torch.load(io.BytesIO(data), weights_only=False))

    def load_oracle(data: bytes, path: Path) -> None:
        oracle.load(path)

    def load_rng(data: bytes, path: Path) -> dict[str, Any]:
        rng = torch.load(io.BytesIO(data), weights_only=False)
        missing = {"torch", "numpy", "python", "method"} - set(rng)
        if missing:
            raise KeyError(", ".join(sorted(missing)))
        return rng

    def load_log(data: bytes, path: Path) -> dict[str, Any]:
        return check_logger_state(pickle.loads(data))

    read(f"model-{tag}.zip", load_model)
    read(f"normalizer-{tag}.pkl", load_normalizer)
    read(f"method-{tag}.pt", load_method)
    read(f"oracle-{tag}.npz", load_oracle)
    rng = read(f"rng-{tag}.pt", load_rng)
    log = read(f"sb3-{tag}.pkl", load_log) if "sb3_rows" in state else None
    model.num_timesteps = state["step"]
    try:
        set_rng_state(rng, generator)
    except Exception as err:
        raise HoilError(f"{ckpt / f'rng-{tag}.pt'}: unreadable checkpoint "
                        f"({one_line(err)})") from None  # fmt: skip
    return state["segment"] + 1, state["rows"], log
