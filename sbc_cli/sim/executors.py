"""Where a sweep's work units run: in this process, in worker processes, on a Dask cluster.

An `Executor` maps a function over items and yields results as they finish,
in any order; a unit's logs depend only on the unit, so every executor
gives the same bytes. `ProcessExecutor` starts spawned workers that ignore
SIGINT (the parent decides when to stop), exit when their parent is gone
(a watchdog thread, so a `kill -9` of `sbc simulate` leaves no worker
behind), and are terminated when the parent stops early. Workers never
re-run the caller's script: the parent's `__main__` is hidden from them
while they start, so a library call in a script without an
`if __name__ == "__main__":` guard works. `DaskExecutor` submits to a
dask.distributed scheduler. Every process pool of sbc is one of these (the
sweep's units, `sbc reproduce`'s metrics split, `sbc sensitivity`'s
variants); `enumerate_unordered` says which item each result is of. A
result is held only until the caller has taken it (no list of finished
futures), so a long map's results never pile up in the caller or, with
Dask, on the workers. This module owns processes and clusters; it knows
nothing of units, logs or manifests.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import itertools
import multiprocessing as mp
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from typing import Any, Protocol

from sbc_cli.errors import ConfigError

__all__ = ["EXECUTORS", "DaskExecutor", "Executor", "ProcessExecutor", "SerialExecutor",
           "enumerate_unordered", "make_executor"]

EXECUTORS = ("local", "dask")
"""`--executor` values: local (this process or `--jobs` worker processes) or dask."""


class Executor(Protocol):
    """Runs work items; results may arrive in any order."""

    def map_unordered(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> Iterator[Any]: ...


class SerialExecutor:
    """Runs items one after another in this process."""

    def map_unordered(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> Iterator[Any]:
        for item in items:
            yield fn(item)


def _watch_parent(parent: int) -> None:
    while True:
        time.sleep(0.5)
        if os.getppid() != parent:
            os._exit(1)  # the parent died (kill -9): stop writing into its run


def _worker_init(parent: int) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True,
                     name="sbc-parent-watch").start()


@contextlib.contextmanager
def _main_hidden() -> Iterator[None]:
    """Spawned workers import the parent's `__main__` script unless it is hidden."""
    main = sys.modules.get("__main__")
    saved: dict[str, Any] = {k: main.__dict__[k] for k in ("__file__", "__spec__")
             if main is not None and k in main.__dict__}
    try:
        if main is not None:
            main.__dict__.pop("__file__", None)
            main.__dict__["__spec__"] = None
        yield
    finally:
        if main is not None:
            main.__dict__.pop("__spec__", None)
            main.__dict__.update(saved)


class ProcessExecutor:
    """Runs items in `jobs` spawned worker processes (each keeps its own scene)."""

    def __init__(self, jobs: int):
        self.jobs = jobs

    def map_unordered(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> Iterator[Any]:
        ctx = mp.get_context("spawn")
        with _main_hidden():
            pool = cf.ProcessPoolExecutor(max_workers=self.jobs, mp_context=ctx,
                                          initializer=_worker_init, initargs=(os.getpid(),))
            try:
                # as_completed drops each future it yields; holding the list would keep
                # every result (a sweep's finished units) until the last one is done
                done = cf.as_completed([pool.submit(fn, item) for item in items])
                for fut in done:
                    result = fut.result()
                    del fut
                    yield result
            except BaseException:
                _stop(pool)
                raise
            finally:
                pool.shutdown(wait=True, cancel_futures=True)


def _stop(pool: cf.ProcessPoolExecutor) -> None:
    """Cancel what has not started and terminate the workers (they may be mid-unit)."""
    # The public API cannot stop a running task; the workers are ours to end.
    procs = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        with contextlib.suppress(Exception):
            p.terminate()
    for p in procs:
        with contextlib.suppress(Exception):
            p.join(5)


IN_FLIGHT_PER_JOB = 4
"""Items a Dask executor keeps submitted per worker thread: enough that no worker waits
for the next (the sweep's batches take seconds, a round trip milliseconds)."""


class DaskExecutor:
    """Runs items on a dask.distributed cluster (`--executor dask --scheduler ADDRESS`).

    The workers must have sbc installed and see the run folder at the same
    path (a shared file system); results come back to this process, which
    writes the manifest.
    """

    def __init__(self, scheduler: Any):
        try:
            from distributed import Client
        except ImportError:
            raise ConfigError("--executor dask needs dask.distributed: pip install "
                              "'sbc[dask]'") from None
        self._owned = not hasattr(scheduler, "submit")
        try:
            self.client = Client(scheduler) if self._owned else scheduler
        except (OSError, ValueError, TypeError) as e:
            raise ConfigError(f"--scheduler {scheduler}: cannot connect to a Dask scheduler "
                              f"({e})") from None
        workers = self.client.scheduler_info().get("workers", {})
        self.jobs = max(1, sum(int(w.get("nthreads", 1)) for w in workers.values()))

    def map_unordered(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> Iterator[Any]:
        """fn(item) for every item as the results finish, at most `IN_FLIGHT_PER_JOB` x
        jobs items submitted at a time: the scheduler and this process hold a window of
        items, not the whole plan (a 1,000-set sweep's was an 82 MB graph)."""
        from distributed import as_completed

        pending = iter(items)
        window = IN_FLIGHT_PER_JOB * self.jobs
        done = as_completed([self.client.submit(fn, item, pure=False)
                             for item in itertools.islice(pending, window)])
        try:
            for fut in done:  # a future released as soon as it is read: the worker drops it
                result = fut.result()
                del fut
                for item in itertools.islice(pending, 1):
                    done.add(self.client.submit(fn, item, pure=False))
                yield result
        except BaseException:
            self.client.cancel(list(done.futures))
            raise

    def close(self) -> None:
        """Close the client if this executor opened it."""
        if self._owned:
            self.client.close()


def _indexed(job: tuple[int, Callable[[Any], Any], Any]) -> tuple[int, Any]:
    k, fn, item = job
    return k, fn(item)


def enumerate_unordered(executor: Executor, fn: Callable[[Any], Any], items: Iterable[Any]
                        ) -> Iterator[tuple[int, Any]]:
    """(index of the item, fn(item)) for every item, as the results finish (any order).

    `fn` must be picklable (a module-level function) for worker processes and Dask.
    """
    jobs = [(k, fn, item) for k, item in enumerate(items)]
    yield from executor.map_unordered(_indexed, jobs)


def make_executor(executor: str = "local", jobs: int = 1, scheduler: str | None = None
                  ) -> Executor:
    """The executor the CLI options name."""
    if executor == "dask":
        if not scheduler:
            raise ConfigError("--executor dask needs --scheduler ADDRESS (e.g. "
                              "tcp://head-node:8786)")
        return DaskExecutor(scheduler)
    if executor != "local":
        raise ConfigError(f"--executor must be one of {', '.join(EXECUTORS)}, got {executor!r}")
    if scheduler:
        raise ConfigError("--scheduler needs --executor dask")
    return SerialExecutor() if jobs <= 1 else ProcessExecutor(jobs)
