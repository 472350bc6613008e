"""Start-up of the command line's process: answer signals at once, leave out an import.

:func:`exit_on_signals` makes SIGINT and SIGTERM end the process with status 130 or 143
and one line, no traceback, from the top of ``workbench/cli/main.py`` until
:func:`workbench.cli.main.main` installs the handlers of the run: the imports take a
second or more, and nothing is written during them. (A signal in the few milliseconds
before Python runs that line, while the interpreter itself starts, still gets the
interpreter's default: killed by the signal.)

``import cvxpy`` (up to CVXPY 1.9.3; 1.9.4 no longer does) imports :mod:`scipy.stats`,
only for ``scipy.stats.entropy`` in one atom (``quantum_rel_entr``) that the workbench
never builds. On this project's machine that import costs over a second of the main
job's few. :func:`defer_scipy_stats` puts a stand-in in its place until a name of it is
used; then the real module is imported and answers, so every name still imports and
works (with a CVXPY that does not import it, the stand-in is never touched). Only
``python -m workbench`` calls it, for its own process (and the workers it forks): the
library never changes the imports of a user's process.
"""

from __future__ import annotations

import importlib
import importlib.machinery
import importlib.util
import os
import signal
import sys
import types


def _exit_now(signum, frame) -> None:
    os.write(2, b"python -m workbench: interrupted while starting; nothing was written\n")
    os._exit(128 + signum)


def exit_on_signals() -> None:
    """SIGTERM, and SIGINT unless it is ignored, end the process at once: 128 + signal."""
    signal.signal(signal.SIGTERM, _exit_now)
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        signal.signal(signal.SIGINT, _exit_now)


class _DeferredStats(types.ModuleType):
    """Stands in for :mod:`scipy.stats` until a name of it is used."""

    def __getattr__(self, name):
        if name == "entropy":  # cvxpy's ``from scipy.stats import entropy``, at import
            return _entropy
        return getattr(_real_stats(), name)


def _real_stats() -> types.ModuleType:
    if isinstance(sys.modules.get("scipy.stats"), _DeferredStats):
        del sys.modules["scipy.stats"]
    return importlib.import_module("scipy.stats")


def _entropy(*args, **kwargs):
    return _real_stats().entropy(*args, **kwargs)


def defer_scipy_stats() -> bool:
    """Put the stand-in in ``sys.modules["scipy.stats"]``; False if it is imported already
    (or SciPy is missing), and nothing changes."""
    if "scipy.stats" in sys.modules:
        return False
    scipy = importlib.util.find_spec("scipy")  # found, not executed
    if scipy is None:
        return False
    spec = importlib.machinery.PathFinder.find_spec(
        "scipy.stats", scipy.submodule_search_locations
    )
    if spec is None:
        return False
    stand_in = _DeferredStats("scipy.stats")
    # a package: ``from scipy.stats import x`` looks the name up, a submodule is found
    stand_in.__path__ = list(spec.submodule_search_locations)
    stand_in.__file__ = spec.origin
    sys.modules["scipy.stats"] = stand_in
    return True
