"""Start-up of every Python process of a grading child (the child and its Jupyter kernel).

Each submission costs a few fresh interpreters (the grading child, its kernel, the
re-check child), and most of their CPU time went into imports that no grading step
uses. Seven are cut here, for these processes only; nothing is patched, and every name
but the two hidden packages still imports and works when it is used:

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
``otter.export``
    ``otter.Notebook`` (imported by the grading kernel's first cell) imports it for
    ``export_notebook``, the PDF export behind ``grader.export()``, which grading never
    calls; it imports all of nbconvert (about 0.6 s). A stand-in like that of
    ``scipy.stats``.
``nbconvert`` and ``nbconvert.exporters``
    The grading child runs the notebook with ``nbconvert.preprocessors``; importing
    that runs ``nbconvert/__init__.py``, which imports every exporter and filter (a
    markdown parser among them): about 0.6 s. Both packages are stand-ins, so only the
    preprocessors are imported; ``PythonExporter``, which otter's grading imports by
    name for a mode ``grade.py`` does not use, is forwarded like ``entropy``.
``debugpy``
    ipykernel imports it (about 0.4 s) to offer a debugger to JupyterLab; nobody debugs
    a grading kernel, so it is hidden and ipykernel starts without one.
"""

import importlib
import importlib.machinery
import importlib.util
import sys
import types

sys.modules.setdefault("rfc3987_syntax", None)
sys.modules.setdefault("debugpy", None)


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


# -- scipy.stats, otter.export, nbconvert: imported when first used ----------------------


class _LazyModule(types.ModuleType):
    """Stands in for a package until a name of it is used; then the real one is imported.

    ``_calls`` are the functions other modules import by name at import time
    (``from package import f``): they get a forwarding function, which imports the
    real package when it is called.
    """

    _calls: frozenset = frozenset()

    def __getattr__(self, name):
        if name in self._calls and sys.modules.get(self.__name__) is self:
            return _forward(self.__name__, name)
        return getattr(_real(self.__name__), name)  # and once real, the real names


def _real(name: str) -> types.ModuleType:
    if isinstance(sys.modules.get(name), _LazyModule):
        del sys.modules[name]
    return importlib.import_module(name)


def _forward(module: str, name: str):
    def call(*args, **kwargs):
        return getattr(_real(module), name)(*args, **kwargs)

    call.__name__ = call.__qualname__ = name
    return call


def _lazy(full: str, calls: tuple[str, ...] = ()) -> None:
    """Put a stand-in for the package ``full`` into ``sys.modules``; nothing is executed."""
    parent, _, name = full.rpartition(".")
    where = None
    if parent:
        found = importlib.util.find_spec(parent)  # found, not executed
        if found is None or not found.submodule_search_locations:
            return
        where = found.submodule_search_locations
    spec = importlib.machinery.PathFinder.find_spec(full, where)
    if spec is None or not spec.submodule_search_locations or full in sys.modules:
        return
    stand_in = _LazyModule(full)
    stand_in._calls = frozenset(calls)
    # a package: ``from package import f`` then looks the name up, not a file
    stand_in.__path__ = list(spec.submodule_search_locations)
    stand_in.__file__ = spec.origin  # looked up by ipykernel for every module
    stand_in.__spec__ = spec  # where a subpackage's stand-in finds its parent
    sys.modules[full] = stand_in


_lazy_otter()
_lazy("scipy.stats", calls=("entropy",))  # cvxpy's ``from scipy.stats import entropy``
_lazy("otter.export", calls=("export_notebook",))  # otter.check.notebook's import
_lazy("nbconvert")  # the grading child needs nbconvert.preprocessors only
_lazy("nbconvert.exporters", calls=("PythonExporter",))  # otter.execute.preprocessor's
