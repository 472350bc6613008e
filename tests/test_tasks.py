"""``tasks.py`` installs what each task needs and no more, and says so.

Nothing is installed here: ``tasks._run`` is replaced by a recorder and the virtual
environment is a temporary folder, so the tests check which ``pip install`` each task
would run, after which others, and what it prints.
"""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _load_tasks():
    spec = importlib.util.spec_from_file_location("workbench_tasks", ROOT / "tasks.py")
    tasks = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tasks)
    return tasks


@pytest.fixture
def tasks(tmp_path, monkeypatch):
    """tasks.py on a copy of pyproject.toml, with a venv in tmp_path; pip calls recorded."""
    tasks = _load_tasks()
    (tmp_path / "pyproject.toml").write_bytes((ROOT / "pyproject.toml").read_bytes())
    venv = tmp_path / ".venv"
    (venv / "bin").mkdir(parents=True)
    python = venv / "bin" / "python"
    python.touch()  # "the venv exists"
    monkeypatch.setattr(tasks, "ROOT", tmp_path)
    monkeypatch.setattr(tasks, "VENV", venv)
    monkeypatch.setattr(tasks, "PY", python)
    monkeypatch.setattr(tasks, "NBCONVERT_CONFIG", venv / "etc" / "jupyter" / "nbc.py")
    tasks.calls = []
    monkeypatch.setattr(tasks, "_run", lambda *cmd: tasks.calls.append([str(c) for c in cmd]))
    return tasks


def _installs(tasks) -> list[str]:
    """The specs pip was asked to install since the last call."""
    specs = [c[-1] for c in tasks.calls if c[1:4] == ["-m", "pip", "install"] and "pip" != c[-1]]
    tasks.calls.clear()
    return specs


def test_runtime_dependencies_leave_out_jupyter_and_the_test_stack():
    tasks = _load_tasks()
    runtime = set(tasks._packages("runtime"))
    notebooks = set(tasks._packages("notebooks"))
    test = set(tasks._packages("test"))
    assert {"cvxpy", "numpy", "scipy", "matplotlib"} <= runtime
    assert not runtime & {"jupyter", "ipywidgets", "voila", "playwright", "otter-grader"}
    assert {"jupyter", "ipywidgets", "nbconvert", "django-static-mathjax"} <= notebooks
    assert {"pytest", "playwright"} <= test
    # the test extra includes the notebooks extra (the notebook tests need Jupyter)
    assert any(r.replace(" ", "") == "workbench[notebooks]" for r in _extra("test"))


def _extra(name: str) -> list[str]:
    import tomllib

    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    return project["optional-dependencies"][name]


def test_each_task_installs_its_level_once(tasks, capsys):
    tasks.ensure_venv("runtime")
    assert _installs(tasks) == ["."]
    out = capsys.readouterr().out
    assert "cvxpy" in out and "jupyter" not in out and "min" in out  # what, and how long
    assert not tasks.NBCONVERT_CONFIG.exists()

    tasks.ensure_venv("runtime")
    assert _installs(tasks) == [], "nothing new to install"

    tasks.ensure_venv("test")
    assert _installs(tasks) == [".[test]"]
    out = capsys.readouterr().out
    assert "pytest" in out and "jupyter" in out and "min" in out
    assert "cvxpy" not in out, "the runtime dependencies are there already"

    # after test, neither reproduce nor the notebooks install anything
    tasks.ensure_venv("runtime")
    tasks.ensure_venv("notebooks")
    assert _installs(tasks) == []
    assert tasks.NBCONVERT_CONFIG.read_text() == tasks.NBCONVERT_CONFIG_TEXT

    # a changed pyproject.toml refreshes the level asked for, and only that one
    with (tasks.ROOT / "pyproject.toml").open("a") as f:
        f.write("\n# changed\n")
    tasks.ensure_venv("runtime")
    assert _installs(tasks) == ["."]
    tasks.ensure_venv("notebooks")
    assert _installs(tasks) == [".[notebooks]"]


def test_a_users_own_nbconvert_config_is_left_alone(tasks):
    tasks.NBCONVERT_CONFIG.parent.mkdir(parents=True)
    tasks.NBCONVERT_CONFIG.write_text("c.HTMLExporter.theme = 'dark'\n")
    tasks.ensure_venv("notebooks")
    assert tasks.NBCONVERT_CONFIG.read_text() == "c.HTMLExporter.theme = 'dark'\n"


def test_the_main_job_imports_without_the_notebooks_extra():
    """``reproduce`` only has the runtime dependencies: it must not import Jupyter."""
    blocked = ["ipywidgets", "IPython", "ipykernel", "nbconvert", "nbformat", "jupyter_client"]
    code = (
        "import sys\n"
        f"for name in {blocked!r}:\n"
        "    sys.modules[name] = None  # importing it now raises ImportError\n"
        "import workbench, workbench.report, workbench.__main__\n"
        "workbench.__main__.main(['reproduce', '--help'])\n"
    )
    run = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert run.returncode == 0, run.stderr[-2000:]
    assert "--out" in run.stdout


def _tasks_py(*argv: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(ROOT / "tasks.py"), *argv],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )


def test_help_lists_the_tasks_and_an_unknown_task_is_named():
    run = _tasks_py("--help")
    assert run.returncode == 0, run.stderr
    for task in ("reproduce", "notebooks", "site", "test"):
        assert f"python3 tasks.py {task}" in run.stdout
    run = _tasks_py("repro")
    assert run.returncode == 2
    assert "unknown task 'repro' (did you mean 'reproduce'?)" in run.stderr
    assert "python3 tasks.py reproduce" in run.stderr  # and the tasks there are
    run = _tasks_py()
    assert run.returncode == 2 and "no task given" in run.stderr


@pytest.mark.parametrize(
    "task, command",
    [
        ("reproduce", ["-m", "workbench", "reproduce", "--help"]),
        ("site", ["-m", "workbench.site", "--help"]),
        ("test", ["-m", "pytest", "--help"]),
    ],
)
def test_task_help_shows_the_commands_help_and_runs_nothing_else(tasks, capsys, task, command):
    """``TASK --help``: the environment is prepared as for the task, then only the help."""
    tasks.main([task, "--help"])
    out = capsys.readouterr().out
    assert "Running" not in out  # no banner
    runs = [c for c in tasks.calls if c[1:4] != ["-m", "pip", "install"]]
    assert runs == [[str(tasks.PY), *command]]  # no ruff, no lint-imports, no run


def test_a_task_without_help_prints_its_banner(tasks, capsys):
    tasks.main(["reproduce", "--out", "o"])
    assert "Running reproduce: about" in capsys.readouterr().out
    assert tasks.calls[-1] == [str(tasks.PY), "-m", "workbench", "reproduce", "--out", "o"]
