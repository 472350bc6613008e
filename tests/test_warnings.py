"""The warnings that tell a user nothing are gone where they arose; real ones stay.

* ipykernel's "Kernel is running over TCP without encryption", at every kernel start of
  nbconvert and the course site: the kernel manager now gives the kernel CurveZMQ keys
  (``workbench.site.html.kernel_encryption``), so the messages are encrypted and the
  warning is no longer true;
* nbconvert's "Alternative text is missing on N image(s)": every figure of a page gets
  an alternative text (its number and section) from ``OfflinePage``.
"""

from __future__ import annotations

import logging
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
pytest.importorskip("nbconvert")
pytest.importorskip("nbclient")

TCP = "running over TCP without encryption"
ALT = "Alternative text is missing"


def _notebook(path: Path) -> Path:
    """A notebook with a section, one figure and a warning of its own."""
    nb = nbformat.v4.new_notebook(
        cells=[
            nbformat.v4.new_markdown_cell("# A page\n\n## The state over time"),
            nbformat.v4.new_code_cell(
                "%matplotlib inline\n"
                "import warnings\n"
                "import matplotlib.pyplot as plt\n"
                "from IPython.display import display\n"
                "fig, ax = plt.subplots()\n"
                "ax.plot([0, 1])\n"
                "display(fig)\n"
                "plt.close(fig)\n"
                "warnings.warn('a warning that means something')\n"
            ),
        ]
    )
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3"}
    nbformat.write(nb, path)
    return path


def test_the_sites_kernels_are_encrypted_and_pages_say_nothing(tmp_path, capfd, caplog):
    """The course site's path; the README's ``jupyter nbconvert`` command is checked on
    its run in ``tests/executed_notebooks.py``."""
    from workbench.site.build import execute_notebook
    from workbench.site.html import html_exporter, kernel_encryption

    zmq = pytest.importorskip("zmq")
    assert kernel_encryption() == ("auto" if zmq.has("curve") else "disabled")
    if not zmq.has("curve"):
        pytest.skip("ZeroMQ without CURVE: the kernel is unencrypted, and the warning true")
    nb = execute_notebook(_notebook(tmp_path / "page.ipynb"))
    err = capfd.readouterr().err
    assert TCP not in err, err
    outputs = nb.cells[1].outputs
    assert any("image/png" in o.get("data", {}) for o in outputs)
    assert any("a warning that means something" in o.get("text", "") for o in outputs)

    # its page: every figure has an alternative text, so nbconvert has nothing to say
    with caplog.at_level(logging.WARNING):
        page, _ = html_exporter(mathjax_src="mathjax.js").from_notebook_node(nb)  # not inlined
    assert not [r for r in caplog.records if ALT in r.getMessage()]
    assert '<img alt="Figure 1, in “The state over time”"' in page
    assert "No description has been provided" not in page  # nbconvert's placeholder
    assert "a warning that means something" in page  # the notebook's own warning stays
