"""The machinery of long jobs: storage, worker processes, signals and progress.

Used by [`pfields.dataset`][pfields.dataset] and [`pfields.evaluation`][pfields.evaluation]:

- ``storage``: [`Store`][pfields.runner.storage.Store], a local folder or an fsspec URL
  with atomic writes, umask modes and a lock against concurrent runs;
- ``workers``: [`process_pool`][pfields.runner.workers.process_pool] (processes that die with
  their parent), [`imap`][pfields.runner.workers.imap] over any
  ``concurrent.futures.Executor`` with bounded memory,
  [`PoolExecutor`][pfields.runner.workers.PoolExecutor] (a Ray or multiprocessing pool as an
  executor), [`stopping`][pfields.runner.workers.stopping] and
  [`Terminated`][pfields.runner.workers.Terminated] (``SIGTERM``);
- ``progress``: [`Progress`][pfields.runner.progress.Progress], the bar with rate and ETA.
"""

from __future__ import annotations

from .progress import Progress
from .storage import TMP_PREFIX, Store, is_url, open_store, read_local
from .workers import (
    PARENT_POLL,
    PoolExecutor,
    Terminated,
    allow_fork,
    executor_for,
    exit_status,
    imap,
    match_opencv_threads,
    pool_size,
    process_pool,
    stop_pool,
    stopping,
)

__all__ = [
    "PARENT_POLL",
    "TMP_PREFIX",
    "PoolExecutor",
    "Progress",
    "Store",
    "Terminated",
    "allow_fork",
    "executor_for",
    "exit_status",
    "imap",
    "is_url",
    "match_opencv_threads",
    "open_store",
    "pool_size",
    "process_pool",
    "read_local",
    "stop_pool",
    "stopping",
]
