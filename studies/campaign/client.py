"""The Dask executor of redres: a local cluster, or an existing one by address.

:func:`dask_client` is the one place that starts or attaches Dask, so that
campaigns and (later) ``redres reproduce`` share it::

    with dask_client(workers=2) as client:             # a local cluster, 2 processes
        futures = [client.submit(fn, x, pure=False) for x in xs]
    with dask_client(scheduler="tcp://host:8786") as client:   # `dask scheduler` + `dask worker`
        ...

Local workers are processes with one thread each (the runs are CPU-bound
Python and numpy) that take one task at a time and ignore SIGINT; the
scheduler's HTTP server takes a free local port; distributed's logs are
silenced (a worker killed by a crashing plugin is reported by the campaign
as a row, not as a page of log lines).
"""

from __future__ import annotations

import contextlib
import logging
import os
import re
from collections.abc import Iterator

from redres.errors import InputError

__all__ = ["dask_client", "check_address", "default_workers"]

_ADDRESS = re.compile(r"^(tcp|tls|inproc|ucx|ws|wss)://[^\s/]+$")


def default_workers() -> int:
    """The number of cores of this machine (at least 1)."""
    return max(1, os.cpu_count() or 1)


def check_address(address: str) -> str:
    """Return ``address`` if it looks like a Dask scheduler address (``tcp://HOST:PORT``)."""
    if not (isinstance(address, str) and _ADDRESS.match(address)):
        raise InputError(f"a scheduler address must look like tcp://HOST:PORT, got {address!r}")
    return address


def _ignore_sigint_plugin():
    """A worker plugin: local workers ignore SIGINT, so that Ctrl-C (sent to the whole
    process group) stops the client, which closes the cluster, instead of killing
    the workers mid-run (their runs would look like crashes)."""
    from distributed import WorkerPlugin

    class IgnoreSigint(WorkerPlugin):
        name = "redres-ignore-sigint"

        def setup(self, worker):
            import signal
            import threading

            if threading.current_thread() is threading.main_thread():
                signal.signal(signal.SIGINT, signal.SIG_IGN)

    return IgnoreSigint()


@contextlib.contextmanager
def _quiet(enabled: bool) -> Iterator[None]:
    loggers = [logging.getLogger(name) for name in ("distributed", "tornado", "bokeh")]
    levels = [lg.level for lg in loggers]
    if enabled:
        for lg in loggers:
            lg.setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        for lg, level in zip(loggers, levels, strict=True):
            lg.setLevel(level)


@contextlib.contextmanager
def dask_client(workers: int | None = None, scheduler: str | None = None, *, quiet: bool = True,
                allowed_failures: int = 0, timeout: float = 30.0):
    """A ``distributed.Client``: on a new local cluster, or attached to ``scheduler``.

    Parameters
    ----------
    workers : int, optional
        Worker processes of the local cluster (default: the number of cores).
        Ignored with ``scheduler``.
    scheduler : str, optional
        Address of a running scheduler (``tcp://HOST:PORT``).
    quiet : bool
        Silence distributed's logs (client, scheduler, local workers).
    allowed_failures : int
        Local cluster only: how many times the scheduler reruns a task whose
        worker died before it gives up with ``KilledWorker`` (distributed's
        default is 3; 0 lets the caller decide at once).
    timeout : float
        Seconds to wait for the scheduler and the workers.

    Yields
    ------
    distributed.Client, closed (with its local cluster) on exit.

    Raises
    ------
    InputError
        Bad ``workers`` or ``scheduler``, or a scheduler that cannot be reached.
    """
    if scheduler is not None:
        check_address(scheduler)
    elif workers is None:
        workers = default_workers()
    elif isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise InputError(f"workers must be an integer ≥ 1, got {workers!r}")
    import dask
    from distributed import Client, LocalCluster

    with _quiet(quiet), contextlib.ExitStack() as stack:
        if scheduler is not None:
            try:
                client = Client(scheduler, timeout=timeout, set_as_default=False)
            except (OSError, TimeoutError) as exc:
                raise InputError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from exc
        else:
            # one task at a time per worker (saturation 1): a worker that dies takes no other task with it
            stack.enter_context(dask.config.set({"distributed.scheduler.allowed-failures": allowed_failures,
                                                 "distributed.scheduler.worker-saturation": 1.0}))
            cluster_size = default_workers() if workers is None else workers  # (defaulted above already)
            cluster = LocalCluster(n_workers=cluster_size, threads_per_worker=1, processes=True,
                                   # its HTTP server on a free local port: no clash between clusters
                                   dashboard_address="127.0.0.1:0",
                                   silence_logs=logging.CRITICAL if quiet else logging.WARNING)
            stack.callback(cluster.close)
            client = Client(cluster, set_as_default=False)
            client.register_plugin(_ignore_sigint_plugin())  # also on workers restarted later
            client.wait_for_workers(cluster_size, timeout=timeout)
        stack.callback(client.close)
        yield client
