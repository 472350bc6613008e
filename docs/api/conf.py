"""Sphinx configuration of the workbench's API reference.

The pages themselves are written by ``build.py`` beside this file, from the package's
``__all__`` (see there); ``python3 tasks.py site`` builds them into ``out/site/api/``.
MathJax comes from the ``django-static-mathjax`` package, never from a CDN:
``build.py`` sets ``mathjax_path`` to the copy beside the pages.
"""

project = "workbench"
author = "the workbench's authors"
extensions = ["sphinx.ext.autodoc", "sphinx.ext.mathjax", "numpydoc"]

# Names are documented where users reach them (``workbench.build_dmoc``), in the order
# of the source, with type hints in the signature only.
autodoc_member_order = "bysource"
autodoc_typehints = "signature"
autodoc_default_options = {"members": True, "show-inheritance": False}
add_module_names = True
python_use_unqualified_type_names = False

# numpydoc renders the Parameters/Returns sections; the members are documented by
# autodoc already, so no second table of them (which would need autosummary stubs).
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

# MathJax 3 (TeX in, SVG out), single file, set by build.py to the site's own copy.
mathjax_path = "mathjax/tex-svg-full.js"

html_theme = "alabaster"
html_theme_options = {"fixed_sidebar": False, "show_powered_by": False}
html_title = "workbench API reference"
html_show_sourcelink = False
html_copy_source = False
html_static_path: list[str] = []
templates_path: list[str] = []
exclude_patterns = ["README.md", "_build"]


# -- cross-references to the stable names ---------------------------------------------
# A docstring says :class:`ReactionDiffusion` or :func:`~workbench.galerkin.modal_model`
# where its module sees the name; the reference documents it once, as
# ``workbench.ReactionDiffusion``. A reference Sphinx cannot resolve is looked up as a
# Python object and, if that object is documented under another name, linked there.


def _lookup(dotted: str):
    """The object a dotted name reaches (module, then attributes), or None."""
    import importlib

    parts = dotted.split(".")
    for k in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:k]))
        except ImportError:
            continue
        try:
            for attr in parts[k:]:
                obj = getattr(obj, attr)
        except AttributeError:
            return None
        return obj
    return None


def _key(obj):
    return id(getattr(obj, "__func__", obj))


def _documented(env) -> dict:
    """``id`` of each documented object → its name, found once per build."""
    cache = getattr(env, "_workbench_documented", None)
    if cache is None:
        cache = {}
        for name, entry in env.domains["py"].objects.items():
            if entry.aliased or entry.objtype == "module":
                continue
            obj = _lookup(name)
            if obj is not None and not isinstance(obj, (int, float, str, tuple)):
                cache.setdefault(_key(obj), name)
        env._workbench_documented = cache
    return cache


def _resolve(app, env, node, contnode):
    if node.get("refdomain") != "py":
        return None
    from sphinx.util.nodes import make_refnode

    target = node["reftarget"].lstrip("~.")
    scopes = [node.get("py:class"), node.get("py:module"), "workbench"]
    for scope in [None, *scopes]:
        if scope is None and "." not in target:
            continue
        obj = _lookup(f"{scope}.{target}" if scope else target)
        if obj is None:
            continue
        name = _documented(env).get(_key(obj))
        if name is None:
            return None
        entry = env.domains["py"].objects[name]
        builder = app.builder
        return make_refnode(builder, node["refdoc"], entry.docname, entry.node_id, contnode)
    return None


def setup(app):
    app.connect("missing-reference", _resolve)
