"""SB3's logger of a run, resumable: ``sb3/progress.csv``, TensorBoard, the logger's state.

A resume keeps every log whole: ``progress.csv`` is cut back to the rows of the
checkpoint it resumes (the rows a killed run wrote after it are dropped) and
appended to, TensorBoard purges the events written after the checkpoint, and the
logger's pending numbers, episode buffers and update count are part of the
checkpoint (:func:`logger_state`, :func:`restore_logger_state`), so the resumed
run's log equals the uninterrupted run's row for row (but for the wall-time
columns :data:`SB3_WALL_TIME`).
"""

from __future__ import annotations

from collections import deque
from pathlib import Path
from typing import Any

from stable_baselines3.common.logger import (
    Figure,
    FormatUnsupportedError,
    HParam,
    Image,
    KVWriter,
    Logger,
    TensorBoardOutputFormat,
    Video,
    filter_excluded_keys,
)

from hoil.io import atomic_write_text

SB3_WALL_TIME = ("time/fps", "time/time_elapsed")
"""The columns of ``sb3/progress.csv`` that measure wall time (the others repeat)."""
LOGGER_DICTS = ("name_to_value", "name_to_count", "name_to_excluded")
"""The logger's numbers recorded but not written yet (kept in a checkpoint)."""


class ProgressCSV(KVWriter):
    """SB3's CSV log (``CSVOutputFormat``'s format), but resumable.

    It opens ``path`` keeping its header and first ``keep_rows`` rows (``None``:
    all; ``0``: a new file) and appends; a row with new keys rewrites the file
    whole, atomically, with the new columns at the end (in the order the keys
    were recorded, so two runs of one config write the same header). ``rows``
    counts the rows the file holds: a checkpoint records it.
    """

    separator = ","
    quotechar = '"'

    def __init__(self, path: Path, keep_rows: int | None) -> None:
        self.path = Path(path)
        self.keys: list[str] = []
        self.rows = 0
        if keep_rows == 0 or not self.path.exists():
            self.file = open(self.path, "w")  # noqa: SIM115 (closed by close())
            return
        text = self.path.read_text()
        lines = text.split("\n")[:-1]  # whole lines only: a killed write leaves a part
        header, data = lines[:1], lines[1:]
        if keep_rows is not None:
            data = data[:keep_rows]
        self.keys = header[0].split(self.separator) if header and header[0] else []
        self.rows = len(data)
        kept = "".join(line + "\n" for line in header + data)
        if kept != text:
            atomic_write_text(self.path, kept)
        self.file = open(self.path, "a")  # noqa: SIM115

    def write(
        self, key_values: dict[str, Any], key_excluded: dict[str, tuple[str, ...]], step: int = 0
    ) -> None:
        key_values = filter_excluded_keys(key_values, key_excluded, "csv")
        extra = [key for key in key_values if key not in self.keys]
        if extra:
            self.file.close()
            lines = self.path.read_text().split("\n")[:-1]
            self.keys.extend(extra)
            padding = self.separator * len(extra)
            text = "".join(
                line + "\n"
                for line in [self.separator.join(self.keys)] + [row + padding for row in lines[1:]]
            )
            atomic_write_text(self.path, text)
            self.file = open(self.path, "a")  # noqa: SIM115
        cells = (self._cell(key_values.get(key)) for key in self.keys)
        self.file.write(self.separator.join(cells) + "\n")
        self.file.flush()
        self.rows += 1

    def _cell(self, value: Any) -> str:
        for kind, name in ((Video, "video"), (Figure, "figure"), (Image, "image"),
                           (HParam, "hparam")):  # fmt: skip
            if isinstance(value, kind):
                raise FormatUnsupportedError(["csv"], name)
        if isinstance(value, str):
            escaped = value.replace(self.quotechar, self.quotechar * 2)
            return self.quotechar + escaped + self.quotechar
        return "" if value is None else str(value)

    def close(self) -> None:
        self.file.close()


