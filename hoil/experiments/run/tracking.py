"""Optional Weights & Biases tracking of a run (``hoil train --track``), as rl-zoo3
does it: ``wandb.init`` with the run's config and ``sync_tensorboard``, so that
everything SB3's logger writes to TensorBoard (``train/``, ``disc/``, ``oracle/``,
``eval/``) is uploaded too. Off by default; wandb is never required otherwise.
"""

from __future__ import annotations

import contextlib
import hashlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from hoil.errors import HoilError
from hoil.experiments.run.config import RunConfig


def wandb_run_id(config: RunConfig, out: Path) -> str:
    """A W&B run id stable for one run folder, so that a resumed run goes on in the
    same W&B run (the config's name and a hash of the folder's absolute path)."""
    digest = hashlib.sha256(str(Path(out).resolve()).encode()).hexdigest()[:8]
    return f"{config.name}-{digest}".replace(".", "_")


@contextlib.contextmanager
def wandb_tracking(
    config: RunConfig, out: Path, project: str, entity: str | None = None
) -> Iterator[Any]:
    """A W&B run around the block (its ``finish`` after it, whatever happens)."""
    try:
        import wandb
    except ImportError:
        raise HoilError("--track needs Weights & Biases: pip install 'hoil[wandb]'") from None
    from hoil.experiments.run.logs import tensorboard_installed

    if not tensorboard_installed():
        raise HoilError("--track uploads SB3's TensorBoard log: pip install 'hoil[tensorboard]'")
    out.mkdir(parents=True, exist_ok=True)
    run = wandb.init(
        project=project,
        entity=entity,
        name=config.name,
        id=wandb_run_id(config, out),
        resume="allow",
        config=config.to_dict(),
        dir=str(out),
        sync_tensorboard=True,
    )
    try:
        yield run
    finally:
        run.finish()
