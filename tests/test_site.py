"""The course site (``python3 tasks.py site``) works from ``file://`` with no network.

The site is built by :func:`workbench.site.build_site` from the notebooks executed once
for the whole test run (``executed_notebooks.py``), then opened in headless Chromium
with every request but ``file:`` aborted (``offline_browser.py``). The index must link
every notebook in ``notebooks/`` and the API reference; each page must show every figure
its executed notebook holds (the slider panels' images included), typeset every equation
of its markdown with the bundled MathJax, show no blank output, and ask nothing of the
network. The API reference (``docs/api/build.py``, Sphinx) is built once, inside that
site, with no Sphinx warning allowed: every page of it must load offline with every
equation typeset, and every notebook's links to it must land on an entry.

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

from workbench.site.build import GUIDES, build_site, load_reference_builder  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))
DOCUMENTS = [p for p in map(ROOT.joinpath, GUIDES) if p.is_file()]
API = ROOT / "docs" / "api"

offline_browser.check_requirements()


def broken_links(site: Path) -> list[str]:
    """Relative links of the site's pages whose file, or anchor in it, is not there."""
    broken = []
    for page in sorted(site.rglob("*.html")):
        for href in re.findall(r'href="([^"]*)"', page.read_text(encoding="utf-8")):
            if re.match(r"[a-z][a-z0-9+.-]*:", href) or href.startswith("data:"):
                continue  # absolute (an offline reader cannot follow it anyway)
            target, _, fragment = href.partition("#")
            target = target.partition("?")[0]  # Sphinx's cache-busting ?v=...
            file = page if not target else page.parent / unquote(target)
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
    assert "api/index.html" not in index, "no reference was built"


def test_links_to_a_name_land_on_its_entry_in_the_reference(tmp_path):
    """``../docs/api/README.md#workbench.X`` goes to X's entry; an unknown name fails."""
    (tmp_path / "docs" / "api").mkdir(parents=True)
    names = tmp_path / "docs" / "api" / "README.md"
    names.write_text("# API reference\n")
    nb_path = tmp_path / "nb" / "01_one.ipynb"
    nb_path.parent.mkdir()
    md = "# One\n\n[`wb.f`](../docs/api/README.md#workbench.f), [API](../docs/api/README.md)."
    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_markdown_cell(md)])
    nbformat.write(nb, nb_path)
    calls = []

    def reference(folder: Path, mathjax_src: str) -> dict[str, str]:
        calls.append((folder.name, mathjax_src))
        folder.mkdir()
        (folder / "index.html").write_text('<p>API</p><dl><dt id="workbench.f">f</dt></dl>')
        return {"workbench.f": "index.html#workbench.f"}

    site = tmp_path / "site"
    runs = {nb_path: nb}
    build_site(
        site, [nb_path], executed=runs, reference=reference, reference_names=names, log=print
    )
    assert calls == [("api", "../_static/mathjax/tex-svg-full.js")]
    page = (site / "01_one.html").read_text(encoding="utf-8")
    assert 'href="api/index.html#workbench.f"' in page
    assert 'href="api/index.html"' in page, "a link without a name goes to the index"
    assert 'href="api/index.html"' in (site / "index.html").read_text()
    assert (site / "_static" / "mathjax" / "tex-svg-full.js").is_file()

    nb.cells[0].source = "# One\n\n[`wb.g`](../docs/api/README.md#workbench.g)"
    with pytest.raises(ValueError, match="'workbench.g'.*no such entry"):
        build_site(
            tmp_path / "other",
            [nb_path],
            executed=runs,
            reference=lambda folder, _: reference(folder, _),
            reference_names=names,
            log=print,
        )
    assert not (tmp_path / "other").exists()
    with pytest.raises(ValueError, match="reference_names: links to the reference need"):
        build_site(tmp_path / "other", [nb_path], executed=runs, reference_names=names)


@pytest.mark.skipif(offline_browser.missing() is not None, reason=str(offline_browser.missing()))
def test_site_works_offline(tmp_path, tmp_path_factory):
    # Last notebook first: another worker running test_notebooks.py meanwhile goes from
    # the first, so the two share the runs instead of waiting for each other.
    runs = {path: executed(path, tmp_path_factory)[0] for path in reversed(NOTEBOOKS)}
    site = tmp_path / "site"
    site.mkdir()
    (site / "stale.html").write_text("from an older build")
    builder = load_reference_builder(API / "build.py")
    anchors = {}

    def reference(folder: Path, mathjax_src: str) -> dict[str, str]:
        anchors.update(builder.build_reference(folder, mathjax_src, strict=True).anchors)
        return anchors

    index = build_site(
        site,
        NOTEBOOKS,
        documents=DOCUMENTS,
        executed=runs,
        thumbnails=ROOT / "docs" / "thumbnails",
        reference=reference,
        reference_names=API / "README.md",
    )
    assert index == site / "index.html"
    assert not (site / "stale.html").exists(), "the new site must replace the old one whole"
    assert [p.name for p in tmp_path.iterdir()] == ["site"], "temporary folders left behind"

    assert broken_links(site) == []

    pages = [site / f"{path.stem}.html" for path in NOTEBOOKS]
    extra = [site / f"{path.stem}.html" for path in DOCUMENTS]
    # The reference's pages that hold equations each load the site's MathJax (checked
    # in the files); the index and the three with the most equations are opened in the
    # browser (each page costs seconds there).
    api_pages = sorted((site / "api").glob("*.html"))
    maths = {p: p.read_text(encoding="utf-8").count('class="math') for p in api_pages}
    mathjax = site / "_static" / "mathjax" / "tex-svg-full.js"
    for page in (p for p in api_pages if maths[p]):
        src = re.findall(r'<script[^>]+src="([^"]*tex-svg-full\.js)"', page.read_text())
        assert [(page.parent / s).resolve() for s in src] == [mathjax.resolve()], page.name
    api = [site / "api" / "index.html", *sorted(api_pages, key=maths.get)[-3:]]
    home, *reports = offline_browser.inspect_pages([index, *pages, *extra, *api])
    reports, documents, api_reports = (
        reports[: len(pages)],
        reports[len(pages) : len(pages) + len(extra)],
        reports[len(pages) + len(extra) :],
    )

    assert home["requests"] == [], f"the index asked the network for {home['requests']}"
    links = [h for h in home["links"] if h.endswith(".html")]
    assert links == [*(p.name for p in [*pages, *extra]), "api/index.html"]

    # The reference: every public name has an entry; the pages opened ask nothing of
    # the network, and every equation on them is typeset by the site's own MathJax.
    import workbench

    assert {f"workbench.{n}" for n in workbench.__all__} <= set(anchors)
    assert not list((site / "api").rglob("tex-svg-full.js")), "the site's MathJax is shared"
    typeset = 0
    for page, report in zip(api, api_reports, strict=True):
        assert report["requests"] == [], f"api/{page.name} asked for {report['requests']}"
        assert report["math_errors"] == 0, f"api/{page.name}: MathJax reports TeX errors"
        assert report["sphinx_typeset"] == report["sphinx_math"], (page.name, report)
        typeset += report["sphinx_typeset"]
    assert typeset == sum(maths[p] for p in api[1:]) >= 100, typeset
    for path, report in zip(NOTEBOOKS, reports, strict=True):
        into = [h for h in report["links"] if h.startswith("api/") and "#workbench." in h]
        assert into, f"{path.name} links to no entry of the API reference"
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
