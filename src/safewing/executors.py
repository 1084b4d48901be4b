r"""Where the work runs: ``run_jobs``, the one place work is spread over processes, and the executors.

:func:`run_jobs` maps a function over jobs on any :class:`concurrent.futures.Executor` (``None``:
serially in this process; a ``ProcessPoolExecutor``; a Dask client's ``get_executor()``): sweeps,
the paper's experiments, the stress suite, the comparison and campaigns all go through it. It
knows nothing of what a job is: the caller passes the function (a module-level function, so that
it travels to other processes by name) and jobs it can pickle.

Executors: :func:`local_executor` is a process pool over a number of cores, or None when one
process will do (:func:`open_local_executor` is the same as a context manager);
:func:`open_executor` opens one by kind (:data:`EXECUTORS`): ``serial`` (this process),
``process`` (a local process pool, all cores by default) and ``dask``: a
``distributed.LocalCluster`` bound to 127.0.0.1 with its dashboard off, or with
``scheduler="tcp://HOST:PORT"`` a running cluster (for SLURM/PBS start one with
``dask-jobqueue``). A Dask scheduler runs whatever its clients send, so that address must be
one you trust; use ``tls://`` and Dask's security settings (the ``distributed.comm.tls``
configuration, which ``distributed.Client`` reads) when the network is not. Tasks are
submitted with ``pure=False`` and ``retries=2``; a worker that dies mid-task has its task re-run
elsewhere by the scheduler.

Failure is bounded and said in one line (:class:`~safewing.errors.ParameterError`): a scheduler
address that is not ``tcp://HOST:PORT`` or ``tls://HOST:PORT`` (``tls`` with Dask's TLS
settings), a scheduler that does not answer the handshake within ``CONNECT_TIMEOUT_S``, or
answers something else than Dask, and a cluster left without a worker for
``NO_WORKER_TIMEOUT_S`` while jobs wait (:func:`run_jobs` asks the executor's
``health()``). A process pool's workers ignore Ctrl-C (the driver stops them, so an interrupt is
one line, not a traceback per worker) and exit when their driver dies, even by ``kill -9``, so
that nothing is left running (holding, say, a campaign folder's lock). A local cluster's log
goes through ``logging`` at ERROR (its start-up warnings are not the run's news).
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Executor, Future, ProcessPoolExecutor, wait
from typing import Any
from urllib.parse import urlsplit

from .errors import ParameterError

__all__ = [
    "EXECUTORS",
    "check_executor_options",
    "check_scheduler_address",
    "local_executor",
    "open_executor",
    "open_local_executor",
    "process_pool",
    "run_jobs",
]

#: The kinds of :func:`open_executor`.
EXECUTORS = ("serial", "process", "dask")
#: Seconds a running scheduler has to answer the connection and the handshake.
CONNECT_TIMEOUT_S = 30.0
#: Seconds a Dask cluster may have no worker while jobs wait before the run is stopped.
NO_WORKER_TIMEOUT_S = 60.0
#: Seconds between two looks at a pool worker's parent, and at an executor's health.
POLL_S = 0.5


def _watch_parent(parent: int) -> None:
    while True:
        time.sleep(POLL_S)
        if os.getppid() != parent:  # the driver died (its workers are re-parented): stop now
            os.kill(os.getpid(), signal.SIGKILL)


def _pool_worker_start() -> None:
    """Initializer of pool workers: ignore Ctrl-C (the driver stops them) and die with the driver."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threading.Thread(target=_watch_parent, args=(os.getppid(),), daemon=True, name="safewing-parent").start()


def process_pool(workers: int) -> ProcessPoolExecutor:
    """A process pool of ``workers`` processes whose workers ignore Ctrl-C and die with this process."""
    return ProcessPoolExecutor(max_workers=workers, initializer=_pool_worker_start)


