"""Build the student and autograder versions of an assignment, with the workbench inside.

    python assignments/build.py a_dmoc dist/a_dmoc

1. copies the assignment's folder into a staging folder under ``DIST`` (the repository
   is never written: every file the build makes is under ``DIST``);
2. builds the workbench wheel from this checkout (``pip wheel --no-deps``) into the
   staging folder, where the master's ``files:`` list picks it up;
3. writes there the assignment's ``requirements.txt``: the workbench's runtime
   dependencies pinned to the versions of this Python environment (the one the tests pass
   in), and the wheel at :data:`CONTAINER_WHEELS` (below); and the students'
   ``student-requirements.txt``: the same pins, the wheel, otter-grader, and JupyterLab
   with a Python kernel (:data:`STUDENT_TOOLS`), so that the documented
   ``pip install -r student-requirements.txt`` gives a set-up that opens the notebook;
4. runs ``otter assign`` on the staged master, which writes ``DIST/student`` and
   ``DIST/autograder`` and grades the solutions (it fails unless they score full marks),
   then removes the staging folder;
5. puts the wheel into the autograder zip where both containers find it before they
   create the grading environment (:func:`place_wheel`).

The zip's ``environment.yml`` then holds otter-grader, the pins and the wheel, so
``otter grade`` (Docker) and Gradescope can build a grading image without this
repository. Students get the wheel and ``student-requirements.txt`` in their folder.

**Where the wheel goes.** Both containers create the environment by running the zip's
``setup.sh`` in ``/autograder/source``, but with different parts of the zip there:

* Gradescope unpacks the whole zip into ``/autograder/source`` first;
* otter's Docker image (``otter/grade/Dockerfile``) copies only ``setup.sh``,
  ``environment.yml`` and ``requirements.*`` before it runs ``setup.sh``, and the zip's
  ``files/`` after. Docker copies a folder that matches ``requirements.*`` by its
  contents, not as a folder.

So the zip holds the wheel twice, at ``requirements.wheels/`` (Gradescope's copy) and at
``requirements.d/requirements.wheels/`` (Docker's), and in both containers it is at
``/autograder/source/requirements.wheels/``. A path, not a name on an index: the name
``workbench`` belongs to another project on PyPI.
"""

from __future__ import annotations

import argparse
import importlib.metadata as md
import os
import re
import shutil
import subprocess
import sys
import tempfile
import tomllib
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ASSIGNMENTS = ROOT / "assignments"
KERNEL_SITE = ASSIGNMENTS / "kernel_site"
#: the zip's folder of the wheel, as Gradescope unpacks it; Docker's copy is in DOCKER_WHEELS
WHEELS = "requirements.wheels"
DOCKER_WHEELS = f"requirements.d/{WHEELS}"
#: where the wheel is in either container when ``setup.sh`` runs (see the docstring)
CONTAINER_WHEELS = f"/autograder/source/{WHEELS}"

#: assignment folder -> master notebook
MASTERS = {"a_dmoc": "dmoc.ipynb", "b_modal": "modal.ipynb", "c_mpc": "mpc.ipynb"}
#: What students need besides the workbench to follow the student instructions: open the
#: notebook (JupyterLab), run it (a Python kernel) and check their answers (otter-grader).
#: Pinned, like the workbench's dependencies, to the versions of this environment.
STUDENT_TOOLS = ("otter-grader", "jupyterlab", "ipykernel")
#: Build products in an assignment's folder that a staged copy leaves out (older
#: checkouts wrote them there).
PRODUCTS = ("workbench-*.whl", "requirements.txt", "student-requirements.txt")


def build_wheel(dest: Path) -> Path:
    """The workbench wheel of this checkout, in ``dest`` (any older one is replaced)."""
    for old in dest.glob("workbench-*.whl"):
        old.unlink()
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", tmp, str(ROOT)]
        subprocess.run(cmd, check=True)
        (wheel,) = Path(tmp).glob("workbench-*.whl")
        target = dest / wheel.name
        shutil.copyfile(wheel, target)
    return target


