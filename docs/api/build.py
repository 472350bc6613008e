"""Build the workbench's API reference with Sphinx, autodoc and numpydoc.

    python docs/api/build.py [--out out/api]     # the reference on its own
    python3 tasks.py site                        # the course site, with it in api/

Which names it documents follows the package, whatever its layout: every name of
``workbench.__all__``, then of each subpackage's ``__all__`` (names already seen are
not repeated). Each is documented under the name users reach it by, the top-level
``workbench.X`` where there is one, so that its anchor does not change when the module
that defines it moves. Names are grouped by the subpackage (or, at the top level, the
module) of their ``__module__``, and each group's page opens with that package's or
module's docstring. The groups come in the order the package docstring names them.

The pages are written into a temporary source folder beside this file's ``conf.py``;
the result is written whole or not at all. MathJax is the ``django-static-mathjax``
copy of :mod:`workbench._html`, beside the pages or (in the course site) the site's own,
so the reference works from ``file://`` with no network.
"""

from __future__ import annotations

import importlib
import inspect
import io
import pkgutil
import re
import shutil
import sys
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

CONF_DIR = Path(__file__).resolve().parent
PACKAGE = "workbench"
#: Where the standalone reference keeps its MathJax, relative to its ``_static``.
MATHJAX_BESIDE = "mathjax/tex-svg-full.js"


@dataclass(frozen=True)
class Entry:
    """One documented name: ``name`` as users reach it, its kind, its group."""

    name: str
    kind: str  # "class", "exception", "function" or "data"
    group: str


@dataclass(frozen=True)
class Reference:
    """A built reference: its index page, every name's page and anchor, the warnings.

    ``anchors`` maps each documented name (``"workbench.build_dmoc"``) and each of its
    members (``"workbench.Arm.scaled"``) to its address relative to the reference's
    folder (``"dmoc.html#workbench.build_dmoc"``).
    """

    index: Path
    anchors: dict[str, str] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()


def _kind(obj) -> str:
    if inspect.isclass(obj):
        return "exception" if issubclass(obj, BaseException) else "class"
    if callable(obj):
        return "function"
    return "data"


def _group(obj, exporter: str) -> str:
    """``workbench.<first part>`` of the object's module (the exporter's for plain data)."""
    module = getattr(obj, "__module__", None) if _kind(obj) != "data" else None
    parts = (module or exporter).split(".")
    if parts[0] != PACKAGE or len(parts) == 1:
        parts = exporter.split(".")
    return ".".join(parts[:2])


def exporters() -> list[str]:
    """``workbench`` and each of its subpackages that declares ``__all__``."""
    package = importlib.import_module(PACKAGE)
    found = [PACKAGE]
    for info in sorted(pkgutil.iter_modules(package.__path__), key=lambda i: i.name):
        if info.ispkg and not info.name.startswith("_"):
            module = importlib.import_module(f"{PACKAGE}.{info.name}")
            if hasattr(module, "__all__"):
                found.append(module.__name__)
    return found


def entries() -> list[Entry]:
    """Every public name to document, each object once, under its top-most name."""
    seen: set[int] = set()
    out = []
    for exporter in exporters():
        module = importlib.import_module(exporter)
        for name in module.__all__:
            obj = getattr(module, name)
            if id(obj) in seen:
                continue
            seen.add(id(obj))
            out.append(Entry(f"{exporter}.{name}", _kind(obj), _group(obj, exporter)))
    return out


def groups(found: list[Entry] | None = None) -> dict[str, list[Entry]]:
    """The entries by group, the groups in the order the package docstring names them."""
    found = entries() if found is None else found
    doc = importlib.import_module(PACKAGE).__doc__ or ""
    named = re.findall(r":mod:`~?(workbench(?:\.\w+)?)`", doc)
    order = {g: k for k, g in enumerate(dict.fromkeys(named))}
    by_group: dict[str, list[Entry]] = {}
    for e in found:
        by_group.setdefault(e.group, []).append(e)
    return dict(sorted(by_group.items(), key=lambda kv: (order.get(kv[0], len(order)), kv[0])))


def _heading(text: str, char: str) -> str:
    return f"{text}\n{char * len(text)}\n"


DIRECTIVE = {
    "class": "autoclass",
    "exception": "autoexception",
    "function": "autofunction",
    "data": "autodata",
}


