"""The Dask engine of ``vislog campaign`` and ``vislog batch`` (the only module importing dask).

:func:`connect` gives a ``distributed.Client``: an embedded ``LocalCluster`` of worker processes
(one thread each) sized to the machine, or a cluster started with ``dask scheduler`` /
``dask worker`` (``--scheduler tcp://HOST:PORT`` or ``--scheduler-file``). :func:`run_unordered`
maps a module-level function over small arguments (``pure=False``: every call runs, none is
deduplicated) and yields results as they complete. Every job first pins OpenCV and the BLAS
libraries to one thread (:func:`_pinned`), so N workers use N cores whatever the cluster.

A worker that dies mid-job: the scheduler re-runs its jobs on the others; a job that killed
``distributed.scheduler.allowed-failures`` workers (3 here; the scheduler's own setting on an
external cluster) ends the command with :class:`ClusterError`.
"""

from __future__ import annotations

import contextlib
import os
import threading
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

from vislog.errors import VislogError

#: Exit code of an unreachable scheduler or a job the cluster could not finish.
EXIT_CLUSTER = 5
#: Environment of LocalCluster workers: one BLAS/OpenMP thread each (set before numpy loads).
THREAD_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
ALLOWED_FAILURES = 3


class ClusterError(VislogError):
    """The Dask scheduler cannot be reached, or the cluster could not finish a job."""

    exit_code = EXIT_CLUSTER


_PINNED = False


def _pin_threads() -> None:
    """One OpenCV and BLAS thread in this worker process (once per process)."""
    global _PINNED
    if _PINNED:
        return
    for k, v in THREAD_ENV.items():
        os.environ.setdefault(k, v)
    import cv2

    cv2.setNumThreads(1)
    _PINNED = True


def _pinned(fn: Callable[[Any], Any], arg: Any) -> Any:
    """The job preamble: pin threads, then ``fn(arg)``."""
    _pin_threads()
    return fn(arg)


@contextlib.contextmanager
def connect(
    scheduler: str | None = None,
    scheduler_file: Path | None = None,
    workers: int | None = None,
    *,
    deferred: list[Callable[[], None]] | None = None,
) -> Iterator[Any]:
    """A ``distributed.Client`` for the command; the embedded cluster is closed on exit.

    Parameters
    ----------
    scheduler : str, optional
        ``tcp://HOST:PORT`` of a running ``dask scheduler``.
    scheduler_file : Path, optional
        The JSON file of ``dask scheduler --scheduler-file``.
    workers : int, optional
        Worker processes of the embedded cluster (default: the CPU count); ignored with a
        scheduler (its workers are the cluster's).
    deferred : list, optional
        With a list, a normal exit closes the client at once but the embedded cluster (its
        scheduler and worker processes, about 0.4 s of waiting for them to stop) in a
        background thread, and appends to the list the function that waits for that close;
        the caller does its own remaining work (plots, pages) meanwhile and then calls it. An
        exception leaving the block closes everything before it propagates, as without the list.

    Raises
    ------
    ClusterError
        The scheduler cannot be reached within ``distributed.comm.timeouts.connect``.
    """
    import logging

    import dask
    from distributed import Client, LocalCluster

    if scheduler is not None or scheduler_file is not None:
        where = scheduler or f"--scheduler-file {scheduler_file}"
        if scheduler_file is not None and not scheduler_file.is_file():
            raise ClusterError(
                f"--scheduler-file {scheduler_file}: no such file; start the scheduler with "
                "dask scheduler --scheduler-file FILE"
            )
        try:
            client = Client(
                scheduler, scheduler_file=None if scheduler_file is None else str(scheduler_file)
            )
        except (OSError, TimeoutError, ValueError) as exc:
            raise ClusterError(
                f"cannot reach the Dask scheduler at {where} ({type(exc).__name__}); start it "
                "with dask scheduler and dask worker ADDRESS, or leave --scheduler out for a "
                "local cluster"
            ) from None
        with client:
            yield client
        return
    n = workers if workers is not None else (os.cpu_count() or 1)
    with dask.config.set({"distributed.scheduler.allowed-failures": ALLOWED_FAILURES}):
        cluster = LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=":0",  # a free port: no "port 8787 in use" warning on stderr
            silence_logs=logging.ERROR,
            env=dict(THREAD_ENV),
            preload=["vislog.campaign.worker_setup"],  # its close's heartbeat line off stderr
        )
        if deferred is None:
            with cluster, Client(cluster) as client:
                yield client
            return
        try:
            with Client(cluster) as client:
                yield client
        except BaseException:
            cluster.close()
            raise
        closing = threading.Thread(target=cluster.close, name="vislog-cluster-close", daemon=True)
        closing.start()
        deferred.append(closing.join)


def n_workers(client: Any) -> int:
    """Worker threads (job slots) connected to the client's scheduler now (0 if none yet)."""
    return int(sum(client.nthreads().values()))


def run_unordered(
    client: Any, fn: Callable[[Any], Any], args: Sequence[Any]
) -> Iterator[tuple[int, Any]]:
    """``(index, fn(args[index]))`` as each job completes, in completion order.

    ``fn`` must be a module-level function (workers import it by name); each argument is shipped
    as is, so keep them small (paths, parameters). A job's own exception is raised here; a job
    that killed too many workers raises :class:`ClusterError`.
    """
    from concurrent.futures import CancelledError

    from distributed import as_completed
    from distributed.scheduler import KilledWorker

    futures = client.map(_pinned, [fn] * len(args), list(args), pure=False)
    index = {f.key: i for i, f in enumerate(futures)}
    try:
        for fut, result in as_completed(futures, with_results=True):
            yield index[fut.key], result
    except KilledWorker as exc:
        raise ClusterError(
            f"a job was lost with {ALLOWED_FAILURES} dead workers ({exc}); check the workers' "
            "memory and logs, then rerun the same command to resume"
        ) from None
    except (CancelledError, OSError) as exc:  # includes distributed's CommClosedError
        raise ClusterError(
            f"lost the Dask scheduler or the job was cancelled ({type(exc).__name__}); restart "
            "the cluster and rerun the same command to resume"
        ) from None
    finally:
        client.cancel(futures)
