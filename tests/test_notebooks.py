"""The teaching notebooks: committed clean, free of model code, and run headless.

Each notebook is executed with nbclient in a kernel started from this test's own
interpreter (``sys.executable``, i.e. ``.venv/bin/python`` under ``python -m pytest``), so
that the kernel imports the same ``workbench`` as the tests, whatever kernelspecs the
machine has. One test also runs ``jupyter nbconvert --execute`` the way a user or a
user's CI does, through the ``python3`` kernelspec, and exports HTML.

Run times are printed (``pytest -s``); speed goals live in ``benchmarks/``, not here.
"""

from __future__ import annotations

import ast
import json
import re
import subprocess
import sys
import time
from pathlib import Path

import nbformat
import pytest

nbclient = pytest.importorskip("nbclient")
from jupyter_client.kernelspec import KernelSpec, KernelSpecManager  # noqa: E402
from jupyter_client.manager import KernelManager  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOK_DIR = ROOT / "notebooks"
EXPECTED = [
    "01_dmoc.ipynb",
    "02_galerkin.ipynb",
    "03_mmpc.ipynb",
    "04_switching_policy.ipynb",
    "05_paper_study.ipynb",
    "06_output_feedback.ipynb",
    "07_sweeps.ipynb",
]
NOTEBOOKS = [NOTEBOOK_DIR / name for name in EXPECTED]
#: Per-cell timeout, in seconds. The slowest cell (the paper study, six closed loops of
#: 250 samples) takes about 25 s on an idle 2-core machine.
CELL_TIMEOUT = 300
WIDGET_VIEW = "application/vnd.jupyter.widget-view+json"


def _ids(paths):
    return [p.stem for p in paths]


def _code_cells(nb):
    return [c for c in nb.cells if c.cell_type == "code"]


def test_the_expected_notebooks_exist():
    present = sorted(p.name for p in NOTEBOOK_DIR.glob("*.ipynb"))
    assert present == EXPECTED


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


class _ThisInterpreter(KernelSpecManager):
    """Every kernel name resolves to an ipykernel of the interpreter running the tests."""

    def get_kernel_spec(self, kernel_name):
        return KernelSpec(
            argv=[sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
            display_name=f"Python ({sys.executable})",
            language="python",
            name=kernel_name,
        )


def execute(path: Path):
    """Execute a notebook in its folder with a kernel of ``sys.executable``; return it."""
    nb = nbformat.read(path, as_version=4)
    km = KernelManager(kernel_name="python3", kernel_spec_manager=_ThisInterpreter())
    client = nbclient.NotebookClient(
        nb,
        km=km,
        timeout=CELL_TIMEOUT,
        kernel_name="python3",
        resources={"metadata": {"path": str(path.parent)}},
    )
    try:
        client.execute()
    finally:
        # nbclient leaves a kernel manager it was given running; shut the kernel down.
        if km.has_kernel:
            km.shutdown_kernel(now=True)
    return nb


@pytest.mark.parametrize("path", NOTEBOOKS, ids=_ids(NOTEBOOKS))
def test_notebook_runs_headless(path):
    t0 = time.perf_counter()
    nb = execute(path)
    elapsed = time.perf_counter() - t0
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


def _nbconvert_html(src: Path, out: Path, *options: str) -> str:
    """``jupyter nbconvert --to html --execute`` on ``src``; the HTML it wrote."""
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "nbconvert",
            "--to",
            "html",
            "--execute",
            f"--ExecutePreprocessor.timeout={CELL_TIMEOUT}",
            *options,
            "--output-dir",
            str(out),
            str(src),
        ],
        cwd=NOTEBOOK_DIR,
        capture_output=True,
        text=True,
        timeout=10 * CELL_TIMEOUT,
    )
    assert run.returncode == 0, run.stderr[-3000:]
    html = (out / f"{src.stem}.html").read_text(encoding="utf-8")
    assert "Traceback" not in html
    return html


def _html_code_cells(html: str) -> list[str]:
    """The HTML of each code cell (input and output area), in order."""
    return re.split(r'<div[^>]*class="jp-Cell jp-CodeCell', html)[1:]


def _output_pngs(cell_html: str) -> int:
    """Inline PNG images inside the cell's output area (not the page's CSS)."""
    area = cell_html.split('class="jp-OutputArea jp-Cell-outputArea"', 1)
    return len(re.findall(r'<img[^>]*src="data:image/png;base64,iVBORw0KGgo', area[-1]))


def _widget_pngs(html: str, model_id: str) -> int:
    """PNG images held by the Image models under a widget view in the embedded state."""
    m = re.search(
        r'<script type="application/vnd.jupyter.widget-state\+json">(.*?)</script>', html, re.S
    )
    assert m, "the export embeds no widget state"
    state = json.loads(m.group(1))["state"]
    count, todo = 0, [model_id]
    while todo:
        model = state[todo.pop()]
        if model["model_name"] == "ImageModel":
            count += any(b["data"].startswith("iVBORw0KGgo") for b in model.get("buffers", []))
        children = model["state"].get("children", [])
        todo += [c.removeprefix("IPY_MODEL_") for c in children]
    return count


def test_nbconvert_execute_and_html_export(tmp_path):
    """``jupyter nbconvert --execute`` through the ``python3`` kernelspec, then HTML.

    The default export, as a user runs it, stores the widget state: the Explore cell
    (the last code cell, the DMOC panel) is a widget view, and its figure must be a PNG
    Image model in the embedded state under that view. With
    ``--ExecutePreprocessor.store_widget_state=False`` the export falls back to the
    panel's static ``image/png``: an ``<img>`` in that cell's output area. Both look
    inside cell output areas, since the page's CSS carries a ``data:image/png`` URL too.
    """
    src = NOTEBOOK_DIR / "01_dmoc.ipynb"
    html = _nbconvert_html(src, tmp_path / "widgets")
    cells = _html_code_cells(html)
    assert "dmoc_panel" in cells[-1], "the last code cell should be the Explore panel"
    assert sum(_output_pngs(c) for c in cells[:-1]) >= 2, "the export shows no figures"
    view = re.search(
        r'<script type="application/vnd.jupyter.widget-view\+json">\s*(\{.*?\})\s*</script>',
        cells[-1],
        re.S,
    )
    assert view, "the Explore cell exports no widget view"
    assert _widget_pngs(html, json.loads(view.group(1))["model_id"]) >= 1, (
        "the Explore panel's widget holds no figure"
    )

    html = _nbconvert_html(
        src, tmp_path / "static", "--ExecutePreprocessor.store_widget_state=False"
    )
    cells = _html_code_cells(html)
    assert "dmoc_panel" in cells[-1]
    assert "widget-view+json" not in html
    assert _output_pngs(cells[-1]) == 1, "the Explore cell exports no static figure"