def write_sources(srcdir: Path, by_group: dict[str, list[Entry]]) -> None:
    """Write ``index.rst`` and one page a group into ``srcdir``."""
    package = importlib.import_module(PACKAGE)
    summary = (package.__doc__ or "").strip().splitlines()[0]
    index = [
        _heading("API reference", "="),
        f"{summary}\n",
        "Every public name of the package, grouped by the part of the paper (the",
        "subpackage or module) that defines it. In a notebook, ``help(wb.build_dmoc)``",
        "or ``wb.build_dmoc?`` shows the same text.\n",
        ".. toctree::\n   :maxdepth: 1\n",
        *(f"   {g.removeprefix(PACKAGE + '.') or 'top'}" for g in by_group),
        "",
    ]
    names = {e.name for g in by_group.values() for e in g}
    for group, members in by_group.items():
        index.append(f":mod:`{group}`\n")
        index.extend(f"* :py:obj:`{e.name}`" for e in members)
        index.append("")
        # A module that shares its name with a function it exports (``workbench.sweep``)
        # is described without an index entry, so the function keeps the anchor.
        clash = "\n   :no-index:" if group in names else ""
        page = [_heading(group, "="), f".. automodule:: {group}\n   :no-members:{clash}\n"]
        for e in members:
            page.append(f".. {DIRECTIVE[e.kind]}:: {e.name}\n")
        page_name = group.removeprefix(PACKAGE + ".") or "top"
        (srcdir / f"{page_name}.rst").write_text("\n".join(page), encoding="utf-8")
    (srcdir / "index.rst").write_text("\n".join(index), encoding="utf-8")


def _mathjax_file() -> Path:
    """The bundled MathJax, found by the site's own code (only for a standalone build)."""
    try:  # where the subpackage layout puts it
        from workbench.site.html import mathjax_file
    except ImportError:  # the flat layout of before; drop this branch once it is merged
        from workbench._html import mathjax_file
    return mathjax_file()


def build_reference(
    out: Path,
    mathjax_src: str | None = None,
    *,
    strict: bool = False,
    log: Callable[[str], None] = print,
) -> Reference:
    """Build the reference into ``out`` (replaced whole once it is complete).

    Parameters
    ----------
    out : Path
        The reference's folder.
    mathjax_src : str, optional
        Where the pages find MathJax, relative to ``out``; by default the bundled
        MathJax is copied into ``out/_static/mathjax/``.
    strict : bool
        Raise if Sphinx warns (about a docstring, a reference, a directive).
    log : callable
        Receives the build's summary and each warning.

    Returns
    -------
    Reference
        The index page, every name's anchor and Sphinx's warnings.

    Raises
    ------
    RuntimeError
        If Sphinx reports an error, or warns under ``strict``.
    """
    from sphinx.application import Sphinx
    from sphinx.util.console import nocolor
    from sphinx.util.docutils import docutils_namespace

    nocolor()  # plain warnings, to print and to compare

    out = Path(out)
    by_group = groups()
    mathjax = _mathjax_file() if mathjax_src is None else None
    # Sphinx prefixes a relative mathjax_path with _static/, so step out of it.
    path = MATHJAX_BESIDE if mathjax is not None else f"../{mathjax_src}"
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=out.parent, prefix=f".{out.name}-") as tmp:
        src, html, doctrees = Path(tmp) / "src", Path(tmp) / "html", Path(tmp) / "doctrees"
        src.mkdir()
        write_sources(src, by_group)
        warnings = io.StringIO()
        with docutils_namespace():
            app = Sphinx(
                srcdir=src,
                confdir=CONF_DIR,
                outdir=html,
                doctreedir=doctrees,
                buildername="html",
                confoverrides={"mathjax_path": path},
                status=None,
                warning=warnings,
                freshenv=True,
            )
            app.build()
            objects = app.env.domains["py"].objects
            anchors = {
                name: f"{obj.docname}.html#{obj.node_id}"
                for name, obj in objects.items()
                if not obj.aliased and obj.objtype != "module"
            }
        if app.statuscode:
            raise RuntimeError(f"Sphinx failed:\n{warnings.getvalue()}")
        found = tuple(w for w in warnings.getvalue().splitlines() if w.strip())
        for w in found:
            log(f"  Sphinx: {w}")
        if strict and found:
            raise RuntimeError("Sphinx warned:\n" + "\n".join(found))
        missing = [e.name for g in by_group.values() for e in g if e.name not in anchors]
        if missing:
            raise RuntimeError(f"the reference lacks {missing}")
        for junk in (".buildinfo", "objects.inv"):
            (html / junk).unlink(missing_ok=True)
        if mathjax is not None:
            (html / "_static" / "mathjax").mkdir(parents=True, exist_ok=True)
            shutil.copy2(mathjax, html / "_static" / MATHJAX_BESIDE)
        old = Path(tmp) / "old"
        if out.exists():
            out.rename(old)
        html.rename(out)
    n = sum(len(g) for g in by_group.values())
    log(f"  API reference: {n} names in {len(by_group)} groups, {len(found)} warnings")
    return Reference(out / "index.html", anchors, found)


def main(argv: list[str] | None = None) -> int:
    import argparse

    parser = argparse.ArgumentParser(prog="python docs/api/build.py", description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("out/api"), help="default: out/api")
    parser.add_argument("--strict", action="store_true", help="fail on a Sphinx warning")
    args = parser.parse_args(argv)
    ref = build_reference(args.out, strict=args.strict)
    print(f"Open {ref.index.resolve().as_uri()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
