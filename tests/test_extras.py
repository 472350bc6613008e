"""Optional dependencies: the paper's study needs only the core; sweeps name their extra.

The sweep stack (dask, distributed, pandas, pyarrow) is the ``sweeps`` extra. The main
job must run without it, and a sweep without it must say which extra to install.
"""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
import textwrap
import tomllib
from pathlib import Path

import pytest

import workbench as wb

ROOT = Path(__file__).resolve().parents[1]
STACK = ("dask", "distributed", "pandas", "pyarrow")


def test_the_sweep_stack_is_an_extra_and_not_a_core_dependency():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    core = " ".join(project["dependencies"])
    sweeps = " ".join(project["optional-dependencies"]["sweeps"])
    for name in STACK:
        assert name not in core, name
    for name in ("dask[distributed]", "pandas", "pyarrow"):
        assert name in sweeps, name
    sweeps_module = sys.modules[wb.sweep.__module__]
    assert set(sweeps_module.SWEEP_STACK) == set(STACK)


@pytest.mark.parametrize("missing", STACK)
def test_a_sweep_without_its_extra_names_the_extra(monkeypatch, missing):
    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda name, *a: None if name == missing else real(name, *a)
    )
    with pytest.raises(ImportError, match=r"workbench\[sweeps\]") as err:
        wb.sweep(wb.paper_scenario(), {"eta": [1.6]}, steps=2, client="synchronous")
    assert missing in str(err.value)


def test_the_main_job_runs_without_the_sweep_stack(tmp_path):
    """``reproduce`` with every package of the extra unimportable."""
    runner = tmp_path / "blocked.py"
    runner.write_text(
        textwrap.dedent(
            f"""
            import runpy, sys

            class Block:
                def find_spec(self, name, path=None, target=None):
                    if name.split(".")[0] in {STACK!r}:
                        raise ImportError("blocked by the test: " + name)

            sys.meta_path.insert(0, Block())
            sys.argv = ["workbench", *sys.argv[1:]]
            runpy.run_module("workbench", run_name="__main__", alter_sys=True)
            """
        ),
        encoding="utf-8",
    )
    out = tmp_path / "out"
    env = dict(os.environ, MPLBACKEND="Agg", PYTHONPATH=str(ROOT))
    proc = subprocess.run(
        [sys.executable, str(runner), "reproduce", "--steps", "2", "--jobs", "1"]
        + ["--out", str(out)],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, (proc.stdout + proc.stderr)[-3000:]
    assert (out / "summary.json").is_file()


def test_the_sweep_command_without_its_extra_exits_2_naming_it(tmp_path):
    runner = tmp_path / "blocked.py"
    runner.write_text(
        textwrap.dedent(
            """
            import importlib.util, runpy, sys

            real = importlib.util.find_spec
            importlib.util.find_spec = lambda n, *a: None if n == "pyarrow" else real(n, *a)
            sys.argv = ["workbench", *sys.argv[1:]]
            runpy.run_module("workbench", run_name="__main__", alter_sys=True)
            """
        ),
        encoding="utf-8",
    )
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.run(
        [sys.executable, str(runner), "sweep", "--grid", "eta=1.4,1.6", "--steps", "2"]
        + ["--out", str(tmp_path / "sweep")],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "workbench[sweeps]" in proc.stderr and "pyarrow" in proc.stderr
    assert not (tmp_path / "sweep").exists()
