"""Open exported notebook pages in a real browser with the network cut off, and count.

Shared by ``test_browser.py`` (the README's ``jupyter nbconvert --to html`` page) and
``test_site.py`` (the course site). Headless Chromium (Debian's ``/usr/bin/chromium``,
never a downloaded build) is driven by Playwright in an *offline* context whose every
request other than ``file:`` and ``data:`` is aborted and recorded. For each page
:func:`inspect_pages` waits for MathJax to finish and reports:

* ``images`` / ``loaded``: images in output areas, and how many of them decoded;
* ``math``: typeset equations (``mjx-container``), ``math_errors``: TeX errors;
* ``raw_tex``: markdown text still holding TeX delimiters after typesetting;
* ``sphinx_math`` / ``sphinx_typeset``: the equations of a Sphinx page (the API
  reference), and how many of them MathJax typeset;
* ``blank``: output areas that show nothing (no text, no loaded image);
* ``requests``: every request that tried to leave the machine.

:func:`expected` counts, in the executed notebook itself, the figures the page must
show and the equations it must typeset, so the tests compare two independent counts.
"""

from __future__ import annotations

import os
import re
import shutil
from pathlib import Path

CHROMIUM = os.environ.get("WORKBENCH_CHROMIUM", "/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    # A second wall: no host name resolves, should a request get past the route.
    "--host-resolver-rules=MAP * ~NOTFOUND",
]
PAGE_TIMEOUT = 120_000  # ms, to load a page and typeset its equations on a busy machine

#: Mimetypes nbconvert prefers to an image (``HTMLExporter``'s display priority): an
#: output carrying one of these shows it instead of its ``image/png``.
#: What nbconvert shows instead of a ``text/latex`` output (its display priority).
_BEFORE_LATEX = ("application/javascript", "text/html", "text/markdown", "image/svg+xml")
_BEFORE_IMAGES = (
    "application/javascript",
    "text/html",
    "text/markdown",
    "image/svg+xml",
    "text/vnd.mermaid",
    "text/latex",
)
WIDGET_VIEW = "application/vnd.jupyter.widget-view+json"

_INSPECT = r"""() => {
  const shows = el => {
    const r = el.getBoundingClientRect();
    return r.width > 0 && r.height > 0;
  };
  const outputs = [...document.querySelectorAll('.jp-OutputArea-output')];
  const blank = [];
  for (const o of outputs) {
    const imgs = [...o.querySelectorAll('img')];
    const ok = imgs.length
      ? imgs.every(i => i.complete && i.naturalWidth > 0 && shows(i))
      : (o.innerText.trim() !== '' || o.querySelector('svg, table, mjx-container') !== null);
    if (!ok) blank.push(o.outerHTML.slice(0, 300));
  }
  const imgs = [...document.querySelectorAll('.jp-OutputArea-output img')];
  const rawTex = [];
  for (const m of document.querySelectorAll('.jp-MarkdownOutput')) {
    const c = m.cloneNode(true);
    c.querySelectorAll('mjx-container, code, pre').forEach(e => e.remove());
    const t = c.textContent;
    if (/\$|\\\(|\\\[|\\begin\{/.test(t)) rawTex.push(t.trim().slice(0, 200));
  }
  return {
    outputs: outputs.length,
    blank,
    images: imgs.length,
    loaded: imgs.filter(i => i.complete && i.naturalWidth > 0 && shows(i)).length,
    math: document.querySelectorAll('mjx-container').length,
    math_errors: document.querySelectorAll('mjx-merror, [data-mjx-error]').length,
    sphinx_math: document.querySelectorAll('span.math, div.math').length,
    sphinx_typeset: [...document.querySelectorAll('span.math, div.math')]
      .filter(e => e.querySelector('mjx-container') !== null).length,
    raw_tex: rawTex,
    title: document.title,
    links: [...document.querySelectorAll('a[href]')].map(a => a.getAttribute('href')),
  };
}"""


def missing() -> str | None:
    """Why the browser checks cannot run here, or None."""
    if not (Path(CHROMIUM).exists() or shutil.which(CHROMIUM)):
        return f"Chromium not found at {CHROMIUM} (apt-get install -y chromium)"
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "playwright is not installed (pip install playwright)"
    return None


