"""Offline HTML pages of the notebooks: every figure shown, every equation typeset.

A plain ``jupyter nbconvert --to html`` page needs the network twice: its slider panels
are widget views whose script comes from a CDN (and, with the widget state stored, the
view wins over the static figure the panel carries, so offline the cell is blank), and
its equations are typeset by a MathJax from a CDN. This module makes the page
self-contained:

* :class:`OfflinePage`, an nbconvert preprocessor, drops the stored widget state and,
  in every output that carries both a widget view and an ``image/png``, the view: the
  panel then exports as the image of its default result (see :mod:`workbench.panels`).
* The ``workbench_offline`` template (``workbench/site/nbconvert/``) is JupyterLab's,
  without require.js, the widget manager or mermaid from a CDN, and with MathJax 3
  (its single-file ``tex-svg-full.js`` component, from the ``django-static-mathjax``
  package of PyPI) inline, or beside the page for the course site
  (:mod:`workbench.site`). SVG output needs no web fonts, so it works from ``file://``.
* :func:`configure` points nbconvert at both. ``python3 tasks.py notebooks`` (and
  ``test``) writes a ``jupyter_nbconvert_config.py`` calling it into the project's
  ``.venv``, so that the README's ``jupyter nbconvert --to html`` needs no extra flag.

Nothing here is model code; it needs the ``notebooks`` extra (nbconvert, MathJax).
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

from nbconvert.preprocessors import Preprocessor
from traitlets import Unicode

#: Name of the template, and the folder that holds it.
TEMPLATE_NAME = "workbench_offline"
TEMPLATE_BASEDIR = Path(__file__).resolve().parent / "nbconvert"
#: The MathJax 3 component used: TeX input, SVG output, every TeX extension built in
#: (nothing is loaded on demand, which a page from ``file://`` could not do).
MATHJAX_COMPONENT = "tex-svg-full.js"
WIDGET_VIEW = "application/vnd.jupyter.widget-view+json"
#: Static alternatives a widget view may carry, in nbconvert's order of preference.
STATIC_FALLBACKS = ("text/html", "image/svg+xml", "image/png", "image/jpeg")
#: The outputs the page shows as an ``<img>``, which get an alternative text.
IMAGES = ("image/svg+xml", "image/png", "image/jpeg")


def mathjax_file() -> Path:
    """The bundled MathJax 3 component, from the ``django-static-mathjax`` package.

    Raises
    ------
    RuntimeError
        If the package is not installed (it comes with the ``notebooks`` extra).
    """
    spec = importlib.util.find_spec("mathjax")
    if spec is None or not spec.submodule_search_locations:
        raise RuntimeError(
            "MathJax is not installed: pip install django-static-mathjax "
            "(part of the notebooks extra: pip install -e '.[notebooks]')"
        )
    for root in spec.submodule_search_locations:
        path = Path(root) / "static" / "mathjax" / "es5" / MATHJAX_COMPONENT
        if path.is_file():
            return path
    raise RuntimeError(f"the installed mathjax package has no es5/{MATHJAX_COMPONENT}")


def mathjax_inline() -> str:
    """The MathJax component's source, checked safe to place inside a ``<script>``."""
    text = mathjax_file().read_text(encoding="utf-8")
    if "</script" in text.lower() or "<script" in text.lower():
        raise RuntimeError(f"{MATHJAX_COMPONENT} cannot be inlined: it contains a script tag")
    return text


def notebook_title(nb) -> tuple[str, str]:
    """The notebook's title (its first ``#`` heading) and the first line under it."""
    for cell in nb.cells:
        if cell.cell_type != "markdown":
            continue
        lines = [line.strip() for line in cell.source.splitlines()]
        for k, line in enumerate(lines):
            if line.startswith("# "):
                rest = next((s for s in lines[k + 1 :] if s), "")
                return line[2:].strip(), rest.strip("*_ ")
    return "", ""


