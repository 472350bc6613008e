"""Set-up and task runner: the README commands go through this file.

    python3 tasks.py reproduce [--out DIR]   # the main job: reproduce the paper's figures
    python3 tasks.py notebooks               # install Jupyter to open the notebooks
    python3 tasks.py site [--out DIR]        # the course site: every notebook as a page,
                                             # and the API reference (docs/api/) in api/
    python3 tasks.py test [pytest args]      # lint, format, import layers and the whole suite
    python3 tasks.py TASK --help             # the help of the command TASK runs (no banner)

On first use it creates the project's own virtual environment in ``.venv`` and installs
what the task needs, no more: ``reproduce`` the runtime dependencies, ``notebooks`` and
``site`` the ``notebooks`` extra as well (Jupyter, ipywidgets, Voilà, MathJax, Sphinx), ``test``
the ``test`` extra (the notebooks extra plus pytest, ruff, Playwright, otter-grader). Each
level is remembered by its own stamp, so a task never re-installs what a larger one
already did; all are refreshed when ``pyproject.toml`` changes. Only Python >= 3.11 and
pip are needed.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent
VENV = ROOT / ".venv"
BIN = VENV / ("Scripts" if os.name == "nt" else "bin")
PY = BIN / ("python.exe" if os.name == "nt" else "python")

#: What each task installs, smallest first; each level includes the ones before it.
LEVELS = ("runtime", "notebooks", "test")
SPEC = {"runtime": ".", "notebooks": ".[notebooks]", "test": ".[test]"}
NEEDS = {"reproduce": "runtime", "notebooks": "notebooks", "site": "notebooks", "test": "test"}
#: First-install figures, each level on top of the one before: minutes and megabytes.
#: Measured by ``benchmarks/times.py --install`` on a busy 2-core machine (load 10-19)
#: with pip's cache warm (2 min 24 s, 2 min 6 s, 67 s; +618, +575, +271 MB, a venv of
#: 638, 1212 and 1483 MB in all); an idle machine is faster, a cold cache slower.
INSTALL_COST = {"runtime": (3, 620), "notebooks": (3, 580), "test": (2, 270)}
#: How long each task runs on 2 cores, from ``benchmarks/times.py`` (the README's times).
RUN_TIME = {
    "reproduce": "about 8 seconds",
    "notebooks": "",
    "site": "about 2 to 5 minutes (it runs every notebook)",
    "test": "about 10 minutes on a quiet machine",
}

#: nbconvert config written into the environment, so that the README's
#: ``jupyter nbconvert --to html`` makes pages that work offline (workbench/site/html.py).
NBCONVERT_CONFIG = VENV / "etc" / "jupyter" / "jupyter_nbconvert_config.py"
NBCONVERT_CONFIG_TEXT = """\
# Written by the workbench's tasks.py: HTML exports made in this environment work
# offline (slider panels as images, MathJax bundled). See workbench/site/html.py.
try:
    from workbench.site.html import configure
except ImportError:  # workbench or its notebooks extra is missing: plain nbconvert
    pass
else:
    configure(c)  # noqa: F821 - nbconvert's config object
