"""Where the chunks of a run are computed: in this process, in local worker processes, or on
a Dask cluster. One small interface, `map(fn, shared, tasks)`, that yields fn(shared, task)
for every task, in task order; `shared` (the profile, the navigation plan) is sent to each
worker once, not with every task.

Every sample's randomness comes from its index, so a chunk's results depend only on the
sample indices it holds: any backend, worker count and chunk size give the same numbers.
"""

from __future__ import annotations

import multiprocessing
import signal
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Protocol

from oscbudget.errors import WorkerLost


class Backend(Protocol):
    """Runs fn(shared, task) for every task, results in task order (InProcess, Processes, Dask)."""

    workers: int

    def map(self, fn: Callable[[Any, Any], Any], shared: Any, tasks: Iterable[Any]) -> Iterator[Any]:
        """fn(shared, task) for every task, the results in task order.

        Parameters
        ----------
        fn : callable
            fn(shared, task) -> result.
        shared : object
            What every task shares (sent once to each worker).
        tasks : iterable
            The tasks.

        Returns
        -------
        iterator
            The results, in task order.
        """


class InProcess:
    """The chunks one after the other, in this process (numba's threads inside each)."""

    workers = 1

    def map(self, fn: Callable[[Any, Any], Any], shared: Any, tasks: Iterable[Any]) -> Iterator[Any]:
        """As `Backend.map`."""
        return (fn(shared, t) for t in tasks)

    def close(self) -> None:
        """Release the backend's resources (processes, the cluster's client)."""
        pass


_WORKER: tuple[Callable[[Any, Any], Any], Any] | None = None


def _start_worker(fn: Callable[[Any, Any], Any], shared: Any) -> None:
    import numba

    global _WORKER
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):  # the parent's to handle: it ends the pool
        signal.signal(sig, signal.SIG_IGN)
    numba.set_num_threads(1)
    _WORKER = (fn, shared)


def _call(task: Any) -> Any:
    assert _WORKER is not None, "a worker calls only after _init"
    fn, shared = _WORKER
    return fn(shared, task)


def _start_resource_tracker() -> None:
    """Start multiprocessing's resource tracker ignoring SIGHUP (it ignores SIGINT and SIGTERM
    itself): a hang-up sent to the whole process group is the run's to handle, and a tracker
    killed by it is started again by the pool with an empty cache, which then prints a
    traceback for every semaphore the old one held. An ignored signal stays ignored across the
    tracker's exec."""
    import threading
    from multiprocessing import resource_tracker

    if threading.current_thread() is not threading.main_thread():
        resource_tracker.ensure_running()
        return
    old = signal.signal(signal.SIGHUP, signal.SIG_IGN)
    try:
        resource_tracker.ensure_running()
    finally:
        signal.signal(signal.SIGHUP, old)


def _end_of_results(pool: ProcessPoolExecutor) -> None:
    """Close this process's end for writing of the pool's result pipe, once its workers are
    killed. The pool's thread may be reading a result that a killed worker had half sent (a
    chunk's columns are many pipe buffers long); this process holds the pipe's other end
    too, so without this the thread waits for the rest for ever, and shutdown(wait=True)
    with it: a Ctrl-C that never ends the run. With no writer left the thread reads the end
    of the pipe, finds the pool broken and stops."""
    queue = getattr(pool, "_result_queue", None)  # a multiprocessing SimpleQueue (3.11 to 3.14)
    writer = getattr(queue, "_writer", None)
    if writer is not None:
        writer.close()


class Processes:
    """`workers` local processes (spawned, so no thread pool is forked), one numba thread
    each, started for each map; results come back in task order. The workers ignore Ctrl-C,
    SIGTERM and SIGHUP; a map stopped early (by any of them, or an error) kills them, so an
    interrupted run stops at once, not after the chunks in hand, and leaves no process behind.
    A worker that dies is WorkerLost."""

    def __init__(self, workers: int) -> None:
        self.workers = workers

    def map(self, fn: Callable[[Any, Any], Any], shared: Any, tasks: Iterable[Any]) -> Iterator[Any]:
        """As `Backend.map`."""
        _start_resource_tracker()
        # a process pool that says when a worker dies (killed, out of memory) instead of waiting for it
        pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=multiprocessing.get_context("spawn"),
                                   initializer=_start_worker, initargs=(fn, shared))
        try:
            # submitted one by one, not by pool.map, whose iterator cancels the futures left when
            # it is stopped: the pool's thread then fails on them as it breaks (InvalidStateError)
            futures = [pool.submit(_call, t) for t in tasks]
            for f in futures:
                yield f.result()
        except BrokenProcessPool:
            raise WorkerLost("a worker process died under a chunk (killed, or out of memory; from a Python script, "
                             "the workers import it again: call oscbudget.run under `if __name__ == \"__main__\":`)"
                             ) from None
        except BaseException:  # Ctrl-C, an error, or the caller stopped: do not finish the chunks in hand
            for proc in list((getattr(pool, "_processes", None) or {}).values()):  # 3.14: kill_workers()
                proc.kill()  # they ignore SIGTERM
            _end_of_results(pool)
            raise
        finally:
            pool.shutdown(wait=True, cancel_futures=True)

    def close(self) -> None:
        """Release the backend's resources (processes, the cluster's client)."""
        pass


def _one_thread(fn: Callable[[Any, Any], Any], shared: Any, task: Any) -> Any:
    """fn(shared, task) on one numba thread: on a Dask worker its own threads are the parallelism."""
    import numba

    numba.set_num_threads(1)
    return fn(shared, task)


class Dask:
    """A Dask distributed cluster at `address` (or a Client given directly). Each chunk runs
    on one thread of a worker (`dask worker --nthreads N` runs N chunks at once); `workers`
    counts the cluster's threads."""

    def __init__(self, address: str | None = None, client: Any = None) -> None:
        try:
            from distributed import Client
        except ImportError:  # pragma: no cover - the extra is not installed
            raise RuntimeError("--scheduler needs Dask: pip install 'oscbudget[dask]'") from None
        self._own = client is None
        self.client = client if client is not None else Client(address, timeout="10s")
        info = self.client.scheduler_info().get("workers", {})
        self.workers = max(1, sum(int(w.get("nthreads", 1)) for w in info.values()))

    def map(self, fn: Callable[[Any, Any], Any], shared: Any, tasks: Iterable[Any]) -> Iterator[Any]:
        """As `Backend.map`."""
        from distributed import KilledWorker

        tasks = list(tasks)
        on_workers = self.client.scatter(shared, broadcast=True)
        futures = self.client.map(_one_thread, [fn] * len(tasks), [on_workers] * len(tasks), tasks, pure=False)
        try:
            for f in futures:
                yield f.result()
        except KilledWorker as exc:
            raise WorkerLost(f"Dask gave up on a chunk whose workers kept dying ({exc})") from None
        finally:
            self.client.cancel(futures)

    def close(self) -> None:
        """Release the backend's resources (processes, the cluster's client)."""
        if self._own:
            self.client.close()
