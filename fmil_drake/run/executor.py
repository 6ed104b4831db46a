"""Independent simulations in parallel on the trials' engine (``dask.distributed``).

:func:`map_ordered` runs ``func(item)`` for each item as one Dask task, on the same
loopback-only LocalCluster the sweeps use (:func:`~fmil_drake.trials.runner.local_cluster`)
or on an existing scheduler, and returns the results in the items' order.  Each task must be
deterministic in its item alone (seeded), so the results do not depend on how many workers
ran them.  Used for the demonstrations of one run (issue 13); the sweeps have their own
runner (resumable, one row per trial).
"""
from __future__ import annotations

import contextlib
import logging
from typing import Callable, Iterable


def _call(func: Callable, item, env: dict):
    from ..trials.runner import _worker_setup
    _worker_setup(env)
    return func(item)


def map_ordered(func: Callable, items: Iterable, workers: int | None = None,
                scheduler: str | None = None) -> list:
    """``[func(item) for item in items]``, one Dask task each.

    ``workers``: processes of the LocalCluster started for it (default: one per core, at
    most one per item); ``scheduler``: the address of an existing Dask scheduler instead.
    ``func`` must be importable (top level) and its items and results picklable.  An
    exception in a task is raised here, as it would be serially.
    """
    from distributed import Client

    from ..trials.runner import _connect, default_workers, drake_env, local_cluster
    items = list(items)
    env = drake_env()
    with contextlib.ExitStack() as stack:
        quiet = logging.getLogger("distributed")
        stack.callback(quiet.setLevel, quiet.level)
        quiet.setLevel(logging.ERROR)
        if scheduler:
            client = stack.enter_context(_connect(scheduler))
        else:
            n = max(1, min(workers or default_workers(), len(items)))
            client = stack.enter_context(Client(stack.enter_context(local_cluster(n))))
        futures = [client.submit(_call, func, item, env, pure=False) for item in items]
        return client.gather(futures)
