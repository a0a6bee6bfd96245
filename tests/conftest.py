"""Shared fixtures (gymnasium's v4 notices quieted, the seed docs located); one torch thread."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
import torch

REPO = Path(__file__).resolve().parents[1]

# One torch thread in the test process, as `hoil train` uses by default: the tests that
# drive networks directly run many small ops, which two threads slow down badly when
# another process holds a core (the GAMA map test: 11 s alone, 38 s beside one busy
# process and 180 s in a CI run beside other jobs, on two threads; 13 s beside one busy
# process on one thread).
torch.set_num_threads(1)


def seeds_dir() -> Path | None:
    """The project's source documents (``shared/seeds``) if this checkout has them beside it."""
    candidates = [os.environ.get("HOIL_SEEDS_DIR"), REPO.parent / "shared" / "seeds"]
    for candidate in candidates:
        if candidate and (Path(candidate) / "001_08848297b7b38a98.txt").is_file():
            return Path(candidate)
    return None


@pytest.fixture
def write_json(tmp_path):
    """Write an object (or raw text) as a JSON file in a temporary folder; return its path."""
    import json

    def write(content, name: str = "split.json") -> Path:
        path = tmp_path / name
        path.write_text(content if isinstance(content, str) else json.dumps(content))
        return path

    return write


def hopper_split_file(**overrides) -> dict:
    """A valid split file (as a JSON object) holding the Hopper-v5 split, fields overridable."""
    split = {
        "name": "Hopper-v5",
        "kind": "indices",
        "env_id": "Hopper-v5",
        "observation_size": 11,
        "expert_indices": [1, 3, 6, 7, 9, 10],
        "learner_indices": [0, 2, 4, 5, 8],
    } | overrides
    return {
        "format": "hoil-observation-splits",
        "format_version": 1,
        "suite": "test",
        "splits": [split],
    }
