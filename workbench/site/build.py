"""The course site: every notebook executed and exported as a static page, with an index.

    python3 tasks.py site [--out out/site]

builds, with :func:`build_site`::

    out/site/index.html                     the notebooks, their titles and thumbnails
    out/site/01_dmoc.html, ...              one executed notebook a page
    out/site/readings.html                  docs/readings.md, which the notebooks link to
    out/site/extending.html                 docs/extending.md, the guide to extending it
    out/site/api/index.html, ...            the API reference (docs/api/build.py, Sphinx)
    out/site/_static/mathjax/tex-svg-full.js  MathJax 3, shared by the pages
    out/site/_static/thumbnails/*.png       the README thumbnails, where there are some

The pages are the offline pages of :mod:`workbench.site.html` (figures as images, slider
panels as the image of their default result, equations typeset by the bundled MathJax),
so the site works from ``file://`` with no network: open ``index.html`` in a browser, or
copy the folder to any web server. The notebooks' relative links to each other and to
``docs/readings.md`` are pointed at their pages, and their links to a name's entry,
``../docs/api/README.md#workbench.build_dmoc``, at that entry in the reference. It is
written whole or not at all: built in a temporary folder beside ``out`` and renamed
into place.

The notebooks run in kernels of this very interpreter (whatever kernelspecs the machine
has), one after the other, in the notebooks' folder.
"""

from __future__ import annotations

import html
import re
import shutil
import sys
import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from urllib.parse import unquote

import nbformat

from workbench import __version__
from workbench.site.html import (
    MATHJAX_COMPONENT,
    html_exporter,
    kernel_encryption,
    mathjax_file,
    notebook_title,
)

#: The documents the site includes by default, where they are.
GUIDES = ("docs/readings.md", "docs/extending.md")
#: Seconds a notebook cell may take before the build fails.
CELL_TIMEOUT = 600

