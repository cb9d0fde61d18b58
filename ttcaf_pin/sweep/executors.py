"""Where a sweep's tasks run: one :class:`concurrent.futures.Executor`-shaped interface
over the calling process, a local process pool and a Dask cluster."""

from __future__ import annotations

import concurrent.futures as cf
import os

from ..exceptions import ConfigurationError

__all__ = ["SerialExecutor", "make_executor", "terminate_pool"]

_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def _limit_threads() -> None:
    """One BLAS/OpenMP thread per worker (tasks are the parallelism)."""
    for k in _THREAD_VARS:
        os.environ.setdefault(k, "1")
    try:  # effective even after numpy is loaded, when threadpoolctl is there
        from threadpoolctl import threadpool_limits

        threadpool_limits(1)
    except Exception:  # noqa: BLE001 - optional
        pass


class SerialExecutor(cf.Executor):
    """Runs each task in the calling process, at ``submit`` (no parallelism)."""

    def submit(self, fn, /, *args, **kwargs):
        fut: cf.Future = cf.Future()
        try:
            fut.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # noqa: BLE001 - delivered through the future
            fut.set_exception(exc)
        return fut


def _process_pool(workers: int) -> cf.Executor:
    import multiprocessing as mp

    # forkserver: no fork of a process that may hold threads (tqdm, dask, ...)
    method = "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"
    return cf.ProcessPoolExecutor(
        max_workers=workers, mp_context=mp.get_context(method), initializer=_limit_threads
    )


def terminate_pool(ex: cf.ProcessPoolExecutor) -> None:
    if hasattr(ex, "terminate_workers"):  # Python >= 3.14
        ex.terminate_workers()
        return
    procs = list((getattr(ex, "_processes", None) or {}).values())
    ex.shutdown(wait=False, cancel_futures=True)
    for proc in procs:
        try:
            proc.terminate()
        except Exception:  # noqa: BLE001 - already gone
            pass


def _dask_executor(scheduler: str | None, workers: int | None):
    """``(executor, close, label)`` on a Dask scheduler, or a new LocalCluster."""
    try:
        import logging

        from distributed import Client, LocalCluster
    except ImportError:
        raise ConfigurationError(
            "the dask scheduler needs the optional dependency dask[distributed]: "
            "pip install 'ttcaf-pin[dask]'"
        ) from None
    if scheduler in (None, "local"):
        cluster = LocalCluster(
            n_workers=workers or 2,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            silence_logs=logging.ERROR,
        )
        client = Client(cluster)
        label = f"dask LocalCluster ({workers or 2} workers)"

        def close():
            client.close()
            cluster.close()
    else:
        try:
            client = Client(scheduler, timeout="10s")
        except (OSError, TimeoutError) as exc:
            raise ConfigurationError(
                f"cannot connect to the dask scheduler at {scheduler!r}: {exc}"
            ) from None
        label = f"dask {scheduler}"
        close = client.close
    return client.get_executor(pure=False), close, label


def make_executor(executor, workers, scheduler):
    """``(executor, close or None, label, max_pending)``."""
    if workers is not None and (isinstance(workers, bool) or int(workers) < 1):
        raise ConfigurationError(f"workers must be >= 1, got {workers!r}")
    if executor is None:
        executor = "dask" if scheduler else "process"
    if isinstance(executor, str):
        if executor == "serial":
            return SerialExecutor(), None, "serial", 1
        if executor == "process":
            n = workers or os.cpu_count() or 1
            ex = _process_pool(n)
            return ex, lambda: ex.shutdown(wait=True), f"process pool ({n} workers)", None
        if executor == "dask":
            ex, close, label = _dask_executor(scheduler, workers)
            return ex, close, label, None
        raise ConfigurationError(
            f"unknown executor {executor!r}; valid: serial, process, dask, or an Executor"
        )
    if hasattr(executor, "get_executor") and not isinstance(executor, cf.Executor):
        return executor.get_executor(pure=False), None, "dask client", None  # a dask Client
    if not hasattr(executor, "submit"):
        raise ConfigurationError(f"not an executor: {executor!r}")
    return executor, None, type(executor).__name__, None
