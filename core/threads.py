"""The threads the estimator may use, and numpy's BLAS kept to one of them (issue 16).

numpy's BLAS (OpenBLAS in the wheels Blender and PyPI ship) threads every matrix
product over all cores. The descriptor field's products are a few hundred
kilobytes each, dozens per estimate: threading each one costs more than it
gains, and the BLAS's idle threads spin on the cores the rest of the estimate
needs. Kept to one BLAS thread, the field runs whole buckets of queries on the
cores instead (numpy releases the GIL in its products and ufuncs): 8,000
queries of a 1,000-object reference took 0.62 s with two BLAS threads and
0.42 s with one BLAS thread and two bucket threads on a 2-core machine. It
also takes the core count out of the results: OpenBLAS's sums change in the
seventh digit with its thread count, one thread gives the same features on
every machine.

numpy has no call that sets its BLAS's threads at run time; ``threadpoolctl``
(a small pure-Python package: in requirements.txt and bundled with the
extension as a wheel) does, for OpenBLAS, MKL and BLIS on every platform. It is
optional, like the torch backend: without it the BLAS keeps its own thread
count and the buckets run one after another.
"""
from __future__ import annotations

import os
import threading
from types import TracebackType

# Thread counts a parent process (a manifest batch, a farm's job script) hands to its
# workers; the BLAS and OpenMP pools read them when they start.
THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def available_cores() -> int:
    """The cores this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def thread_budget() -> int:
    """The threads this process's work may use: its cores, or fewer where one of
    ``THREAD_VARIABLES`` says so (a worker's share of the cores)."""
    limits = []
    for name in THREAD_VARIABLES:
        try:
            limits.append(int(os.environ.get(name, "")))
        except ValueError:
            continue
    return max(1, min([available_cores(), *(n for n in limits if n > 0)]))


class SingleThreadedBlas:
    """A context in which the process's BLAS libraries run one thread each.

    The BLAS thread count belongs to the process, not to a thread, so there is
    one instance per process (``SINGLE_THREADED_BLAS``): callers on several
    threads share one limit, set when the first enters and restored when the
    last leaves. Without ``threadpoolctl``, or where it finds no BLAS it can set,
    it changes nothing and ``active`` is False.
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._inside = 0
        self._controller = None
        self._limiter = None
        self._checked = False

    @property
    def active(self) -> bool:
        """Whether the BLAS can be (and inside the context is) kept to one thread."""
        with self._lock:
            return self._load() is not None

    def _load(self):
        if not self._checked:
            self._checked = True
            try:
                from threadpoolctl import ThreadpoolController
                controller = ThreadpoolController()
                found = any(lib["user_api"] == "blas" for lib in controller.info())
            except Exception:   # not installed, or it cannot read this process's libraries: speed only
                return None
            # a BLAS it cannot set (Apple's Accelerate, a vendor build) keeps its own threads
            self._controller = controller if found else None
        return self._controller

    def __enter__(self) -> "SingleThreadedBlas":
        with self._lock:
            controller = self._load()
            if controller is not None and self._inside == 0:
                self._limiter = controller.limit(limits=1, user_api="blas")
            self._inside += 1
        return self

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 traceback: TracebackType | None) -> None:
        with self._lock:
            self._inside -= 1
            if self._inside == 0 and self._limiter is not None:
                self._limiter.restore_original_limits()
                self._limiter = None


SINGLE_THREADED_BLAS = SingleThreadedBlas()
