"""What the API reference documents follows the package (``docs/api/build.py``).

The build itself, its Sphinx warnings (none allowed), its pages offline and the
notebooks' links into it are checked where the course site is built, once
(``test_site.py``). Here, without Sphinx: every public name is documented once, under
its top-level name, in the group of the module that defines it, and every group has an
introduction (its module's docstring).
"""

from __future__ import annotations

import importlib
from pathlib import Path

import pytest

import workbench
from workbench.site import load_reference_builder

pytest.importorskip("sphinx")
pytest.importorskip("numpydoc")

BUILD = load_reference_builder(Path(__file__).resolve().parents[1] / "docs" / "api" / "build.py")


def resolve(name: str):
    module, _, attr = name.rpartition(".")
    return getattr(importlib.import_module(module), attr)


def test_every_public_name_is_documented_once_under_its_top_level_name():
    entries = BUILD.entries()
    names = [e.name for e in entries]
    assert len(names) == len(set(names))
    assert {f"workbench.{n}" for n in workbench.__all__} <= set(names)
    objects = [id(resolve(n)) for n in names]
    assert len(objects) == len(set(objects)), "an object documented twice"
    for e in entries:  # a subpackage's name only where the top level has no such object
        if e.name.count(".") > 1:
            assert all(resolve(e.name) is not getattr(workbench, n) for n in workbench.__all__)


def test_names_are_grouped_by_the_part_of_the_package_that_defines_them():
    groups = BUILD.groups()
    assert sum(len(g) for g in groups.values()) == len(BUILD.entries())
    for group, entries in groups.items():
        assert group.count(".") == 1 and group.startswith("workbench.")
        assert (importlib.import_module(group).__doc__ or "").strip(), f"{group}: no intro"
        for e in entries:
            module = getattr(resolve(e.name), "__module__", group)
            assert module == group or module.startswith(group + "."), (e.name, module)
    dmoc = {e.name for e in groups["workbench.dmoc"]}  # the subpackage, whatever module
    assert {"workbench.Arm", "workbench.build_dmoc", "workbench.DMOCProblem"} <= dmoc
    assert next(iter(groups)) == "workbench.dmoc", "the package docstring's order"


def test_the_pages_have_a_directive_for_every_name(tmp_path):
    groups = BUILD.groups()
    BUILD.write_sources(tmp_path, groups)
    index = (tmp_path / "index.rst").read_text()
    for group, entries in groups.items():
        page = (tmp_path / f"{group.removeprefix('workbench.')}.rst").read_text()
        assert f".. automodule:: {group}" in page
        for e in entries:
            assert f":: {e.name}\n" in page and f":py:obj:`{e.name}`" in index
