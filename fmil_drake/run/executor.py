"""Independent simulations in parallel on the trials' engine (``dask.distributed``).

:func:`map_ordered` runs ``func(item)`` for each item as one Dask task, on the same
loopback-only LocalCluster the sweeps use (:func:`local_cluster`) or on an existing scheduler
(:func:`connect_scheduler`), and returns the results in the items' order.  Each task must be
deterministic in its item alone (seeded), so the results do not depend on how many workers
ran them.  Used for the demonstrations of one run (issue 13); the sweeps have their own
runner (resumable, one row per trial) on the same engine.  It sits below the pipeline and the
trials, both of which use it.
"""

from __future__ import annotations

import contextlib
import logging
import os
from collections.abc import Callable, Iterable

from ..errors import InputError


def default_workers() -> int:
    """Worker processes of the default LocalCluster: the cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


def local_cluster(workers: int | None = None):
    """The default engine: a LocalCluster of single-threaded worker processes whose scheduler
    and dashboard listen on 127.0.0.1 only (nothing is reachable from other machines).

    Its processes are started with SIGINT ignored (they inherit it): a Ctrl-C in the terminal
    reaches the whole process group, and each worker and nanny printed its own traceback
    (35 lines for a sweep).  The command itself takes the interrupt, closes the cluster (which
    ends the workers) and says one line.  (Blocking SIGINT instead does not reach the
    workers: they unblock it.)  A Ctrl-C during the second or two the cluster takes to start
    is lost; the next one is taken."""
    import signal
    import threading

    from distributed import LocalCluster

    main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
    try:
        # The workers' own log: critical only.  Its errors are the cluster's shutdown races
        # (a heartbeat to a scheduler already closed, with a traceback); a task's failure
        # reaches the caller as the task's exception, a dead worker as KilledWorker.
        return LocalCluster(
            n_workers=workers or default_workers(),
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address="127.0.0.1:0",
            silence_logs=logging.CRITICAL,
        )
    finally:
        if main:
            signal.signal(signal.SIGINT, previous)


def drake_env() -> dict:
    """The parent's Drake settings, given to every task (remote workers have their own env)."""
    return {k: v for k, v in os.environ.items() if k.startswith("DRAKE_")}


def worker_setup(env: dict) -> None:
    """The parent's Drake settings (``DRAKE_*``) on the worker; the package's log quiet (every
    finding is in the row)."""
    os.environ.update(env)
    logging.getLogger("fmil_drake").setLevel(logging.ERROR)


#: How long a client tries to reach an existing Dask scheduler (s).
CONNECT_TIMEOUT_S = 30.0


def connect_scheduler(scheduler: str):
    """A client of the Dask scheduler at ``scheduler``; one clear line when it is not there."""
    from distributed import Client

    try:
        return Client(scheduler, timeout=f"{CONNECT_TIMEOUT_S}s")
    except ValueError as e:
        raise InputError(
            f"--scheduler {scheduler}: not a Dask scheduler address ({e}); give "
            "e.g. tcp://host:8786"
        ) from None
    except (OSError, TimeoutError) as e:  # a wrong address: the user's to fix (exit 2)
        raise InputError(
            f"--scheduler {scheduler}: cannot reach the Dask scheduler ({e})"
        ) from None


def _call(func: Callable, item, env: dict):
    worker_setup(env)
    return func(item)


def map_ordered(
    func: Callable, items: Iterable, workers: int | None = None, scheduler: str | None = None
) -> list:
    """``[func(item) for item in items]``, one Dask task each.

    ``workers``: processes of the LocalCluster started for it (default: one per core, at
    most one per item); ``scheduler``: the address of an existing Dask scheduler instead.
    ``func`` must be importable (top level) and its items and results picklable.  An
    exception in a task is raised here, as it would be serially.
    """
    from distributed import Client

    items = list(items)
    env = drake_env()
    with contextlib.ExitStack() as stack:
        quiet = logging.getLogger("distributed")
        stack.callback(quiet.setLevel, quiet.level)
        quiet.setLevel(logging.ERROR)
        if scheduler:
            client = stack.enter_context(connect_scheduler(scheduler))
        else:
            n = max(1, min(workers or default_workers(), len(items)))
            client = stack.enter_context(Client(stack.enter_context(local_cluster(n))))
        futures = [client.submit(_call, func, item, env, pure=False) for item in items]
        try:
            return client.gather(futures)
        except KeyboardInterrupt:
            # The interrupted gather leaves its own asyncio tasks failed with AllExit, which
            # asyncio logs with a traceback each when they are collected: close the cluster
            # and collect them with that log quiet (the command says one line).
            noisy = logging.getLogger("asyncio")
            level = noisy.level
            noisy.setLevel(logging.CRITICAL)
            try:
                client.cancel(futures)
                stack.close()
                import gc

                gc.collect()
            finally:
                noisy.setLevel(level)
            raise
