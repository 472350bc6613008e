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

import re
from pathlib import Path
from urllib.parse import unquote

import nbformat
import pytest

pytest.importorskip("nbclient")
pytest.importorskip("nbconvert")

import offline_browser  # noqa: E402
from executed_notebooks import executed  # noqa: E402

from workbench.site.build import build_site  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))
DOCUMENTS = [p for p in [ROOT / "docs" / "readings.md"] if p.is_file()]

offline_browser.check_requirements()


def broken_links(site: Path) -> list[str]:
    """Relative links of the site's pages whose file, or anchor in it, is not there."""
    broken = []
    for page in sorted(site.glob("*.html")):
        for href in re.findall(r'href="([^"]*)"', page.read_text(encoding="utf-8")):
            if re.match(r"[a-z][a-z0-9+.-]*:", href) or href.startswith("data:"):
                continue  # absolute (an offline reader cannot follow it anyway)
            target, _, fragment = href.partition("#")
            file = page if not target else site / unquote(target)
            if not file.is_file():
                broken.append(f"{page.name}: {href}")
            elif fragment and f'id="{fragment}"' not in file.read_text(encoding="utf-8"):
                broken.append(f"{page.name}: {href} (no such anchor)")
    return broken


def test_build_site_refuses_bad_input(tmp_path):
    with pytest.raises(ValueError, match="notebooks: need at least one"):
        build_site(tmp_path / "site", [])
    with pytest.raises(ValueError, match="notebooks: no such file"):
        build_site(tmp_path / "site", [tmp_path / "nope.ipynb"])
    nb = tmp_path / "index.ipynb"
    nbformat.write(nbformat.v4.new_notebook(), nb)
    with pytest.raises(ValueError, match="page names must be unique, not index"):
        build_site(tmp_path / "site", [nb])
    assert not (tmp_path / "site").exists()  # nothing written


def test_links_to_notebooks_and_documents_point_at_their_pages(tmp_path):
    """A notebook's links to the docs and to another notebook work inside the site."""
    (tmp_path / "docs").mkdir()
    guide = tmp_path / "docs" / "guide.md"
    guide.write_text("# The guide\n\n## 2. The MPC cost\n\nBack to [one](../nb/01_one.ipynb).\n")
    (tmp_path / "nb").mkdir()
    one, two = tmp_path / "nb" / "01_one.ipynb", tmp_path / "nb" / "02_two.ipynb"
    md = nbformat.v4.new_markdown_cell
    runs = {
        one: nbformat.v4.new_notebook(
            cells=[
                md("# One\n\n[The cost](../docs/guide.md#2-the-mpc-cost), [two](02_two.ipynb).")
            ]
        ),
        two: nbformat.v4.new_notebook(cells=[md("# Two\n\n[The web](https://example.org/x.md)")]),
    }
    for path, nb in runs.items():
        nbformat.write(nb, path)
    site = tmp_path / "site"
    build_site(site, [one, two], documents=[guide], executed=runs, log=lambda _: None)

    page = (site / "01_one.html").read_text(encoding="utf-8")
    assert 'href="guide.html#2-the-mpc-cost"' in page and 'href="02_two.html"' in page
    assert 'href="https://example.org/x.md"' in (site / "02_two.html").read_text()
    assert 'href="01_one.html"' in (site / "guide.html").read_text()
    assert broken_links(site) == []
    index = (site / "index.html").read_text()
    assert all(f'href="{n}"' in index for n in ("01_one.html", "02_two.html", "guide.html"))


@pytest.mark.skipif(offline_browser.missing() is not None, reason=str(offline_browser.missing()))
def test_site_works_offline(tmp_path, tmp_path_factory):
    # Last notebook first: another worker running test_notebooks.py meanwhile goes from
    # the first, so the two share the runs instead of waiting for each other.
    runs = {path: executed(path, tmp_path_factory)[0] for path in reversed(NOTEBOOKS)}
    site = tmp_path / "site"
    site.mkdir()
    (site / "stale.html").write_text("from an older build")
    index = build_site(
        site,
        NOTEBOOKS,
        documents=DOCUMENTS,
        executed=runs,
        thumbnails=ROOT / "docs" / "thumbnails",
    )
    assert index == site / "index.html"
    assert not (site / "stale.html").exists(), "the new site must replace the old one whole"
    assert [p.name for p in tmp_path.iterdir()] == ["site"], "temporary folders left behind"

    assert broken_links(site) == []

    pages = [site / f"{path.stem}.html" for path in NOTEBOOKS]
    extra = [site / f"{path.stem}.html" for path in DOCUMENTS]
    home, *reports = offline_browser.inspect_pages([index, *pages, *extra])
    reports, documents = reports[: len(pages)], reports[len(pages) :]

    assert home["requests"] == [], f"the index asked the network for {home['requests']}"
    links = [h for h in home["links"] if h.endswith(".html")]
    assert links == [p.name for p in [*pages, *extra]]
    assert home["images"] == 0 and home["blank"] == []
    for path, report in zip(DOCUMENTS, documents, strict=True):
        assert report["requests"] == [] and report["math_errors"] == 0, path.name
        assert report["raw_tex"] == [], f"{path.name}: TeX left untypeset: {report['raw_tex']}"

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
