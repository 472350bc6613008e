"""What notebooks 03 and 04 show (issue 23), read from their executed outputs.

The notebooks are executed once per test run and shared (``executed_notebooks.py``), so
these checks add no execution of their own.
"""

from __future__ import annotations

from pathlib import Path

import pytest

pytest.importorskip("nbclient")
from executed_notebooks import executed  # noqa: E402

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"


def _outputs(nb):
    return [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]


def test_notebook_04_renders_its_verdict_as_markdown(tmp_path_factory):
    """The verdict is Markdown (bold headings): shown as ``text/markdown``, which
    nbconvert's HTML export and Voilà render, never printed with its ``**`` showing."""
    nb, _ = executed(NOTEBOOKS / "04_switching_policy.ipynb", tmp_path_factory)
    outputs = _outputs(nb)
    markdown = [
        o["data"]["text/markdown"] for o in outputs if "text/markdown" in o.get("data", {})
    ]
    assert any("**The start position.**" in m for m in markdown), markdown
    printed = [o.get("text", "") for o in outputs if o.output_type == "stream"]
    assert not any("**" in text for text in printed)
