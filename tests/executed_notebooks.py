"""Each notebook executed once per test run, shared by every test that inspects it.

Running the five notebooks takes minutes; several test modules need them executed
(``test_notebooks.py`` checks their outputs, ``test_site.py`` builds the course site
from them). :func:`executed` runs a notebook the first time it is asked for and hands
out copies after that:

* in one process, from memory;
* across pytest-xdist workers, from an ``.ipynb`` written under the run's shared
  temporary folder, behind a per-notebook file lock: the first worker to ask runs it,
  the others wait for it and read the result. Two workers asking for *different*
  notebooks run them in parallel.

:func:`readme_html_page` does the same for the README's HTML export command, run as a
user runs it (``jupyter nbconvert --to html --execute``, through the ``python3``
kernelspec, nbconvert configured as ``tasks.py`` leaves ``.venv``). That command executes
its notebook anyway, so the run is not repeated for :func:`executed`: a second config
folder on ``JUPYTER_CONFIG_PATH`` adds one preprocessor, :data:`SAVE_EXECUTED`, which
runs after nbconvert's own (the execution among them), writes the executed notebook
beside the page and changes nothing. ``executed`` hands out that notebook for the
README's one; the others it executes itself.

An execution that failed is not cached: the next test to ask runs it again and reports
its own error. The notebooks run in a kernel of this interpreter, in their own folder
(:func:`workbench.site.execute_notebook`).
"""

from __future__ import annotations

import copy
import importlib.util
import os
import re
import shlex
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import nbformat
import pytest

try:
    import fcntl
except ImportError:  # not POSIX: no sharing between workers, each runs its own
    fcntl = None

ROOT = Path(__file__).resolve().parents[1]
#: Per-cell timeout of the README command, in seconds.
CELL_TIMEOUT = 300

_MEMORY: dict[Path, tuple[object, float]] = {}
_PAGE: list[Path] = []

#: A ``jupyter_nbconvert_config.py`` that saves the notebook nbconvert executed, as the
#: exporter passes it on after its own preprocessors (``{path!r}``: where to).
SAVE_EXECUTED = """\
# Written by tests/executed_notebooks.py: keep the notebook that the export executed.
import nbformat
from nbconvert.preprocessors import Preprocessor


class SaveExecuted(Preprocessor):
    def preprocess(self, nb, resources):
        nbformat.write(nb, {path!r})
        return nb, resources


c.HTMLExporter.preprocessors.append(SaveExecuted)  # noqa: F821 - nbconvert's config object
"""


def _shared_dir(tmp_path_factory) -> Path | None:
    """The folder all workers of this run share, or None outside pytest-xdist."""
    if fcntl is None or not os.environ.get("PYTEST_XDIST_WORKER"):
        return None
    folder = tmp_path_factory.getbasetemp().parent / "executed-notebooks"
    folder.mkdir(exist_ok=True)
    return folder


def executed(path: Path, tmp_path_factory: pytest.TempPathFactory):
    """The notebook at ``path``, executed (a copy, free to modify); and the run's seconds.

    Returns
    -------
    nb : NotebookNode
    seconds : float
        Wall time of the one execution (shared by everyone who asked).
    """
    from workbench.site.build import execute_notebook

    path = Path(path).resolve()
    if path not in _MEMORY and path == readme_notebook():
        page = readme_html_page(tmp_path_factory)  # it executes this notebook, once
        nb = nbformat.read(_executed_by_export(page), as_version=4)
        _MEMORY[path] = (nb, float(_export_seconds(page).read_text()))
    if path not in _MEMORY:
        with _locked(tmp_path_factory, path.stem) as shared:
            if shared is None:
                t0 = time.perf_counter()
                nb = execute_notebook(path)
                _MEMORY[path] = (nb, time.perf_counter() - t0)
            else:
                result = shared / path.name
                seconds = shared / f"{path.stem}.seconds"
                if not result.exists():
                    t0 = time.perf_counter()
                    nb = execute_notebook(path)
                    seconds.write_text(repr(time.perf_counter() - t0))
                    tmp = result.with_suffix(".tmp")
                    nbformat.write(nb, tmp)
                    tmp.rename(result)  # whole or absent
                nb = nbformat.read(result, as_version=4)
                _MEMORY[path] = (nb, float(seconds.read_text()))
    nb, elapsed = _MEMORY[path]
    return copy.deepcopy(nb), elapsed


