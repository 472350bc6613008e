"""The course site (``python3 tasks.py site``) works from ``file://`` with no network.

The site is built by :func:`workbench.site.build_site` from the notebooks executed once
for the whole test run (``executed_notebooks.py``), then opened in headless Chromium
with every request but ``file:`` aborted (``offline_browser.py``). The index must link
every notebook in ``notebooks/``; each page must show every figure its executed notebook
holds (the slider panels' images included), typeset every equation of its markdown with
the bundled MathJax, show no blank output, and ask nothing of the network.

Skipped, with the reason, when Chromium or Playwright is missing (an error under
``WORKBENCH_REQUIRE_BROWSER=1``, as in CI).
"""

from __future__ import annotations

from pathlib import Path

import pytest

pytest.importorskip("nbclient")
pytest.importorskip("nbconvert")

import offline_browser  # noqa: E402
from executed_notebooks import executed  # noqa: E402

from workbench.site import build_site  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))

offline_browser.check_requirements()


def test_build_site_refuses_bad_input(tmp_path):
    with pytest.raises(ValueError, match="notebooks: need at least one"):
        build_site(tmp_path / "site", [])
    with pytest.raises(ValueError, match="notebooks: no such file"):
        build_site(tmp_path / "site", [tmp_path / "nope.ipynb"])
    assert not (tmp_path / "site").exists()  # nothing written


@pytest.mark.skipif(offline_browser.missing() is not None, reason=str(offline_browser.missing()))
def test_site_works_offline(tmp_path, tmp_path_factory):
    # Last notebook first: another worker running test_notebooks.py meanwhile goes from
    # the first, so the two share the runs instead of waiting for each other.
    runs = {path: executed(path, tmp_path_factory)[0] for path in reversed(NOTEBOOKS)}
    site = tmp_path / "site"
    site.mkdir()
    (site / "stale.html").write_text("from an older build")
    index = build_site(site, NOTEBOOKS, executed=runs, thumbnails=ROOT / "docs" / "thumbnails")
    assert index == site / "index.html"
    assert not (site / "stale.html").exists(), "the new site must replace the old one whole"
    assert [p.name for p in tmp_path.iterdir()] == ["site"], "temporary folders left behind"

    pages = [site / f"{path.stem}.html" for path in NOTEBOOKS]
    home, *reports = offline_browser.inspect_pages([index, *pages])

    assert home["requests"] == [], f"the index asked the network for {home['requests']}"
    assert [h for h in home["links"] if h.endswith(".html")] == [p.name for p in pages]
    assert home["images"] == 0 and home["blank"] == []

    panels = 0
    for path, report in zip(NOTEBOOKS, reports, strict=True):
        want = offline_browser.expected(runs[path])
        name = path.name
        assert report["requests"] == [], f"{name} asked the network for {report['requests']}"
        assert report["blank"] == [], f"{name}: blank outputs {report['blank']}"
        assert want["images"] >= 2, f"{name}: the executed notebook holds too few figures"
        assert report["images"] == report["loaded"] == want["images"], (name, report, want)
        assert report["math_errors"] == 0, f"{name}: MathJax reports TeX errors"
        assert report["raw_tex"] == [], f"{name}: TeX left untypeset: {report['raw_tex']}"
        assert report["math"] == want["math"] > 0, (name, report["math"], want["math"])
        panels += want["panels"]
    assert panels >= len(NOTEBOOKS), "every notebook has an Explore panel, shown as an image"
