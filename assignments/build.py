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

**Each student's own numbers.** An assignment with a ``variants.toml`` (see
:mod:`variants`) gets them checked first: a sample of variants must be well posed, or
the build stops naming the field. The zip then carries ``variants/`` (the ranges, the
master's ``scenario.toml`` and :mod:`variants`), and its ``run_otter.py`` writes the
submitter's own ``scenario.toml`` on Gradescope before grading. With ``--roster
roster.csv`` the build also writes ``DIST/students/<id>/``: the student folder with that
student's ``scenario.toml`` and the id in the notebook.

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
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import tomllib
import zipfile
from pathlib import Path

import variants  # assignments/variants.py, beside this file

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


def build(
    folder: str,
    dist: Path,
    wheel: Path | None = None,
    run_tests: bool = True,
    roster: dict[str, str] | None = None,
) -> None:
    """Build one assignment into ``dist``; ``wheel``: a workbench wheel built already.

    ``run_tests=False`` skips otter's own grading of the solutions (``--no-run-tests``),
    for callers that grade them with ``grade.py`` themselves (the test suite). ``roster``
    (``variants.read_roster``): also write each student's folder.
    """
    if folder not in MASTERS:
        raise SystemExit(f"unknown assignment {folder!r}; choose one of {sorted(MASTERS)}")
    # every variant well posed, before the first file is written
    specs = variants.load_specs(ASSIGNMENTS / folder)
    if specs:
        variants.check_well_posed(ASSIGNMENTS / folder, folder, specs)
    elif roster:
        raise ValueError(f"--roster: {folder} declares no {variants.VARIANTS_FILE}")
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
            if specs:
                # the grader draws with the zip's assignment name, build.py --roster with
                # the folder's: they must be one name, or students get other numbers
                with zipfile.ZipFile(zip_path) as zf:
                    name = json.loads(zf.read("otter_config.json")).get("assignment_name")
                if name != folder:
                    raise ValueError(
                        f"{MASTERS[folder]}: the assignment's name is {name!r}, not the "
                        f"folder's {folder!r}; variants need them equal"
                    )
                place_variants(zip_path, here)
    if roster:
        student_folders(dist, folder, specs, roster)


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


#: What the zip's ``run_otter.py`` runs first, on Gradescope: the submitter's scenario.
RUN_VARIANT = """\
# Each student's own numbers (added by assignments/build.py): the submitter's scenario.toml
import sys as _sys

_sys.path.insert(0, "/autograder/source/variants")
import variants as _variants  # noqa: E402

_variants.apply_from_metadata("/autograder")
"""


def place_variants(zip_path: Path, source: Path) -> None:
    """Add ``variants/`` to the zip and make its ``run_otter.py`` apply the submitter's.

    ``variants/`` holds ``variants.toml``, the master's ``scenario.toml`` and
    ``variants.py``. Outside ``files/``: otter copies ``files/`` to the submission, and
    the student never needs these. The zip is replaced whole.
    """
    extra = {
        f"variants/{variants.VARIANTS_FILE}": (source / variants.VARIANTS_FILE).read_bytes(),
        "variants/scenario.toml": (source / "scenario.toml").read_bytes(),
        "variants/variants.py": (ASSIGNMENTS / "variants.py").read_bytes(),
    }
    tmp = zip_path.with_name(f".{zip_path.name}.tmp")
    with zipfile.ZipFile(zip_path) as src, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as dst:
        for info in src.infolist():
            data = src.read(info)
            if info.filename == "run_otter.py":
                head, sep, main = data.decode("utf-8").partition('if __name__ == "__main__":')
                if not sep:
                    raise RuntimeError("otter's run_otter.py has no __main__ block")
                data = (head + sep + "\n" + _indent(RUN_VARIANT) + main).encode("utf-8")
            dst.writestr(info, data)
        for name, data in extra.items():
            dst.writestr(name, data)
    os.replace(tmp, zip_path)


def _indent(text: str) -> str:
    return "".join(f"    {line}" if line.strip() else line for line in text.splitlines(True))


def student_folders(dist: Path, folder: str, specs: dict, roster: dict[str, str]) -> Path:
    """``dist/students/<id>/`` for every id of the roster: the student folder, their numbers.

    Each holds the files of ``dist/student``, with that student's ``scenario.toml``, and
    a notebook that names the id (in its metadata, ``workbench.student_id``, which the
    grader compares with the roster) and shows the student's numbers in a cell after its
    title. Written to a temporary folder, then renamed: whole or absent.
    """
    import nbformat

    student = dist / "student"
    master_nb = student / MASTERS[folder]
    master_scenario = (student / "scenario.toml").read_text(encoding="utf-8")
    target = dist / "students"
    tmp = Path(tempfile.mkdtemp(prefix=".students-", dir=dist))
    try:
        for sid in roster.values():
            values = variants.draw(specs, folder, sid)
            out = tmp / sid
            shutil.copytree(student, out)
            text = variants.scenario_text(master_scenario, values, sid)
            (out / "scenario.toml").write_text(text, encoding="utf-8")
            nb = nbformat.read(master_nb, as_version=4)
            nb.metadata["workbench"] = {"student_id": sid, "assignment": folder}
            listed = ", ".join(f"`{k} = {v!r}`" for k, v in values.items())
            cell = nbformat.v4.new_markdown_cell(
                f"**Your own numbers** (student id `{sid}`): {listed}. They are in "
                "`scenario.toml`, which the notebook reads; every other field is the one "
                "the assignment states. Classmates have other numbers, and the grader "
                "checks your answers against yours."
            )
            title = next(i for i, c in enumerate(nb.cells) if c.cell_type == "markdown")
            nb.cells.insert(title + 1, cell)  # right after the assignment's title
            nbformat.write(nb, out / MASTERS[folder])
        if target.exists():
            shutil.rmtree(target)
        os.replace(tmp, target)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return target


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", help="the assignment folder under assignments/, e.g. a_dmoc")
    parser.add_argument("dist", type=Path, help="where otter assign writes the versions")
    parser.add_argument(
        "--roster",
        type=Path,
        help="a CSV with a column 'id' (and optionally 'file'): also write each student's "
        "folder, DIST/students/<id>/, with their own numbers (default: none)",
    )
    args = parser.parse_args(argv)
    try:
        roster = variants.read_roster(args.roster) if args.roster else None
        build(args.folder, args.dist, roster=roster)
    except ValueError as err:
        parser.exit(2, f"build.py: error: {err}\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