@contextmanager
def _locked(tmp_path_factory, name: str):
    """Hold the run-wide lock ``name``; yield the shared folder (None: no sharing)."""
    shared = _shared_dir(tmp_path_factory)
    if shared is None:
        yield None
        return
    with open(shared / f"{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes
        yield shared


def readme_html_command() -> list[str]:
    """The README's HTML export command, as words after ``.venv/bin/jupyter nbconvert``."""
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    lines = [ln for ln in readme.splitlines() if re.search(r"jupyter nbconvert .*--to html", ln)]
    assert len(lines) == 1, f"the README should show one HTML export command: {lines}"
    words = shlex.split(lines[0].split("#")[0])
    assert words[:2] == [".venv/bin/jupyter", "nbconvert"], words
    return words[2:]


def readme_notebook() -> Path:
    """The notebook the README's HTML export command exports."""
    notebook = next(a for a in readme_html_command() if a.endswith(".ipynb"))
    return (ROOT / notebook).resolve()


def _executed_by_export(page: Path) -> Path:
    return page.with_name(f"{page.stem}.executed.ipynb")


def _export_seconds(page: Path) -> Path:
    return page.with_name(f"{page.stem}.seconds")


def nbconvert_config_dir(folder: Path) -> Path:
    """``folder``, holding the ``jupyter_nbconvert_config.py`` that tasks.py writes."""
    spec = importlib.util.spec_from_file_location("workbench_tasks", ROOT / "tasks.py")
    tasks = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tasks)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / tasks.NBCONVERT_CONFIG.name).write_text(tasks.NBCONVERT_CONFIG_TEXT)
    return folder


def readme_html_page(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Run the README's HTML export once per test run; the page it wrote.

    The page goes to a temporary folder instead of the README's ``/tmp``; the nbconvert
    config is the one ``tasks.py`` writes into ``.venv`` (through ``JUPYTER_CONFIG_PATH``,
    so that the test runs the same whichever environment runs it), followed by
    :data:`SAVE_EXECUTED`, which keeps the executed notebook for :func:`executed`.
    """
    with _locked(tmp_path_factory, "readme-html") as shared:
        if _PAGE:
            return _PAGE[0]
        base = shared if shared is not None else tmp_path_factory.mktemp("readme-html")
        args = readme_html_command()
        assert "--execute" in args, "the README's command should execute the notebook"
        notebook = next(a for a in args if a.endswith(".ipynb"))
        out = base / "html"
        page = out / f"{Path(notebook).stem}.html"
        if not page.exists():
            if "--output-dir" in args:
                args[args.index("--output-dir") + 1] = str(out)
            else:
                args += ["--output-dir", str(out)]
            config = nbconvert_config_dir(base / "jupyter-config")
            save = base / "jupyter-config-save-executed"
            save.mkdir(exist_ok=True)
            (save / "jupyter_nbconvert_config.py").write_text(
                SAVE_EXECUTED.format(path=str(_executed_by_export(page)))
            )
            t0 = time.perf_counter()
            run = subprocess.run(
                [
                    sys.executable,
                    "-m",
                    "nbconvert",
                    f"--ExecutePreprocessor.timeout={CELL_TIMEOUT}",
                    *args,
                ],
                cwd=ROOT,
                env=dict(
                    os.environ, JUPYTER_CONFIG_PATH=os.pathsep.join([str(config), str(save)])
                ),
                capture_output=True,
                text=True,
                timeout=10 * CELL_TIMEOUT,
            )
            assert run.returncode == 0, run.stderr[-3000:]
            # the two warnings that told a user nothing (tests/test_warnings.py) stay away
            for noise in ("running over TCP without encryption", "Alternative text is missing"):
                assert noise not in run.stderr, run.stderr[-3000:]
            assert _executed_by_export(page).exists(), "the export saved no executed notebook"
            _export_seconds(page).write_text(repr(time.perf_counter() - t0))
        _PAGE.append(page)
        return page
