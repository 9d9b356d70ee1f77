"""Run sweep chunks as dask.distributed tasks (the optional ``dask`` extra).

Each task runs one chunk in a worker process: Taichi starts lazily there, once
(`run._worker_backend`, from the task's backend spec), and the task writes its part file straight into the output directory
(a shared filesystem), atomically. The client keeps the manifest. A task whose worker dies
is retried by Dask; a rerun only rewrites the same part file, so no walker is duplicated.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any


class DaskUnavailable(RuntimeError):
    """dask.distributed is not installed."""


def run_tasks(
    tasks: dict[int, Any],
    fn: Callable[[Any], int],
    finished: Callable[[int], None],
    *,
    scheduler=None,
    workers: int = 1,
    retries: int = 3,
) -> None:
    """Submit fn(task) for every task; call finished(chunk) as each completes.

    `scheduler` is an address (tcp://HOST:8786), an existing distributed.Client (left open),
    or None for a LocalCluster of `workers` single-threaded processes."""
    try:
        import dask
        from distributed import Client, LocalCluster, as_completed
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
        for f in as_completed(futs):
            finished(f.result())
    finally:
        if own:
            client.close()
        if cluster is not None:
            cluster.close()
