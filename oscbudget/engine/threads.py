"""Compiled loops over samples, spread over threads.

Each kernel's loop over samples is compiled once as a plain function over a range of its
iterations (numba njit with nogil, so it runs without the GIL) and run here on
numba.get_num_threads() threads, each range a contiguous part of the samples. numba's
parallel=True does the same, but its passes over loop bodies as large as these kernels'
took minutes to compile (80 s for the analytic kernel, 160 s for the ODE kernel, against
16 s and 30 s as plain functions). A sample's numbers do not depend on the range it
falls in, so they do not depend on the thread count either.
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor

import numba

#: ranges per thread: small enough parts that a thread that drew slow samples is not left last
PARTS_PER_THREAD = 4


def over_threads(kernel: Callable[..., None], n: int, *args: object) -> None:
    """kernel(lo, hi, *args) over the iterations 0 .. n - 1, in parts on the threads.

    Parameters
    ----------
    kernel : callable
        A compiled function over a range of iterations (nogil).
    n : int
        The iterations [-].
    *args
        The kernel's other arguments.
    """
    threads = max(1, min(numba.get_num_threads(), n))
    parts = min(n, threads * PARTS_PER_THREAD) if threads > 1 else 1
    edges = [n * k // parts for k in range(parts + 1)]
    # on threads even when there is one: the main thread only waits, so a signal (Ctrl-C,
    # SIGTERM) is handled at once, not when a compiled loop of hours returns
    pool = ThreadPoolExecutor(threads)
    try:
        for f in [pool.submit(kernel, lo, hi, *args) for lo, hi in zip(edges[:-1], edges[1:], strict=True)]:
            f.result()
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)  # the parts running cannot be stopped: the process ends
        raise
    pool.shutdown()