INDEX = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1.0">
<title>{title}</title>
<style>
body {{ font-family: system-ui, sans-serif; max-width: 60em; margin: 2em auto;
       padding: 0 1em; color: #222; line-height: 1.45; }}
h1 {{ font-size: 1.7em; margin-bottom: 0.2em; }}
ol.notebooks {{ list-style: none; padding: 0; }}
ol.notebooks li {{ display: flex; gap: 1.2em; align-items: center; padding: 0.8em 0;
                  border-top: 1px solid #ddd; }}
ol.notebooks img {{ width: 180px; flex: none; border: 1px solid #eee; }}
ol.notebooks a {{ font-size: 1.15em; font-weight: 600; text-decoration: none; }}
.subtitle {{ color: #555; margin: 0.2em 0 0; }}
footer {{ color: #777; font-size: 0.9em; margin-top: 2em; }}
</style>
</head>
<body>
<h1>{title}</h1>
<p>{intro}</p>
<ol class="notebooks">
{items}
</ol>
<footer>Built by <code>python3 tasks.py site</code> with workbench {version}
on {date}. Every page works offline.</footer>
</body>
</html>
"""

ITEM = """<li>{thumb}<div><a href="{href}">{title}</a>
<p class="subtitle">{subtitle}</p></div></li>"""

TITLE = "DMOC and modal MPC of a reaction-diffusion process with a moving actuator"
INTRO = (
    "The teaching notebooks of the workbench, executed: the paper section by section, "
    "each with its equations, the CVXPY problem, the solution, an independent check and "
    "the figures of its interactive panels at their default values."
)


def _inline_markdown(text: str) -> str:
    """Escape ``text`` for HTML, keeping `code` spans."""
    return re.sub(r"`([^`]+)`", r"<code>\1</code>", html.escape(text))


def execute_notebook(path: Path, timeout: int = CELL_TIMEOUT):
    """Execute the notebook at ``path`` in its folder with a kernel of ``sys.executable``."""
    import nbclient
    from jupyter_client.kernelspec import KernelSpec, KernelSpecManager
    from jupyter_client.manager import KernelManager

    class ThisInterpreter(KernelSpecManager):
        def get_kernel_spec(self, kernel_name):
            return KernelSpec(
                argv=[sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
                display_name=f"Python ({sys.executable})",
                language="python",
                name=kernel_name,
                metadata={"supported_encryption": ["curve"]},  # ipykernel reads the keys
            )

    nb = nbformat.read(path, as_version=4)
    km = KernelManager(
        kernel_name="python3",
        kernel_spec_manager=ThisInterpreter(),
        # encrypted kernel messages, and no warning at every kernel start that they are not
        transport_encryption=kernel_encryption(),
    )
    client = nbclient.NotebookClient(
        nb,
        km=km,
        timeout=timeout,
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


def github_slug(text: str) -> str:
    """The anchor GitHub gives a heading: ``"8. Constraints"`` → ``"8-constraints"``."""
    return re.sub(r"[^\w\- ]", "", text.strip().lower()).replace(" ", "-")


def _add_github_anchors(body: str) -> str:
    """Give every heading of an exported page the anchor GitHub would give it too.

    nbconvert's heading ids (``8.-Constraints``) differ from GitHub's, and links written
    for the repository (``readings.md#8-constraints``) use GitHub's.
    """
    seen: dict[str, int] = {}

    def anchor(m: re.Match) -> str:
        text = re.sub(r"<a class=\"anchor-link\".*?</a>", "", m.group(3), flags=re.S)
        slug = github_slug(html.unescape(re.sub(r"<[^>]+>", "", text)))
        n = seen.get(slug, 0)
        seen[slug] = n + 1
        slug = slug if n == 0 else f"{slug}-{n}"
        if slug == m.group(2):
            return m.group(0)
        return f'<h{m.group(1)} id="{m.group(2)}"><a id="{slug}"></a>{m.group(3)}</h{m.group(1)}>'

    return re.sub(r'<h([1-6]) id="([^"]*)">(.*?)</h\1>', anchor, body, flags=re.S)


def _relink(
    body: str,
    base: Path,
    pages: Mapping[Path, str],
    entries: Mapping[str, str] | None = None,
    names: Path | None = None,
) -> str:
    """Point relative links to a notebook or document of the site at its page.

    ``base`` is the folder of the page's source; ``pages`` maps each source (resolved)
    to its page's file name. A link to the file ``names`` (resolved) with a fragment
    ``#workbench.X`` goes to the address ``entries["workbench.X"]`` instead, and one
    without a fragment to the reference's index. Other links are left as they are.

    Raises
    ------
    ValueError
        If a link names an entry that ``entries`` does not hold.
    """

    def repl(m: re.Match) -> str:
        target, fragment = m.group(1), m.group(2) or ""
        source = (base / unquote(target)).resolve()
        if names is not None and source == names and not fragment:
            return 'href="api/index.html"'
        if names is not None and source == names:
            name = unquote(fragment[1:])
            if name not in (entries or {}):
                raise ValueError(f"a link to {name!r} from {base}: no such entry in the reference")
            return f'href="{entries[name]}"'
        page = pages.get(source)
        return f'href="{page}{fragment}"' if page else m.group(0)

    return re.sub(r'href="([^"#:?]+)(#[^"]*)?"', repl, body)


def build_site(
    out: Path,
    notebooks: Sequence[Path],
    *,
    documents: Sequence[Path] = (),
    executed: Mapping[Path, object] | None = None,
    thumbnails: Path | None = None,
    reference: Callable[[Path, str], Mapping[str, str]] | None = None,
    reference_names: Path | None = None,
    timeout: int = CELL_TIMEOUT,
    log: Callable[[str], None] = print,
) -> Path:
    """Execute ``notebooks``, export each as an offline page, and write an index.

    Parameters
    ----------
    out : Path
        The site's folder. Replaced whole once the new site is complete.
    notebooks : sequence of Path
        The notebooks, in the index's order.
    documents : sequence of Path, optional
        Markdown files (such as ``docs/readings.md``) made pages of the site too, so
        that the notebooks' links to them work offline.
    executed : mapping of Path to NotebookNode, optional
        Notebooks already executed (by path); these are not run again.
    thumbnails : Path, optional
        A folder of ``<notebook stem>.png`` images shown in the index, where present.
    reference : callable, optional
        Builds the API reference into the site's ``api/`` folder: called as
        ``reference(folder, mathjax_src)``, with MathJax's address relative to that
        folder, it returns the address of each documented name's entry, relative to the
        folder. ``docs/api/build.py`` has one. The index links to ``api/index.html``.
    reference_names : Path, optional
        The file that the notebooks link to, with a name as the fragment, for that
        name's entry in the reference (``docs/api/README.md``); only with ``reference``.
    timeout : int
        Seconds a cell may take.
    log : callable
        Receives one line of progress per notebook.

    Returns
    -------
    Path
        ``out / "index.html"``.

    Raises
    ------
    ValueError
        If ``notebooks`` is empty, names a file that is not there, two sources
        would make pages of the same name, or a link names no entry of the reference.
    RuntimeError
        If MathJax is not installed.

    Notes
    -----
    A relative link from a notebook or document to another one of the site (such as
    ``../docs/readings.md#8-constraints``) is pointed at its page; document headings
    carry GitHub's anchors as well as nbconvert's, so such fragments land.
    """
    notebooks = [Path(p) for p in notebooks]
    documents = [Path(p) for p in documents]
    if not notebooks:
        raise ValueError("notebooks: need at least one notebook for the site")
    for name, paths in (("notebooks", notebooks), ("documents", documents)):
        missing = [str(p) for p in paths if not p.is_file()]
        if missing:
            raise ValueError(f"{name}: no such file: {', '.join(missing)}")
    stems = [p.stem for p in [*notebooks, *documents]]
    if len(set(stems)) < len(stems) or "index" in stems:
        raise ValueError(f"notebooks, documents: page names must be unique, not index: {stems}")
    if reference_names is not None and reference is None:
        raise ValueError("reference_names: links to the reference need reference= to build it")
    mathjax = mathjax_file()  # fails early, before anything runs, if MathJax is missing
    executed = dict(executed or {})
    pages = {p.resolve(): f"{p.stem}.html" for p in [*notebooks, *documents]}
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    exporter = html_exporter(mathjax_src=f"_static/mathjax/{MATHJAX_COMPONENT}")
    order = [*notebooks, *documents]
    entries: dict[str, str] = {}
    names = Path(reference_names).resolve() if reference_names is not None else None

    def export(nb, path: Path, k: int) -> str:
        nav = {"index": "index.html"}
        if k > 0:
            nav["previous"] = f"{order[k - 1].stem}.html"
        if k + 1 < len(order):
            nav["next"] = f"{order[k + 1].stem}.html"
        body, _ = exporter.from_notebook_node(
            nb,
            resources={
                "metadata": {"name": path.stem, "path": str(path.parent)},
                "workbench_nav": nav,
            },
        )
        return _relink(body, path.parent, pages, entries, names)

    with tempfile.TemporaryDirectory(dir=out.parent, prefix=f".{out.name}-") as tmp:
        site = Path(tmp) / "site"
        (site / "_static" / "mathjax").mkdir(parents=True)
        shutil.copy2(mathjax, site / "_static" / "mathjax" / MATHJAX_COMPONENT)
        if reference is not None:
            t0 = time.perf_counter()
            built = reference(site / "api", f"../_static/mathjax/{MATHJAX_COMPONENT}")
            entries.update((name, f"api/{href}") for name, href in built.items())
            log(f"  API reference: {time.perf_counter() - t0:.0f} s")
        items = []
        for k, path in enumerate(notebooks):
            t0 = time.perf_counter()
            nb = executed.get(path) or execute_notebook(path, timeout)
            (site / f"{path.stem}.html").write_text(export(nb, path, k), encoding="utf-8")
            title, subtitle = notebook_title(nb)
            thumb = ""
            if thumbnails is not None and (thumbnails / f"{path.stem}.png").is_file():
                (site / "_static" / "thumbnails").mkdir(exist_ok=True)
                shutil.copy2(thumbnails / f"{path.stem}.png", site / "_static" / "thumbnails")
                thumb = f'<img src="_static/thumbnails/{path.stem}.png" alt="">'
            items.append(
                ITEM.format(
                    thumb=thumb,
                    href=f"{path.stem}.html",
                    title=html.escape(title or path.stem),
                    subtitle=_inline_markdown(subtitle),
                )
            )
            log(f"  {path.name}: {time.perf_counter() - t0:.0f} s")
        for k, path in enumerate(documents, start=len(notebooks)):
            text = path.read_text(encoding="utf-8")
            nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_markdown_cell(text)])
            body = _add_github_anchors(export(nb, path, k))
            (site / f"{path.stem}.html").write_text(body, encoding="utf-8")
            title = notebook_title(nb)[0] or path.name
            items.append(
                ITEM.format(
                    thumb="",
                    href=f"{path.stem}.html",
                    title=html.escape(title),
                    subtitle=f"<code>{html.escape(path.name)}</code>",
                )
            )
            log(f"  {path.name}")
        if reference is not None:
            items.append(
                ITEM.format(
                    thumb="",
                    href="api/index.html",
                    title="API reference",
                    subtitle="Every public name of <code>workbench</code>, from its docstrings",
                )
            )
        index = INDEX.format(
            title=html.escape(TITLE),
            intro=html.escape(INTRO),
            items="\n".join(items),
            version=__version__,
            date=time.strftime("%Y-%m-%d"),
        )
        (site / "index.html").write_text(index, encoding="utf-8")
        # Swap the finished site in: the old one (if any) leaves only once the new is whole.
        old = Path(tmp) / "old"
        if out.exists():
            out.rename(old)
        site.rename(out)
    return out / "index.html"


def load_reference_builder(path: Path):
    """Import the API reference's build script (``docs/api/build.py``) as a module."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("workbench_api_build", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


def main(argv: list[str] | None = None) -> int:
    """``python -m workbench.site [--out DIR] [NOTEBOOK ...]``, run from the repository."""
    import argparse

    parser = argparse.ArgumentParser(
        prog="python -m workbench.site",
        description="Build the course site: every notebook executed, as an offline page.",
    )
    parser.add_argument("notebooks", nargs="*", type=Path, help="default: notebooks/*.ipynb")
    parser.add_argument("--out", type=Path, default=Path("out/site"), help="default: out/site")
    parser.add_argument("--thumbnails", type=Path, default=Path("docs/thumbnails"))
    parser.add_argument(
        "--document",
        type=Path,
        action="append",
        help="a markdown file to include as a page (default: docs/readings.md and "
        "docs/extending.md, where there)",
    )
    parser.add_argument(
        "--api",
        type=Path,
        default=Path("docs/api"),
        help="the API reference's folder, with build.py (default: docs/api, if there)",
    )
    parser.add_argument("--timeout", type=int, default=CELL_TIMEOUT, help="seconds per cell")
    args = parser.parse_args(argv)
    notebooks = args.notebooks or sorted(Path("notebooks").glob("*.ipynb"))
    if not notebooks:
        parser.error("no notebooks given, and none in ./notebooks")
    documents = args.document
    if documents is None:
        documents = [p for p in map(Path, GUIDES) if p.is_file()]
    reference = names = None
    if (args.api / "build.py").is_file():
        builder = load_reference_builder(args.api / "build.py")
        names = args.api / "README.md"

        def reference(folder: Path, mathjax_src: str) -> Mapping[str, str]:
            return builder.build_reference(folder, mathjax_src).anchors

    print(f"Building the site of {len(notebooks)} notebooks into {args.out}/ ...", flush=True)
    t0 = time.perf_counter()
    try:
        index = build_site(
            args.out,
            notebooks,
            documents=documents,
            thumbnails=args.thumbnails,
            reference=reference,
            reference_names=names,
            timeout=args.timeout,
        )
    except (ValueError, RuntimeError) as exc:
        parser.error(str(exc))
    print(f"Done in {time.perf_counter() - t0:.0f} s: open {index.resolve().as_uri()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
