"""Start-up of every Python process of a grading child (the child and its Jupyter kernel).

Each submission costs a few fresh interpreters (the grading child, its kernel, the
re-check child), and most of their CPU time went into imports that no grading step
uses. Three are cut here, for these processes only; nothing is patched, and every name
still imports and works when it is used:

``rfc3987_syntax``
    jsonschema (through nbformat) imports it if it is installed, only to check the
    "iri" string format; it builds a parser at import time. No grading step checks that
    format, so it is hidden (jsonschema treats the package as absent).
``otter``
    ``import otter`` runs ``otter/__init__.py``, which imports the whole command-line
    API (Docker grading, exporters, pandas): about two CPU seconds. The grader needs
    ``otter.execute`` and ``otter.test_files``, the kernel ``otter.Notebook``. So
    ``otter`` is created here as the same package (same ``__path__`` and submodules)
    whose four top-level names ``api``, ``logs``, ``Notebook`` and ``__version__`` are
    imported when first used (PEP 562 module ``__getattr__``).
``scipy.stats``
    cvxpy imports it only for ``scipy.stats.entropy`` in one atom that no assignment
    uses; it costs over a second. ``scipy.stats`` is a stand-in that imports the real
    module on first use of any name, and whose ``entropy`` does so when called.
"""

import importlib
import importlib.machinery
import importlib.util
import sys
import types

sys.modules.setdefault("rfc3987_syntax", None)


# -- otter: the package without its eager top-level imports ------------------------------

_OTTER_NAMES = {
    "api": ("otter.api", None),
    "logs": ("otter.check.logs", None),
    "Notebook": ("otter.check.notebook", "Notebook"),
    "__version__": ("otter.version", "__version__"),
}


def _lazy_otter() -> None:
    spec = importlib.util.find_spec("otter")  # found, not executed
    if spec is None or "otter" in sys.modules:
        return
    otter = importlib.util.module_from_spec(spec)  # the package, __init__ not run

    def __getattr__(name):
        if name not in _OTTER_NAMES:
            raise AttributeError(f"module 'otter' has no attribute {name!r}")
        module, attribute = _OTTER_NAMES[name]
        value = importlib.import_module(module)
        if attribute is not None:
            value = getattr(value, attribute)
        setattr(otter, name, value)
        return value

    otter.__getattr__ = __getattr__
    otter.__all__ = list(_OTTER_NAMES)
    sys.modules["otter"] = otter


# -- scipy.stats: imported when first used -----------------------------------------------


class _LazyStats(types.ModuleType):
    """Stands in for ``scipy.stats`` until a name of it is used."""

    def __getattr__(self, name):
        if name == "entropy":  # cvxpy's ``from scipy.stats import entropy``
            return _entropy
        return getattr(_real_stats(), name)


def _real_stats() -> types.ModuleType:
    if isinstance(sys.modules.get("scipy.stats"), _LazyStats):
        del sys.modules["scipy.stats"]
    return importlib.import_module("scipy.stats")


def _entropy(*args, **kwargs):
    return _real_stats().entropy(*args, **kwargs)


def _lazy_scipy_stats() -> None:
    scipy = importlib.util.find_spec("scipy")  # found, not executed
    if scipy is None or "scipy.stats" in sys.modules:
        return
    where = scipy.submodule_search_locations
    spec = importlib.machinery.PathFinder.find_spec("scipy.stats", where)
    if spec is None:
        return
    stand_in = _LazyStats("scipy.stats")
    # a package: ``from scipy.stats import entropy`` then looks the name up, not a file
    stand_in.__path__ = list(spec.submodule_search_locations)
    stand_in.__file__ = spec.origin  # looked up by ipykernel for every module
    sys.modules["scipy.stats"] = stand_in


_lazy_otter()
_lazy_scipy_stats()
