"""One BLAS thread for the library's small dense work (private helper).

The MPC's matrices are tens to a few hundred rows; on a 2-core machine shared with other
jobs, OpenBLAS's extra threads only contend for the cores and make such products several
times slower (the issue measured 26 s instead of 4 s for the study on a loaded machine).
:func:`blas_threads` limits BLAS with threadpoolctl around coarse units of work (a whole
closed loop, building a study), because entering the context manager itself costs
about a millisecond.
"""

from __future__ import annotations

import contextlib

#: BLAS threads inside the library's dense work.
LIBRARY_BLAS_THREADS = 1


@contextlib.contextmanager
def blas_threads(limit: int = LIBRARY_BLAS_THREADS):
    """Limit BLAS to ``limit`` threads inside the block (a no-op without threadpoolctl)."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - threadpoolctl is a dependency
        yield
        return
    with threadpool_limits(limits=limit, user_api="blas"):
        yield
