"""One way to run independent jobs over processes: a spawn-context pool sized from the config.

    from pipelines.job_pool import n_workers, spawn_pool
    with spawn_pool(n_workers(cfg["workers"]), initializer=_init) as pool:
        results = pool.imap(work, jobs)

Spawn (not fork) everywhere: a forked child would inherit torch/OpenMP/MuJoCo state of the parent.
"""

from __future__ import annotations

import multiprocessing as mp
import os
from collections.abc import Callable
from multiprocessing.pool import Pool


def n_workers(requested: int) -> int:
    """`requested` processes, or one per core available to this process when it is 0 (or less)."""
    available = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    return max(1, requested if requested > 0 else available)


def spawn_pool(workers: int, initializer: Callable | None = None, initargs: tuple = ()) -> Pool:
    """A `multiprocessing` pool of `workers` spawned processes (use it as a context manager)."""
    return mp.get_context("spawn").Pool(workers, initializer=initializer, initargs=initargs)