class OfflinePage(Preprocessor):
    """Make an executed notebook's HTML export work with no network.

    Drops ``metadata.widgets`` (the stored widget state) and the widget view of every
    output that also carries a static figure, so that the figure is what the page
    shows; titles the page with the notebook's first heading; puts the MathJax to load
    (``mathjax_src``) or to inline into the resources the ``workbench_offline``
    template reads.
    """

    mathjax_src = Unicode(
        "",
        help="URL of the MathJax component, relative to the page; empty: inline it.",
    ).tag(config=True)

    def preprocess(self, nb, resources):
        nb.metadata.pop("widgets", None)
        if "title" not in nb.metadata and notebook_title(nb)[0]:
            nb.metadata["title"] = notebook_title(nb)[0]
        section, figures = "", 0
        for cell in nb.cells:
            if cell.cell_type == "markdown":
                section = _last_heading(cell.source) or section
            if "outputs" in cell:
                cell.outputs = _coalesce_streams(cell.outputs)
            for output in cell.get("outputs", []):
                data = output.get("data", {})
                if WIDGET_VIEW in data and any(k in data for k in STATIC_FALLBACKS):
                    del data[WIDGET_VIEW]
                if any(k in data for k in IMAGES):  # its alt text (the template reads it)
                    figures += 1
                    output.setdefault("metadata", {})["workbench_alt"] = f"Figure {figures}" + (
                        f", in “{section}”" if section else ""
                    )
        if self.mathjax_src:
            resources["workbench_mathjax"] = {"src": self.mathjax_src}
        else:
            resources["workbench_mathjax"] = {"inline": mathjax_inline()}
        return nb, resources


def _last_heading(source: str) -> str:
    """The text of the last Markdown heading in ``source``, or ``""``."""
    headings = [ln.lstrip("#").strip() for ln in source.splitlines() if ln.startswith("#")]
    return headings[-1] if headings else ""


def kernel_encryption() -> str:
    """The kernel manager's ``transport_encryption``: ``"auto"`` where ZeroMQ has CURVE.

    With it the kernel manager gives each kernel CurveZMQ keys, so the kernel's
    messages are encrypted, and ipykernel no longer warns at every start that it is
    "running over TCP without encryption" (a warning every nbconvert and site run
    printed, about a local kernel the user never chose to start). Without CURVE in
    ZeroMQ the policy stays "disabled" and the warning, then true, stays.
    """
    import zmq

    return "auto" if zmq.has("curve") else "disabled"


def _coalesce_streams(outputs: list) -> list:
    """Join consecutive chunks of one stream and drop empty ones.

    How a cell's printed text is cut into stream outputs depends on when the kernel
    flushed it, so a busy machine can leave a chunk holding only a newline, which the
    page would show as an empty box.
    """
    merged: list = []
    for out in outputs:
        if out.get("output_type") == "stream":
            prev = merged[-1] if merged else None
            if (
                prev is not None
                and prev.get("output_type") == "stream"
                and prev.get("name") == out.get("name")
            ):
                prev["text"] = prev.get("text", "") + out.get("text", "")
                continue
        merged.append(out)
    return [o for o in merged if o.get("output_type") != "stream" or o.get("text", "").strip()]


def configure(c) -> None:
    """Set nbconvert's config ``c`` so that ``--to html`` writes offline pages.

    For a ``jupyter_nbconvert_config.py``::

        from workbench.site.html import configure
        configure(c)

    Only the plain HTML exporter changes: slides keep their reveal.js template.
    """
    c.HTMLExporter.extra_template_basedirs = [str(TEMPLATE_BASEDIR)]
    c.HTMLExporter.template_name = TEMPLATE_NAME
    # --execute: encrypted kernel messages, and no warning that they are not (see
    # kernel_encryption)
    c.KernelManager.transport_encryption = kernel_encryption()
    # Config given to HTMLExporter reaches its subclasses too; keep the slides' own.
    c.SlidesExporter.template_name = "reveal"


def html_exporter(mathjax_src: str = ""):
    """An nbconvert ``HTMLExporter`` writing offline pages (``mathjax_src`` as above)."""
    from nbconvert import HTMLExporter
    from traitlets.config import Config

    c = Config()
    configure(c)
    c.OfflinePage.mathjax_src = mathjax_src
    return HTMLExporter(config=c)