"""


def _run(*cmd: str | os.PathLike) -> None:
    print("+", " ".join(str(c) for c in cmd), flush=True)
    rc = subprocess.call([str(c) for c in cmd], cwd=ROOT)
    if rc != 0:
        sys.exit(rc)


def _stamp(level: str) -> Path:
    return VENV / f".workbench-installed-{level}"


def _packages(level: str) -> list[str]:
    """The requirement names ``level`` adds to the one below it, from pyproject.toml.

    An extra that names another (``workbench[sweeps]``) adds that one's names too, unless
    a lower level has them already.
    """
    import re
    import tomllib

    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    extras = project["optional-dependencies"]
    below = {n for lv in LEVELS[: LEVELS.index(level)] for n in _packages(lv)}

    def names(reqs: list[str]) -> list[str]:
        out = []
        for r in reqs:
            name = re.split(r"[\s<>=!~;\[]", r, maxsplit=1)[0]
            if name != "workbench":
                out.append(name)
            elif level != "runtime":  # workbench[a,b]: the extras it names
                for extra in re.findall(r"\[(.*)\]", r)[0].split(","):
                    if extra.strip() not in LEVELS:
                        out += names(extras[extra.strip()])
        return out

    reqs = project["dependencies"] if level == "runtime" else extras[level]
    return [n for n in dict.fromkeys(names(reqs)) if n not in below]


def ensure_venv(level: str) -> None:
    """Create ``.venv`` and install ``level`` unless it (or more) is installed already."""
    if sys.version_info < (3, 11):  # noqa: UP036 - tasks.py may run under an older python3
        sys.exit(f"Python >= 3.11 is required, this is {sys.version.split()[0]}")
    digest = hashlib.sha256((ROOT / "pyproject.toml").read_bytes()).hexdigest()
    current = [
        lv
        for lv in LEVELS
        if PY.exists() and _stamp(lv).exists() and _stamp(lv).read_text().strip() == digest
    ]
    top = max((LEVELS.index(lv) for lv in current), default=-1)  # installed and current
    if top < LEVELS.index(level):
        adding = LEVELS[top + 1 : LEVELS.index(level) + 1]
        names = ", ".join(n for lv in adding for n in _packages(lv))
        minutes = sum(INSTALL_COST[lv][0] for lv in adding)
        megabytes = sum(INSTALL_COST[lv][1] for lv in adding)
        print(
            f"Installing {SPEC[level]} into .venv, adding the {' + '.join(adding)} "
            f"dependencies: {names}.\n"
            f"This takes roughly {minutes} min and {megabytes} MB of disk the first time "
            "(less for what pip finds installed or cached); later runs reuse it.",
            flush=True,
        )
        t0 = time.monotonic()
        if not PY.exists():
            _run(sys.executable, "-m", "venv", VENV)
        _run(PY, "-m", "pip", "install", "--quiet", "--upgrade", "pip")
        _run(PY, "-m", "pip", "install", "--progress-bar", "off", "-e", SPEC[level])
        for lv in LEVELS[: LEVELS.index(level) + 1]:
            _stamp(lv).write_text(digest)
        print(f"Installed in {time.monotonic() - t0:.0f} s.", flush=True)
    if level != "runtime":
        _write_nbconvert_config()


def _write_nbconvert_config() -> None:
    """Write the offline-HTML nbconvert config into .venv, unless the user has their own."""
    if NBCONVERT_CONFIG.exists():
        text = NBCONVERT_CONFIG.read_text(encoding="utf-8")
        if text == NBCONVERT_CONFIG_TEXT or "workbench's tasks.py" not in text:
            return
    NBCONVERT_CONFIG.parent.mkdir(parents=True, exist_ok=True)
    NBCONVERT_CONFIG.write_text(NBCONVERT_CONFIG_TEXT, encoding="utf-8")


#: Options that ask for help: with one of them a task runs nothing but its help.
HELP = ("-h", "--help")


def usage() -> str:
    """The usage: this file's docstring, which lists every task."""
    return (__doc__ or "").strip() + "\n"


def main(argv: list[str]) -> None:
    """Run the task ``argv[0]`` with the options ``argv[1:]``; exit with its status.

    ``--help`` (or ``-h``) alone prints the tasks and exits with 0; no task, or an
    unknown one, prints the tasks to stderr and exits with 2. ``TASK --help`` prepares
    the environment like the task would (installing what it needs the first time, so
    that the help shown is the installed command's), then shows that command's help:
    no banner, no lint, nothing run.
    """
    if argv and argv[0] in HELP:
        print(usage(), end="")
        sys.exit(0)
    if not argv or argv[0] not in NEEDS:
        if argv:
            import difflib

            close = difflib.get_close_matches(argv[0], list(NEEDS), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            print(f"tasks.py: unknown task {argv[0]!r}{hint}", file=sys.stderr)
        else:
            print("tasks.py: no task given", file=sys.stderr)
        print(usage(), end="", file=sys.stderr)
        sys.exit(2)
    task, rest = argv[0], argv[1:]
    asks_help = any(a in HELP for a in rest)
    ensure_venv(NEEDS[task])
    if RUN_TIME[task] and not asks_help:
        print(f"Running {task}: {RUN_TIME[task]} on 2 cores.", flush=True)
    env_py = str(PY)
    if task == "reproduce":
        _run(env_py, "-m", "workbench", "reproduce", *(rest or ["--out", "figures"]))
    elif task == "notebooks" and asks_help:
        print("tasks.py notebooks: installs the notebooks extra into .venv; no options.")
    elif task == "notebooks":
        print(
            "Jupyter is installed. Open the notebooks with\n"
            "    .venv/bin/jupyter lab notebooks/\n"
            "and see the README's 'Opening the notebooks' for Voilà and HTML export."
        )
    elif task == "site":
        _run(env_py, "-m", "workbench.site", *(rest or ["--out", "out/site"]))
    else:
        # Two pytest workers on two cores: keep BLAS single-threaded in each, or
        # oversubscription makes dense expm/solves many times slower on a busy machine.
        os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
        os.environ.setdefault("OMP_NUM_THREADS", "1")
        if asks_help:  # pytest's help, and nothing else
            _run(env_py, "-m", "pytest", *rest)
            return
        _run(env_py, "-m", "ruff", "check", ".")
        _run(env_py, "-m", "ruff", "format", "--check", ".")
        # the subpackages' layers ([tool.importlinter] in pyproject.toml; docs/architecture.md)
        _run(BIN / "lint-imports")
        _run(env_py, "-m", "pytest", "-n", "2", *rest)


if __name__ == "__main__":
    main(sys.argv[1:])
