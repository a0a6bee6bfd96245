"""Where a sweep's cells run: a local pool of worker processes, or a Ray cluster.

Both take the same tasks, ``(name, run config dict, folder)``, run
:func:`hoil.experiments.sweeps.cell.run_cell` on each, and call
``on_done(name, summary, error)`` in the sweep's process as each one ends
(``error`` is the exception of a failed cell, ``summary`` is ``None`` then).

The local pool starts its workers with ``spawn``: they inherit no file
descriptor of the sweep (not its lock), and each watches its parent and exits
when the sweep dies, even of SIGKILL, so that no orphan keeps training.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any

from hoil.errors import HoilError
from hoil.experiments.sweeps.cell import run_cell

Task = tuple[str, dict[str, Any], str]
OnDone = Callable[[str, dict[str, Any] | None, BaseException | None], None]


def _cache_env() -> dict[str, str]:
    """The environment a worker needs to find the sweep's datasets."""
    return {k: os.environ[k] for k in ("HOIL_CACHE",) if k in os.environ}


# ------------------------------------------------------------------- local


def _watch_parent(parent: int) -> None:
    while True:
        if os.getppid() != parent:
            os._exit(1)  # the sweep died: stop at once, its next run resumes the cell
        time.sleep(0.5)


def _init_worker(parent: int) -> None:
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()


def run_local(tasks: Sequence[Task], on_done: OnDone, workers: int, threads: int = 1) -> None:
    """Run ``tasks`` on ``workers`` processes (``threads`` torch threads each)."""
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    context = multiprocessing.get_context("spawn")
    env = _cache_env()
    with ProcessPoolExecutor(
        max_workers=workers, mp_context=context, initializer=_init_worker, initargs=(os.getpid(),)
    ) as pool:
        pending = {
            pool.submit(run_cell, config, folder, threads, env): name
            for name, config, folder in tasks
        }
        try:
            while pending:
                finished, _ = wait(pending, return_when=FIRST_COMPLETED)
                for future in finished:
                    name = pending.pop(future)
                    error = future.exception()
                    on_done(name, None if error else future.result(), error)
        except BaseException:
            for future in pending:
                future.cancel()
            raise


# --------------------------------------------------------------------- ray


def run_ray(
    tasks: Sequence[Task], on_done: OnDone, address: str | None = None, cpus_per_task: int = 1
) -> None:
    """Run ``tasks`` as Ray tasks, one per cell with ``num_cpus=cpus_per_task``,
    scheduled by Ray. Connects to ``address`` (``auto``, ``ray://host:port``), or
    starts a local Ray instance if none is given and none is running; the run
    folders must be on a file system every node sees."""
    try:
        import ray
    except ImportError:
        raise HoilError("--backend ray needs Ray: pip install 'hoil[ray]'") from None
    started = False
    if not ray.is_initialized():
        try:
            if address is None:
                ray.init(include_dashboard=False)
            else:
                ray.init(address=address)
        except (ConnectionError, RuntimeError, ValueError) as err:
            raise HoilError(f"cannot start or reach Ray at {address or 'local'}: {err}") from None
        started = True
    remote = ray.remote(num_cpus=cpus_per_task)(run_cell)
    env = _cache_env()
    pending = {
        remote.remote(config, folder, cpus_per_task, env): name for name, config, folder in tasks
    }
    try:
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                name = pending.pop(ref)
                try:
                    summary = ray.get(ref)
                except Exception as err:  # a failed task: Ray wraps the cell's exception
                    on_done(name, None, getattr(err, "cause", None) or err)
                else:
                    on_done(name, summary, None)
    except BaseException:
        for ref in pending:
            ray.cancel(ref, force=True)
        raise
    finally:
        if started:
            ray.shutdown()
