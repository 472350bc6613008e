"""The teaching notebooks: committed clean, free of model code, and run headless.

Each notebook is executed once per test run, with nbclient in a kernel started from this
test's own interpreter (``sys.executable``, i.e. ``.venv/bin/python`` under ``python -m
pytest``), so that the kernel imports the same ``workbench`` as the tests, whatever
kernelspecs the machine has; the executed notebook is shared with every test that
inspects it (``executed_notebooks.py``: ``test_site.py`` builds the course site from
the same runs). One test also runs the README's ``jupyter nbconvert --to html
--execute`` command as a user does, through the ``python3`` kernelspec (which starts
this same interpreter), with the nbconvert config ``tasks.py`` writes into ``.venv``;
the notebook that command executes is the run the other tests inspect for it.

Run times are printed (``pytest -s``); speed goals live in ``benchmarks/``, not here.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import nbformat
import pytest

nbclient = pytest.importorskip("nbclient")
from executed_notebooks import executed, readme_html_page  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOK_DIR = ROOT / "notebooks"
#: The paper's five notebooks; more may follow them (``NN_name.ipynb``), and every one
#: in the folder is tested.
PAPER_NOTEBOOKS = [
    "01_dmoc.ipynb",
    "02_galerkin.ipynb",
    "03_mmpc.ipynb",
    "04_switching_policy.ipynb",
    "05_paper_study.ipynb",
]
NOTEBOOKS = sorted(NOTEBOOK_DIR.glob("*.ipynb"))
WIDGET_VIEW = "application/vnd.jupyter.widget-view+json"


def _ids(paths):
    return [p.stem for p in paths]


def _code_cells(nb):
    return [c for c in nb.cells if c.cell_type == "code"]


def test_the_notebooks_exist():
    present = [p.name for p in NOTEBOOKS]
    assert present[: len(PAPER_NOTEBOOKS)] == PAPER_NOTEBOOKS
    for name in present:
        assert re.fullmatch(r"\d\d_[a-z0-9_]+\.ipynb", name), f"{name}: name it NN_topic.ipynb"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=_ids(NOTEBOOKS))
def test_committed_without_outputs(path):
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    for k, cell in enumerate(_code_cells(nb)):
        assert cell.outputs == [], f"{path.name}: code cell {k} has outputs"
        assert cell.execution_count is None, f"{path.name}: code cell {k} has an execution count"
    assert "widgets" not in nb.metadata, f"{path.name}: saved widget state in the metadata"
    assert nb.metadata.kernelspec.name == "python3"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=_ids(NOTEBOOKS))
def test_notebook_holds_no_model_code(path):
    """Models come from ``workbench``: no function or class definitions in a notebook."""
    nb = nbformat.read(path, as_version=4)
    imports_workbench = False
    for cell in _code_cells(nb):
        source = "\n".join(
            line for line in cell.source.splitlines() if not line.lstrip().startswith("%")
        )
        for node in ast.walk(ast.parse(source)):
            assert not isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef), (
                f"{path.name} defines {node.name!r}: model code belongs in workbench"
            )
            if isinstance(node, ast.Import | ast.ImportFrom):
                names = [node.module or ""] if isinstance(node, ast.ImportFrom) else []
                names += [a.name for a in node.names]
                imports_workbench |= any(n.split(".")[0] == "workbench" for n in names)
    assert imports_workbench


@pytest.mark.parametrize("path", NOTEBOOKS, ids=_ids(NOTEBOOKS))
def test_notebook_runs_headless(path, tmp_path_factory):
    nb, elapsed = executed(path, tmp_path_factory)
    print(f"\n{path.name}: executed in {elapsed:.1f} s")

    cells = _code_cells(nb)
    figures = 0
    for k, cell in enumerate(cells):
        for out in cell.outputs:
            assert out.output_type != "error", f"{path.name} cell {k}: {out.get('evalue')}"
            data = out.get("data", {})
            figures += "image/png" in data
            if WIDGET_VIEW in data:
                # every interactive cell also carries its default figure, statically
                assert "image/png" in data, f"{path.name} cell {k}: panel without a figure"
    assert figures >= 2, f"{path.name}: expected figures in the executed notebook"
    assert any(WIDGET_VIEW in o.get("data", {}) for c in cells for o in c.outputs), (
        f"{path.name}: no Explore panel"
    )


def test_readme_html_export_needs_no_network(tmp_path_factory):
    """The README's export, read as text: no CDN, no widget state, the panel as an image.

    ``test_browser.py`` opens the same page in Chromium with the network cut off.
    """
    page = readme_html_page(tmp_path_factory)
    html = page.read_text(encoding="utf-8")
    assert re.findall(r"<script[^>]*\bsrc=", html) == [], "the page loads a script"
    assert "widget-state+json" not in html and "widget-view+json" not in html
    assert "window.MathJax" in html and "MathJax" in html[html.index("window.MathJax") + 10 :]
    cells = re.split(r'<div[^>]*class="jp-Cell jp-CodeCell', html)[1:]
    panel_cells = [c for c in cells if "_panel(" in re.sub(r"<[^>]+>", "", c)]
    assert panel_cells, "the exported notebook should hold an Explore panel"
    for cell in panel_cells:
        area = cell.split('class="jp-OutputArea jp-Cell-outputArea"', 1)[-1]
        assert re.search(r'<img[^>]*src="data:image/png;base64,iVBORw0KGgo', area), (
            "the Explore panel exports no image"
        )
