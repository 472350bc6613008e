"""Test-run plumbing: expensive module set-up runs once per run under pytest-xdist.

``python3 tasks.py test`` runs pytest with two xdist workers (``-n 2``, i.e. ``--dist
load``), which hands single tests to whichever worker is free. A module-scoped fixture
then runs on *each* worker that gets one of its tests: the Dask cluster of
``test_sweeps.py``, the 250-step closed loops of ``test_policy.py`` and
``test_mpc_closed_loop.py``, the main job of ``test_report.py``, twice instead of once.

So every test that uses a module- or session-scoped fixture defined in its own module
is put in an ``xdist_group`` named after the module, and a plain ``-n`` run schedules
with ``--dist loadgroup``: a group goes to one worker whole, every other test is
balanced as before. An explicit ``--dist`` other than ``load`` is left alone, and
without xdist (``-p no:xdist``) nothing changes.
"""

from __future__ import annotations

import pytest

SHARED_SCOPES = ("module", "package", "session")


def pytest_configure(config: pytest.Config) -> None:
    # xdist registers the mark itself; this keeps a run without it (-p no:xdist) quiet
    config.addinivalue_line("markers", "xdist_group(name): run these tests on one worker")
    workerinput = getattr(config, "workerinput", None)
    if workerinput is None:  # the controller (or a run without xdist)
        if getattr(config.option, "dist", "no") == "load":
            config.option.dist = "loadgroup"
    elif workerinput.get("workbench_loadgroup"):
        # A worker parses the command line afresh and sees no --dist loadgroup; this is
        # what makes it report its tests' groups to the controller.
        config.option.loadgroup = True


@pytest.hookimpl(optionalhook=True)
def pytest_configure_node(node) -> None:
    """(xdist, on the controller) Tell each worker that the run schedules by group."""
    node.workerinput["workbench_loadgroup"] = node.config.getvalue("dist") == "loadgroup"


def _uses_module_setup(item: pytest.Item) -> bool:
    info = getattr(item, "_fixtureinfo", None)
    module = getattr(item, "module", None)
    if info is None or module is None:
        return False
    for name in item.fixturenames:
        for fixturedef in info.name2fixturedefs.get(name, ()):
            func = getattr(fixturedef, "func", None)
            if fixturedef.scope in SHARED_SCOPES and (
                getattr(func, "__module__", None) == module.__name__
            ):
                return True
    return False


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        if _uses_module_setup(item):
            item.add_marker(pytest.mark.xdist_group(item.module.__name__))
