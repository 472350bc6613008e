"""The course site and the offline HTML export of the notebooks.

* :mod:`~workbench.site.html` — the nbconvert exporter whose pages work offline (MathJax
  bundled, slider panels as images), with its template in ``nbconvert/``;
* :mod:`~workbench.site.build` — :func:`build_site`: every notebook run and exported, the
  guides and the API reference (``docs/api/``), and an index (``python -m workbench.site``).

It imports nothing from the rest of the workbench but its version.
"""

from workbench.site.build import GUIDES, build_site, execute_notebook, load_reference_builder, main

__all__ = ["GUIDES", "build_site", "execute_notebook", "load_reference_builder", "main"]
