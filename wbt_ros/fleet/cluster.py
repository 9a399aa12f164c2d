"""A Dask client (a LocalCluster sized to the machine, or an existing scheduler) and the map.

``--dask`` without an address starts a :class:`distributed.LocalCluster` with one worker
process per core and one thread per worker; ``--dask tcp://HOST:8786`` connects to a running
scheduler.  :func:`map_partitions` runs a function over the partitions on that client, or in
this process when there is none (the serial reference run), and returns the results in
partition order: the caller reduces them in that order, so a result never depends on how many
workers there were or which finished first.  Each call of the function holds BLAS to one
thread (threadpoolctl): a threaded BLAS splits a product differently with the number of
threads, which changes the last bits of float results (docs/fitting.md, "Exactness").
"""

from __future__ import annotations

import contextlib
import functools
import logging
import os
from collections.abc import Callable, Iterator, Sequence

from ..progress import progress_bar

LOCAL = "local"  # the --dask value meaning "start a LocalCluster"
CONNECT_TIMEOUT_S = 30


class ClusterError(RuntimeError):
    """The Dask extra is missing or the scheduler cannot be reached (one line)."""


@contextlib.contextmanager
def fleet_client(address: str | None = LOCAL, workers: int | None = None, processes: bool = True) -> Iterator:
    """A ``distributed.Client``: a LocalCluster (``address`` None or ``"local"``; ``workers``
    processes, default one per core, one thread each, the dashboard on a free port) or the scheduler at ``address``."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise ClusterError(
            "--dask needs dask and distributed (optional group 'fleet': pip install 'wbt_ros[fleet]')"
        ) from None
    if address in (None, LOCAL):
        n = workers or os.cpu_count() or 1
        with (
            LocalCluster(
                n_workers=n,
                threads_per_worker=1,
                processes=processes,
                dashboard_address=":0",
                silence_logs=logging.ERROR,
            ) as cluster,
            Client(cluster) as client,
        ):
            yield client
        return
    try:
        client = Client(address, timeout=CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError) as exc:
        raise ClusterError(f"cannot reach the Dask scheduler at {address} ({exc.__class__.__name__})") from None
    with client:
        yield client


def _one_blas_thread(fn: Callable, item, **shared):
    from threadpoolctl import threadpool_limits  # comes with the 'fit' extra (scikit-learn)

    with threadpool_limits(limits=1):
        return fn(item, **shared)


def map_partitions(
    fn: Callable, items: Sequence, client=None, progress: bool = False, desc: str = "wbt", shared=None
) -> list:
    """``[fn(item) for item in items]``, on ``client`` when given; results in ``items`` order.

    ``shared`` (e.g. a small log every task reads) is passed as ``fn(item, events=shared)``,
    sent once to every worker (``Client.scatter``) rather than once per task.

    A progress bar (tqdm, stderr) counts finished partitions.  A task's exception is raised
    here unchanged (e.g. an ``EventLogError`` naming the bad file).
    """
    task = functools.partial(_one_blas_thread, fn)
    bar = progress_bar(len(items), progress, desc, "part")
    try:
        if client is None:
            results = []
            kwargs = {} if shared is None else {"events": shared}
            for item in items:
                results.append(task(item, **kwargs))
                if bar is not None:
                    bar.update(1)
            return results
        from distributed import as_completed

        kwargs = {} if shared is None else {"events": client.scatter(shared, broadcast=True)}
        futures = client.map(task, list(items), pure=False, **kwargs)
        for future in as_completed(futures):
            if future.status == "error":
                future.result()  # raises the task's exception
            if bar is not None:
                bar.update(1)
        return client.gather(futures)
    finally:
        if bar is not None:
            bar.close()