class ResumedTensorBoard(TensorBoardOutputFormat):
    """SB3's TensorBoard log; a resumed one purges the events a killed run wrote
    after its checkpoint (TensorBoard hides earlier files' events from
    ``purge_step`` on)."""

    def __init__(self, folder: str, purge_step: int | None) -> None:
        from torch.utils.tensorboard import SummaryWriter

        self.writer = SummaryWriter(log_dir=folder, purge_step=purge_step)
        self._is_closed = False


def tensorboard_installed() -> bool:
    try:
        import tensorboard  # noqa: F401
    except ImportError:
        return False
    return True


def configure_logger(
    model: Any, folder: Path, state: dict[str, Any] | None, pending: dict[str, Any]
) -> ProgressCSV:
    """SB3's logger of ``model`` into ``folder``: a new log, or (resuming ``state``, a
    checkpoint's ``state.json``) the log cut back to the checkpoint's rows, with the
    numbers it had not written yet (``pending``); returns its CSV writer."""
    folder.mkdir(parents=True, exist_ok=True)
    keep = 0 if state is None else state.get("sb3_rows")  # None: a checkpoint of old
    progress = ProgressCSV(folder / "progress.csv", keep)
    formats: list[KVWriter] = [progress]
    if tensorboard_installed():
        purge_step = None if state is None else state["step"] + 1
        formats.append(ResumedTensorBoard(str(folder), purge_step))
    logger = Logger(folder=str(folder), output_formats=formats)
    for name in LOGGER_DICTS:
        getattr(logger, name).update(pending.get(name, {}))
    model.set_logger(logger)
    return progress


EVALUATION_PREFIXES = ("eval/", "oracle/", "diag/")
"""The metrics row's numbers that go to SB3's logger after each evaluation (the
method's ``disc/`` numbers and the oracle's already go after every rollout)."""


def log_evaluation(model: Any, row: dict[str, Any]) -> None:
    """A segment's evaluation into SB3's logger, as one row of its own at the
    segment's step, so that TensorBoard (and ``progress.csv``) show ``eval/*``
    beside ``train/*``. The numbers recorded but not yet written (the last update's
    ``train/``, written with the next rollout) are set aside and put back: the
    rollout rows stay as they were."""
    logger = model.logger
    pending = {name: dict(getattr(logger, name)) for name in LOGGER_DICTS}
    for name in LOGGER_DICTS:
        getattr(logger, name).clear()
    for key, value in row.items():
        if key.startswith(EVALUATION_PREFIXES) and isinstance(value, int | float):
            logger.record(key, value)
    logger.dump(step=model.num_timesteps)
    for name in LOGGER_DICTS:
        getattr(logger, name).update(pending[name])


def logger_state(model: Any) -> dict[str, Any]:
    """What SB3's log needs to go on as if uninterrupted: the numbers recorded
    but not written yet (the last update's ``train/``), the episode buffers
    behind ``rollout/ep_rew_mean``, the update count."""
    logger = model.logger
    return {
        "name_to_value": dict(logger.name_to_value),
        "name_to_count": dict(logger.name_to_count),
        "name_to_excluded": dict(logger.name_to_excluded),
        "ep_info_buffer": list(model.ep_info_buffer or []),
        "ep_success_buffer": list(model.ep_success_buffer or []),
        "n_updates": model._n_updates,
    }


def check_logger_state(log: Any) -> dict[str, Any]:
    """``log`` (read from a checkpoint) if it is a :func:`logger_state`; raises otherwise."""
    for name in LOGGER_DICTS:
        if not isinstance(log[name], dict):
            raise TypeError(f"{name} is not a dict")
    return log


def restore_logger_state(model: Any, log: dict[str, Any]) -> None:
    """The episode buffers and update count of :func:`logger_state` back into ``model``
    (the pending numbers go to :func:`configure_logger`)."""
    window = model._stats_window_size
    model.ep_info_buffer = deque(log["ep_info_buffer"], maxlen=window)
    model.ep_success_buffer = deque(log["ep_success_buffer"], maxlen=window)
    model._n_updates = log["n_updates"]
