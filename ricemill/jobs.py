"""Independent jobs on a process pool or a Dask cluster, results as they finish.

Used by ``ricepsd measure`` (one job per photo) and ``ricedem sweep`` (one
job per scene variant).  The caller stores each result as it arrives, so a
worker that dies or a cluster that is stopped loses only the jobs in flight,
and a re-run can skip what is already stored.

Backends:

* ``serial``: in this process (``jobs == 1``);
* ``process``: :class:`concurrent.futures.ProcessPoolExecutor` with ``jobs``
  workers (the fallback when Dask is not installed);
* ``dask``: ``dask.distributed`` (``pip install ricemill[dask]``), on an
  existing cluster (``scheduler="tcp://host:8786"``) or on a local cluster of
  ``jobs`` worker processes with one thread each.  Dask re-runs the tasks of
  a worker that dies on the surviving workers.

Workers get ``NUMBA_NUM_THREADS=1`` and ``OMP_NUM_THREADS=1`` (one core per
job), and all workers on one machine share Numba's on-disk kernel cache
(``cache=True`` writes next to the package), so they do not each recompile.
"""
from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import contextmanager

WORKER_ENV = {"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "OPENCV_NUM_THREADS": "1"}


def have_dask() -> bool:
    try:
        import distributed  # noqa: F401
    except ImportError:
        return False
    return True


def choose_backend(backend: str, jobs: int, scheduler: str | None) -> str:
    """Resolve ``auto``: Dask when a scheduler is given, else a pool when jobs > 1."""
    if backend not in ("auto", "serial", "process", "dask"):
        raise ValueError(f"unknown backend {backend!r}: use auto, serial, process or dask")
    if scheduler and backend not in ("auto", "dask"):
        raise ValueError("--scheduler needs the dask backend")
    if backend == "dask" or scheduler:
        if not have_dask():
            raise ValueError("the dask backend needs dask.distributed: pip install 'ricemill[dask]'")
        return "dask"
    if backend == "auto":
        return "process" if jobs > 1 else "serial"
    return backend


@contextmanager
def _worker_env():
    old = {k: os.environ.get(k) for k in WORKER_ENV}
    os.environ.update(WORKER_ENV)
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


@contextmanager
def dask_client(jobs: int, scheduler: str | None = None):
    """A ``distributed.Client``: connected to ``scheduler`` or to a new local cluster."""
    from distributed import Client, LocalCluster

    if scheduler:
        client = Client(scheduler, timeout="20s")
        try:
            yield client
        finally:
            client.close()
        return
    with _worker_env():
        cluster = LocalCluster(n_workers=max(1, jobs), threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=40)
    client = Client(cluster)
    try:
        yield client
    finally:
        client.close()
        cluster.close()


def run_jobs(fn: Callable, items: Iterable, *, backend: str = "auto", jobs: int = 1,
             scheduler: str | None = None, client=None) -> Iterator[tuple[int, object, BaseException | None]]:
    """Run ``fn(item)`` for every item; yield ``(index, result, error)`` as each finishes.

    ``error`` is the exception a job raised (its result is then None); one
    failing job never stops the others.  ``client`` may be an existing
    ``distributed.Client`` (then ``jobs``/``scheduler`` are ignored).
    """
    items = list(items)
    if not items:
        return
    kind = "dask" if client is not None else choose_backend(backend, jobs, scheduler)
    if kind == "serial":
        for i, it in enumerate(items):
            try:
                yield i, fn(it), None
            except Exception as exc:  # noqa: BLE001 - reported per job
                yield i, None, exc
        return
    if kind == "process":
        # 'spawn': a forked child of a process that has run Numba's OpenMP pool would abort
        # (GNU OpenMP is not fork-safe), and fork copies whatever threads the parent holds
        ctx = multiprocessing.get_context("spawn")
        with _worker_env(), ProcessPoolExecutor(max_workers=min(jobs, len(items)), mp_context=ctx) as ex:
            futs = {ex.submit(fn, it): i for i, it in enumerate(items)}
            for f in as_completed(futs):
                exc = f.exception()
                yield futs[f], (None if exc else f.result()), exc
        return
    from distributed import as_completed as dask_completed

    def _run(c):
        futs = [c.submit(fn, it, pure=False, retries=2) for it in items]
        index = {f.key: i for i, f in enumerate(futs)}
        for f in dask_completed(futs):
            try:
                yield index[f.key], f.result(), None
            except Exception as exc:  # noqa: BLE001
                yield index[f.key], None, exc

    if client is not None:
        yield from _run(client)
    else:
        with dask_client(jobs, scheduler) as c:
            yield from _run(c)
