"""The command line, ``python -m workbench reproduce|sweep``.

* :mod:`~workbench.cli.main` — ``reproduce``, its exit codes and its signals;
* :mod:`~workbench.cli.preflight` — the checks of ``reproduce`` before any file is
  written;
* :mod:`~workbench.cli.parser` — the parser, one option per scenario field;
* :mod:`~workbench.cli.sweep` — the ``sweep`` command;
* :mod:`~workbench.cli.startup` — what the process does before the heavy imports.

It is the top layer: nothing in the workbench imports it. This ``__init__`` imports none of
its modules, so that ``python -m workbench --help`` answers at once.
"""
