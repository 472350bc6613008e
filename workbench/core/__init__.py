"""The foundation every other subpackage stands on; it implements no part of the paper.

* :mod:`~workbench.core.errors` — :class:`SolveError`, :class:`InfeasibleError` and
  :class:`ArgumentTypeError`;
* :mod:`~workbench.core.validate` — argument checks that raise a clear ``ValueError``;
* :mod:`~workbench.core.paper` — the paper's numbers, which defaults elsewhere refer to;
* :mod:`~workbench.core.threads` — the BLAS thread limit of the library's small dense work;
* :mod:`~workbench.core.outputs` — whole-or-absent output files and run folders;
* :mod:`~workbench.core.parallel` — the worker pool of ``reproduce``;
* :mod:`~workbench.core.show` — a CVXPY problem as the paper writes it (``wb.show``).

It imports nothing from the rest of the workbench, and this ``__init__`` imports none of
its modules (the command line imports some of them before the heavy ones).
"""