def run_jobs(
    function: Callable[[Any], Any],
    jobs: Sequence[Any],
    executor: Executor | None = None,
    *,
    on_result: Callable[[int, Any], None] | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> list[Any]:
    """Run ``function`` on every job; results in job order.

    Parameters
    ----------
    function : callable
        A module-level function (it travels to other processes by name), e.g.
        :func:`safewing.campaign.jobs.run_job`.
    jobs : sequence
        Whatever ``function`` takes (picklable when the executor runs other processes).
    executor : concurrent.futures.Executor, optional
        None runs serially here (for debugging and for one job).
    on_result : callable (index, result), optional
        Called in this process as each job finishes (in completion order): ledgers.
    progress : callable (done, total), optional
        Called with ``(0, total)`` first, then as each job finishes (a progress display).
    """
    jobs = list(jobs)
    results: list[Any] = [None] * len(jobs)
    finished = 0
    if progress is not None:
        progress(0, len(jobs))

    def collect(index: int, result: Any) -> None:
        nonlocal finished
        results[index] = result
        finished += 1
        if on_result is not None:
            on_result(index, result)
        if progress is not None:
            progress(finished, len(jobs))

    if executor is None:
        for index, job in enumerate(jobs):
            collect(index, function(job))
        return results
    futures = {executor.submit(function, job): index for index, job in enumerate(jobs)}
    health: Callable[[], str | None] | None = getattr(executor, "health", None)
    pending: set[Future] = set(futures)
    try:
        while pending:
            done, pending = wait(pending, timeout=POLL_S if health is not None else None, return_when=FIRST_COMPLETED)
            for future in sorted(done, key=futures.__getitem__):
                collect(futures[future], future.result())
            if not done and health is not None:
                reason = health()
                if reason is not None:
                    raise ParameterError(f"{reason}; {len(pending)} of {len(jobs)} tasks not finished")
    except BaseException:
        for future in futures:
            future.cancel()
        raise
    return results


def local_executor(workers: int | None, jobs: int) -> ProcessPoolExecutor | None:
    """A process pool over ``workers`` cores (default: all), or None when one process will do.

    Parameters
    ----------
    workers : int, optional
        At most this many processes (None: all cores).
    jobs : int
        The number of jobs: never more processes than jobs.
    """
    if workers is not None and (not isinstance(workers, int) or isinstance(workers, bool) or workers < 1):
        raise ParameterError(f"--workers: expected an integer >= 1, got {workers!r}")
    workers = min(workers or os.cpu_count() or 1, jobs)
    return process_pool(workers) if workers > 1 else None


@contextlib.contextmanager
def open_local_executor(workers: int | None, jobs: int) -> Iterator[ProcessPoolExecutor | None]:
    """:func:`local_executor` as a context manager: the pool is shut down on exit, pending jobs cancelled.

    Parameters
    ----------
    workers : int, optional
    jobs : int
        As for :func:`local_executor`.
    """
    executor = local_executor(workers, jobs)
    try:
        yield executor
    finally:
        if executor is not None:
            executor.shutdown(cancel_futures=True)


def check_executor_options(kind: str, workers: int | None = None, scheduler: str | None = None) -> None:
    """Refuse bad executor options before any work (see :func:`open_executor`).

    Parameters
    ----------
    kind : str
    workers : int, optional
    scheduler : str, optional
        As for :func:`open_executor`.

    Raises
    ------
    ParameterError
        Unknown kind, workers not an integer >= 1, a scheduler without ``dask`` or not an
        address, or ``dask`` without the distributed package.
    """
    if kind not in EXECUTORS:
        raise ParameterError(f"--executor: expected one of {', '.join(EXECUTORS)}, got {kind!r}")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise ParameterError(f"--workers: expected an integer >= 1, got {workers!r}")
    if scheduler is not None and kind != "dask":
        raise ParameterError(f"--scheduler: expected --executor dask with a scheduler address, got --executor {kind}")
    if scheduler is not None:
        check_scheduler_address(scheduler)
    if kind == "dask":
        try:
            import distributed  # noqa: F401
        except ImportError:
            raise ParameterError(
                "--executor dask: expected the dask extra (pip install 'safewing[dask]'), distributed is not importable"
            ) from None


def check_scheduler_address(scheduler: Any) -> None:
    """Refuse a scheduler address that is not ``tcp://HOST:PORT`` or ``tls://HOST:PORT`` (with TLS settings).

    Raises
    ------
    ParameterError
        Another scheme (``inproc://``, ``http://``, ...), no host, no port or one out of
        ``[1, 65535]``, or ``tls://`` without Dask's ``distributed.comm.tls`` client settings.
    """
    expected = "an address like tcp://HOST:PORT (or tls://HOST:PORT with Dask's TLS settings)"
    if not isinstance(scheduler, str) or not scheduler.isprintable():
        raise ParameterError(f"--scheduler: expected {expected}, got {scheduler!r}")
    try:
        parts = urlsplit(scheduler)
        port = parts.port
    except ValueError:
        raise ParameterError(f"--scheduler: expected {expected}, got {scheduler!r} (bad port)") from None
    if parts.scheme not in ("tcp", "tls"):
        raise ParameterError(f"--scheduler: expected {expected}, got the scheme {parts.scheme or 'none'!r}")
    if not parts.hostname or port is None or not 1 <= port <= 65535 or parts.path not in ("", "/"):
        raise ParameterError(f"--scheduler: expected {expected}, got {scheduler!r}")
    if parts.scheme == "tls":
        import dask

        tls = dask.config.get("distributed.comm.tls", default={}) or {}
        client = tls.get("client", {}) if isinstance(tls, dict) else {}
        if not (isinstance(client, dict) and client.get("cert")) and not (isinstance(tls, dict) and tls.get("ca-file")):
            raise ParameterError(
                "--scheduler: expected Dask's TLS settings for tls:// (distributed.comm.tls.ca-file and "
                "distributed.comm.tls.client.cert in the Dask configuration), got none"
            )


class _DaskExecutor(Executor):
    """A Dask client's executor with :meth:`health`: a cluster left without workers is news."""

    def __init__(self, client: Any, no_worker_timeout_s: float = NO_WORKER_TIMEOUT_S):
        self.client = client
        self.inner = client.get_executor(pure=False, retries=2)
        self.no_worker_timeout_s = no_worker_timeout_s
        self.since: float | None = None

    def submit(self, fn, /, *args, **kwargs):
        return self.inner.submit(fn, *args, **kwargs)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        self.inner.shutdown(wait=wait)

    def health(self) -> str | None:
        """None while the cluster has a worker (or lost them less than the timeout ago), else why not."""
        try:
            workers = len(self.client.scheduler_info().get("workers", {}))
        except Exception as exc:  # the scheduler itself is gone: said as the run's failure
            return f"--executor dask: the scheduler does not answer ({type(exc).__name__}: {exc})"
        if workers:
            self.since = None
            return None
        now = time.monotonic()
        self.since = now if self.since is None else self.since
        if now - self.since >= self.no_worker_timeout_s:
            return f"--executor dask: no worker left for {self.no_worker_timeout_s:g} s (all lost)"
        return None


def _connect(scheduler: str) -> Any:
    """A client of the scheduler at ``scheduler``, the connection and handshake bounded in time."""
    import dask
    from distributed import Client

    timeout = f"{CONNECT_TIMEOUT_S:g}s"
    try:
        with dask.config.set({"distributed.comm.timeouts.connect": timeout}):
            return Client(scheduler, timeout=timeout)
    except (OSError, TimeoutError) as exc:
        raise ParameterError(
            f"--scheduler: cannot connect to {scheduler} within {CONNECT_TIMEOUT_S:g} s ({type(exc).__name__})"
        ) from None
    except (MemoryError, ValueError, TypeError, EOFError) as exc:  # it answered, and not as Dask does
        raise ParameterError(
            f"--scheduler: expected a Dask scheduler at {scheduler}, got another answer ({type(exc).__name__})"
        ) from None


@contextlib.contextmanager
def open_executor(kind: str, workers: int | None = None, scheduler: str | None = None) -> Iterator[Any]:
    """The executor of ``kind`` (None for ``serial``), shut down on exit.

    Parameters
    ----------
    kind : {"serial", "process", "dask"}
    workers : int, optional
        Processes of the pool or of the local Dask cluster (default: all cores).
    scheduler : str, optional
        With ``dask``: the address of a running scheduler (trusted; see the module docstring).
    """
    check_executor_options(kind, workers, scheduler)
    if kind == "serial":
        yield None
        return
    if kind == "process":
        import multiprocessing

        before = set(multiprocessing.active_children())
        pool = process_pool(workers or os.cpu_count() or 1)
        try:
            yield pool
        except BaseException:
            # Interrupted (Ctrl-C, SIGTERM) or failed: the tasks in flight are lost either way (a
            # campaign's ledger holds the finished ones), so the workers are stopped now rather
            # than awaited, and none is left behind.
            pool.shutdown(wait=False, cancel_futures=True)
            for child in set(multiprocessing.active_children()) - before:
                child.terminate()
                child.join(timeout=10)
            raise
        pool.shutdown(wait=True)
        return
    import logging

    from distributed import Client, LocalCluster

    cluster = None
    if scheduler is None:
        cluster = LocalCluster(
            n_workers=workers or os.cpu_count() or 1,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
            worker_dashboard_address=None,
            silence_logs=logging.ERROR,
        )
        client = Client(cluster)
    else:
        client = _connect(scheduler)
    try:
        yield _DaskExecutor(client)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