def check_requirements() -> None:
    """Under ``WORKBENCH_REQUIRE_BROWSER=1`` (CI) a missing browser is an error."""
    if os.environ.get("WORKBENCH_REQUIRE_BROWSER") == "1" and missing() is not None:
        raise RuntimeError(f"the browser test cannot run: {missing()}")


def inspect_pages(paths: list[Path], *, screenshot_dir: Path | None = None) -> list[dict]:
    """Open each page from ``file://`` offline; the counts above for each, in order."""
    from playwright.sync_api import sync_playwright

    reports = []
    with sync_playwright() as pw:
        browser = pw.chromium.launch(
            executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True, timeout=PAGE_TIMEOUT
        )
        try:
            context = browser.new_context(offline=True, viewport={"width": 1280, "height": 900})
            escaped: list[str] = []

            def route(r):
                if r.request.url.startswith(("file:", "data:")):
                    r.continue_()
                else:
                    escaped.append(r.request.url)
                    r.abort()

            context.route("**/*", route)
            for path in paths:
                page = context.new_page()
                page.goto(Path(path).resolve().as_uri(), timeout=PAGE_TIMEOUT)
                page.wait_for_load_state("load", timeout=PAGE_TIMEOUT)
                # A notebook page always loads MathJax; a Sphinx page where it has math.
                has_math = "() => document.querySelector('.jp-Notebook, .math') !== null"
                if page.evaluate(has_math):
                    page.wait_for_function(
                        "() => window.MathJax && MathJax.startup && MathJax.startup.promise",
                        timeout=PAGE_TIMEOUT,
                    )
                    page.evaluate("() => MathJax.startup.promise")
                report = page.evaluate(_INSPECT)
                report["requests"] = sorted(set(escaped))
                escaped.clear()
                if screenshot_dir is not None:
                    page.screenshot(path=str(screenshot_dir / f"{Path(path).stem}.png"))
                page.close()
                reports.append(report)
        finally:
            browser.close()
    return reports


def _math_count(markdown: str) -> int:
    """TeX expressions in markdown: ``$$…$$``, ``$…$``, ``\\(…\\)``, ``\\[…\\]``, environments."""
    text = re.sub(r"```.*?```", "", markdown, flags=re.S)
    text = re.sub(r"`[^`\n]*`", "", text)
    text = text.replace(r"\$", "")
    n = 0
    for pattern in (
        r"\$\$.+?\$\$",
        r"\\\[.+?\\\]",
        r"\\begin\{([a-z]+\*?)\}.*?\\end\{\1\}",
        r"\$[^$]+?\$",
        r"\\\(.+?\\\)",
    ):
        n += len(re.findall(pattern, text, flags=re.S))
        text = re.sub(pattern, " ", text, flags=re.S)
    return n


def expected(nb) -> dict:
    """What the page of the executed notebook ``nb`` must show.

    ``images``: the images of the outputs as nbconvert shows them (an ``image/png``,
    unless a form it prefers is there; the ``<img>`` tags of a ``text/html``), a panel's
    among them (its widget view gives way to its static form); ``panels``: the widget
    panels that show an image; ``math``: TeX expressions in the markdown cells and in the
    ``text/latex`` outputs (``wb.show`` of a problem) that nbconvert shows as they are.
    """
    images = panels = 0
    for cell in nb.cells:
        for out in cell.get("outputs", []):
            data = out.get("data", {})
            shown = 0
            if "text/html" in data:  # shown before an image/png: count the images in it
                shown = len(re.findall(r"<img\b", "".join(data["text/html"])))
            elif ("image/png" in data or "image/jpeg" in data) and not any(
                k in data for k in _BEFORE_IMAGES
            ):
                shown = 1
            images += shown
            panels += WIDGET_VIEW in data and shown > 0
    math = sum(_math_count(c.source) for c in nb.cells if c.cell_type == "markdown")
    for cell in nb.cells:
        for out in cell.get("outputs", []):
            data = out.get("data", {})
            if "text/latex" in data and not any(k in data for k in _BEFORE_LATEX):
                math += _math_count("".join(data["text/latex"]))
    return {"images": images, "panels": panels, "math": math}
