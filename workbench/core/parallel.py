r"""Independent pieces of work on several cores: a pool of forked worker processes.

The paper study is ten closed loops that share one compiled MPC, one plant and one
table of DMOC transfers, and then a handful of figures. None depends on another, so
:func:`workbench.report.run_study` and ``python -m workbench reproduce`` hand them to a
:class:`WorkerPool`.

Each worker is a **fork** of the caller: it starts with everything the caller has built
(the compiled problems, the factorizations, the imported modules) without pickling it.
The caller names such objects when it opens the pool (``WorkerPool(jobs, study=...)``)
and a task reads them back with :func:`inherited`. A task itself is a module-level
function with picklable arguments, and its result comes back by pickle.

With ``jobs=1``, or where fork is not available (Windows), every task runs in this
process, in order, with the same :func:`inherited` objects: the results are the same
either way, up to rounding (a worker's MPC re-solves are hot-started from its own
earlier solves).

Every worker limits BLAS to one thread, so that ``jobs`` workers use ``jobs`` cores.
A pool has at most :func:`max_jobs` workers: :data:`MAX_JOBS_PER_CORE` per core.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable
from concurrent.futures import Future, ProcessPoolExecutor

from workbench.core import validate as check
from workbench.core.threads import LIBRARY_BLAS_THREADS

_INHERITED: dict[str, object] = {}

#: Most worker processes per core of the machine (``--jobs 100000`` forked 700 workers).
MAX_JOBS_PER_CORE = 4


def inherited(name: str):
    """An object the pool's creator passed to :class:`WorkerPool` as ``name=...``."""
    return _INHERITED[name]


def default_jobs() -> int:
    """Worker processes to use by default: the cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def max_jobs() -> int:
    """The most worker processes a pool may have: :data:`MAX_JOBS_PER_CORE` per core."""
    return MAX_JOBS_PER_CORE * (os.cpu_count() or 1)


def can_fork() -> bool:
    """True where worker processes can be forked (POSIX)."""
    return "fork" in multiprocessing.get_all_start_methods()


def _init_worker() -> None:
    """A worker leaves Ctrl-C and SIGTERM to its parent, which stops the pool."""
    import signal

    from threadpoolctl import threadpool_limits

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)

    threadpool_limits(limits=LIBRARY_BLAS_THREADS, user_api="blas")  # for the worker's life


class WorkerPool:
    """Run tasks in ``jobs`` forked workers (or here, in order, when ``jobs`` is 1).

    Parameters
    ----------
    jobs : int
        Worker processes, 1 to :func:`max_jobs`.
    background : bool
        Fork a worker even for ``jobs=1``, so that the caller goes on with other work
        while the tasks run (where fork is available). Default False.
    **inherit
        Objects the tasks read with :func:`inherited`; each worker gets them by fork.

    Use it as a context manager; :meth:`submit` returns a
    :class:`concurrent.futures.Future`. A task that raises re-raises in ``result()``;
    a worker that dies raises :class:`concurrent.futures.process.BrokenProcessPool`.
    """

    def __init__(self, jobs: int, background: bool = False, **inherit) -> None:
        self.jobs = check.integer_in_range("jobs", jobs, 1, max_jobs())
        if not isinstance(background, bool):
            raise TypeError(f"background must be True or False, got {background!r}")
        self.background = background
        self.inherit = inherit
        self._executor: ProcessPoolExecutor | None = None

    def __enter__(self) -> WorkerPool:
        self._saved = dict(_INHERITED)
        _INHERITED.update(self.inherit)
        if (self.jobs > 1 or self.background) and can_fork():
            self._executor = ProcessPoolExecutor(
                max_workers=self.jobs,
                mp_context=multiprocessing.get_context("fork"),
                initializer=_init_worker,
            )
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            if self._executor is not None:
                if exc_type is not None:  # interrupted or failed: stop the workers now
                    for process in list(getattr(self._executor, "_processes", {}).values()):
                        process.terminate()
                self._executor.shutdown(wait=True, cancel_futures=True)
        finally:
            self._executor = None
            _INHERITED.clear()
            _INHERITED.update(self._saved)

    @property
    def parallel(self) -> bool:
        """True when the tasks run in worker processes."""
        return self._executor is not None

    def submit(self, fn: Callable, *args) -> Future:
        """Run ``fn(*args)`` in a worker (or now, here)."""
        if self._executor is not None:
            return self._executor.submit(fn, *args)
        future: Future = Future()
        try:
            future.set_result(fn(*args))
        except Exception as err:  # noqa: BLE001 - handed to the caller through result()
            future.set_exception(err)
        return future