def pinned_dependencies() -> list[str]:
    """The workbench's runtime requirements, ``name==version`` as installed here.

    The names are this checkout's (``pyproject.toml``, the wheel's), not those of the
    installed workbench's metadata, which an editable install leaves as they were when it
    was made. Extras (the sweeps, the notebooks) are not pinned: no assignment uses them.
    """
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    pins = []
    for req in project["dependencies"]:
        name = re.match(r"[A-Za-z0-9_.-]+", req).group(0)
        pins.append(f"{name}=={md.version(name)}")
    return sorted(pins, key=str.lower)


def write_requirements(folder: Path, wheel: Path) -> None:
    pins = "\n".join(pinned_dependencies())
    head = "# Written by assignments/build.py: the workbench and its pinned dependencies.\n"
    (folder / "requirements.txt").write_text(
        f"{head}{pins}\n{CONTAINER_WHEELS}/{wheel.name}\n", encoding="utf-8"
    )
    tools = "\n".join(f"{name}=={md.version(name)}" for name in STUDENT_TOOLS)
    (folder / "student-requirements.txt").write_text(
        f"{head}# In the assignment folder: pip install -r student-requirements.txt\n"
        f"{pins}\n./{wheel.name}\n# to open, run and check the notebook\n{tools}\n",
        encoding="utf-8",
    )


def build(folder: str, dist: Path, wheel: Path | None = None, run_tests: bool = True) -> None:
    """Build one assignment into ``dist``; ``wheel``: a workbench wheel built already.

    ``run_tests=False`` skips otter's own grading of the solutions (``--no-run-tests``),
    for callers that grade them with ``grade.py`` themselves (the test suite).
    """
    if folder not in MASTERS:
        raise SystemExit(f"unknown assignment {folder!r}; choose one of {sorted(MASTERS)}")
    dist = Path(dist).resolve()
    dist.mkdir(parents=True, exist_ok=True)
    # the master and its files, staged under dist: the repository is never written
    with tempfile.TemporaryDirectory(prefix=".source-", dir=dist) as staging:
        here = Path(staging) / folder
        shutil.copytree(ASSIGNMENTS / folder, here, ignore=shutil.ignore_patterns(*PRODUCTS))
        if wheel is None:
            wheel = build_wheel(here)
        else:
            shutil.copyfile(wheel, here / wheel.name)
            wheel = here / wheel.name
        write_requirements(here, wheel)
        assign(here / MASTERS[folder], dist, run_tests)
        for zip_path in (dist / "autograder").glob("*-autograder_*.zip"):
            place_wheel(zip_path, wheel)


def assign(master: Path, dist: Path, run_tests: bool) -> None:
    """Run ``otter assign`` on ``master``, writing ``dist/student`` and ``dist/autograder``."""
    # the start-up of the grading children (kernel_site/sitecustomize.py) for otter assign
    # and its kernel too: it skips imports no step uses (seconds of CPU per process)
    path = os.pathsep.join(filter(None, [str(KERNEL_SITE), os.environ.get("PYTHONPATH")]))
    env = dict(os.environ, MPLBACKEND="Agg", PYTHONPATH=path)
    cmd = [sys.executable, "-m", "otter", "assign", str(master), str(dist)]
    if not run_tests:
        cmd.append("--no-run-tests")
    subprocess.run(cmd, check=True, env=env)


def place_wheel(zip_path: Path, wheel: Path) -> None:
    """Rewrite the autograder zip with the wheel at :data:`WHEELS` and :data:`DOCKER_WHEELS`.

    The copy ``otter assign`` put into ``files/`` (from the master's ``files:`` list, which
    ships the wheel to the students) is left out: no container installs from there. The
    zip is replaced whole (written to a temporary name, then renamed).
    """
    data = wheel.read_bytes()
    tmp = zip_path.with_name(f".{zip_path.name}.tmp")
    with zipfile.ZipFile(zip_path) as src, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as dst:
        for info in src.infolist():
            if info.filename != f"files/{wheel.name}":
                dst.writestr(info, src.read(info))
        for folder in (WHEELS, DOCKER_WHEELS):
            dst.writestr(f"{folder}/{wheel.name}", data)
    os.replace(tmp, zip_path)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", help="the assignment folder under assignments/, e.g. a_dmoc")
    parser.add_argument("dist", type=Path, help="where otter assign writes the versions")
    args = parser.parse_args(argv)
    build(args.folder, args.dist)
    return 0


if __name__ == "__main__":
    sys.exit(main())
