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
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from typing import Any

from .errors import ParameterError

__all__ = [
    "EXECUTORS",
    "check_executor_options",
    "local_executor",
    "open_executor",
    "open_local_executor",
    "run_jobs",
]

#: The kinds of :func:`open_executor`.
EXECUTORS = ("serial", "process", "dask")


def run_jobs(
    function: Callable[[Any], Any],
    jobs: Sequence[Any],
    executor: Executor | None = None,
    *,
    on_result: Callable[[int, Any], None] | None = None,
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
        Called in this process as each job finishes (in completion order): progress, ledgers.
    """
    jobs = list(jobs)
    results: list[Any] = [None] * len(jobs)
    if executor is None:
        for index, job in enumerate(jobs):
            results[index] = function(job)
            if on_result is not None:
                on_result(index, results[index])
        return results
    futures = {executor.submit(function, job): index for index, job in enumerate(jobs)}
    try:
        for future in as_completed(futures):
            index = futures[future]
            results[index] = future.result()
            if on_result is not None:
                on_result(index, results[index])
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
    return ProcessPoolExecutor(max_workers=workers) if workers > 1 else None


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
    if scheduler is not None and (not isinstance(scheduler, str) or "://" not in scheduler):
        raise ParameterError(f"--scheduler: expected an address like tcp://HOST:PORT, got {scheduler!r}")
    if kind == "dask":
        try:
            import distributed  # noqa: F401
        except ImportError:
            raise ParameterError(
                "--executor dask: expected the dask extra (pip install 'safewing[dask]'), distributed is not importable"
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
        pool = ProcessPoolExecutor(max_workers=workers or os.cpu_count() or 1)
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
        )
        client = Client(cluster)
    else:
        try:
            client = Client(scheduler, timeout=30)
        except (OSError, TimeoutError) as exc:
            raise ParameterError(f"--scheduler: cannot connect to {scheduler} ({exc})") from None
    try:
        yield client.get_executor(pure=False, retries=2)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
