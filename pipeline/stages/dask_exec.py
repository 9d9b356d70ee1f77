"""Run sweep chunks as dask.distributed tasks (the optional ``dask`` extra).

Each task runs one chunk in a worker process: Taichi starts lazily there, once
(`sweep._worker_backend`, from the task's backend spec), and the task writes its part file straight into the output directory
(a shared filesystem), atomically. The client keeps the manifest. A task whose worker dies
is retried by Dask; a rerun only rewrites the same part file, so no walker is duplicated.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any


class DaskUnavailable(RuntimeError):
    """dask.distributed is not installed."""


class DaskNoWorkers(RuntimeError):
    """The cluster has had no worker for longer than the sweep is willing to wait."""


# how long a sweep waits on a cluster with no worker at all before it gives up (s); the
# chunks already done are kept, and the same command resumes
NO_WORKER_TIMEOUT_S = 300.0


def run_tasks(
    tasks: dict[int, Any],
    fn: Callable[[Any], int],
    finished: Callable[[int], None],
    *,
    scheduler=None,
    workers: int = 1,
    retries: int = 3,
    no_worker_timeout_s: float = NO_WORKER_TIMEOUT_S,
    poll_s: float = 1.0,
) -> None:
    """Submit fn(task) for every task; call finished(chunk) as each completes.

    `scheduler` is an address (tcp://HOST:8786), an existing distributed.Client (left open),
    or None for a LocalCluster of `workers` single-threaded processes. A cluster left with no
    worker for `no_worker_timeout_s` (every worker killed or pre-empted) raises
    DaskNoWorkers instead of waiting for ever."""
    try:
        # deferred: loads dask, distributed
        import dask
        from distributed import Client, LocalCluster
    except ImportError:
        raise DaskUnavailable(
            "--executor dask needs dask.distributed: pip install 'flexwalk[dask]'"
        ) from None
    # spawned worker processes: a process forked after Taichi started would hang
    dask.config.set({"distributed.worker.multiprocessing-method": "spawn"})
    cluster = None
    own = True
    if isinstance(scheduler, Client):
        client, own = scheduler, False
    elif scheduler:
        client = Client(scheduler)
    else:
        cluster = LocalCluster(
            n_workers=max(1, workers),
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
        )
        client = Client(cluster)
    try:
        futs = [
            client.submit(fn, t, key=f"flexwalk-chunk-{c}", retries=retries, pure=False)
            for c, t in tasks.items()
        ]
        _collect(client, futs, finished, no_worker_timeout_s, poll_s)
    finally:
        if own:
            client.close()
        if cluster is not None:
            cluster.close()


def _collect(client, futs: list, finished, no_worker_timeout_s: float, poll_s: float) -> None:
    """Hand each finished future's chunk to `finished`, watching that some worker is left."""

    # deferred: loads dask, distributed
    from distributed import wait

    pending = set(futs)
    alone_since = None  # when the cluster was last seen with no worker
    while pending:
        try:
            done = wait(list(pending), timeout=poll_s, return_when="FIRST_COMPLETED").done
        except TimeoutError:
            done = set()
        for f in done:
            finished(f.result())
        pending -= set(done)
        if not pending or done:
            alone_since = None
            continue
        if client.scheduler_info().get("workers"):
            alone_since = None
        elif alone_since is None:
            alone_since = time.monotonic()
        elif time.monotonic() - alone_since > no_worker_timeout_s:
            raise DaskNoWorkers(
                f"the Dask scheduler {client.scheduler.address} has had no worker for "
                f"{no_worker_timeout_s:.0f} s; {len(pending)} of {len(futs)} chunks are not "
                "done (the finished ones are kept): start workers and run the same command "
                "again to resume"
            )
