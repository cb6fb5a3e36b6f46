"""The Dask client of the commands that fan work out to processes (``sweep``,
``transport``): a local cluster of single-threaded worker processes, or an existing
scheduler given its address.

``distributed`` is imported when a client is made, not with this module: every other
command starts without it.
"""

from __future__ import annotations

import logging
import os

__all__ = ["dask_client", "warm_up"]


def dask_client(workers: int, address: str | None):
    """A client of the scheduler at ``address``, or of a new local cluster of ``workers``
    processes.

    Args:
        workers: the local cluster's worker processes (ignored with ``address``).
        address: an existing scheduler (``tcp://HOST:PORT``), or ``None``.

    Returns:
        ``(client, cluster)``: ``cluster`` is the local cluster (close it after the
        client), ``None`` with ``address``.

    Raises:
        OSError: the scheduler at ``address`` cannot be reached.
    """
    from distributed import Client, LocalCluster

    # Its INFO lines (workers registered, connections) would reach the handler a library
    # of the command may have put on the root logger (lerobot does).
    logging.getLogger("distributed").setLevel(logging.ERROR)
    if address:
        return Client(address), None
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    # One single-threaded process per worker: the simulations hold the GIL.
    cluster = LocalCluster(
        n_workers=workers,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
        silence_logs=40,
    )
    return Client(cluster), cluster


def warm_up() -> None:
    """Run on every worker (``client.run(warm_up)``) before the work: one thread for the
    numerical libraries, as the local cluster's processes are started with."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
