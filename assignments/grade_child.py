"""The child process of ``grade.py``: one grading step of one submission, sandboxed.

    python grade_child.py SPEC_JSON

``SPEC_JSON`` (written by the grader into the child's private folder) names the task,
the sandbox mode, the limits and the file descriptor of a pipe for the result. The
child builds its sandbox (:mod:`sandbox`) before it reads anything a submission wrote,
then does one of

``grade``
    run the submission notebook with otter's grader (``otter.execute.grade_notebook``:
    a fresh Jupyter kernel executes the notebook, then every public and hidden test),
    and, in a cell appended to the notebook, export the variables the tests take as
    arguments (one ``dill`` file each) for the re-check;
``recheck``
    in a fresh interpreter in isolated mode (``python -I``) that never runs the
    notebook, run pristine copies of the tests against those exported variables
    (:mod:`recheck`: the variables are loaded, and the submission's functions called,
    in a separate process that hands back data only).

The result is one JSON object written to the pipe, which no process the submission
starts inherits. The grader validates it and never unpickles anything.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

HERE = str(Path(__file__).resolve().parent)
sys.path.insert(0, HERE)

# this folder, on the path just above; imported before the sandbox hides it
import sandbox  # noqa: E402
from recheck import run as recheck  # noqa: E402  (the ``recheck`` task)

# The re-check runs in Python's isolated mode (``-I``: no script folder, working folder,
# PYTHONPATH or user site on the path); this folder was needed only for the two imports
# above, and the folders the grader's PYTHONPATH named (the workbench of a checkout)
# come after the standard library, so nothing can shadow it.
if sys.flags.isolated:
    sys.path.remove(HERE)

EXPORT_CELL = """\
def __export_for_recheck(names, folder):
    import os
    import dill
    os.makedirs(folder, exist_ok=True)
    g = globals()
    for name in names:
        if name in g:
            try:
                with open(os.path.join(folder, name + ".pkl"), "wb") as fh:
                    dill.dump(g[name], fh, recurse=True)
            except Exception as exc:
                print("could not export", name, exc)
__export_for_recheck({names!r}, {folder!r})
del __export_for_recheck
"""


#: characters of a failed test's message handed back (the grader cuts it further)
MAX_MESSAGE = 4000


def _scores_of(test_files) -> dict:
    """``{question: {"score", "possible", "tests", "messages"}}`` of otter's test files.

    ``tests`` maps otter's name of each test to whether it passed; ``messages`` maps
    each failed test's name to otter's message (the failure output), cut short. The
    grader shows a message only for a public test (``--feedback``).
    """
    out = {}
    for tf in test_files:
        results = tf.test_case_results
        out[tf.name] = {
            "score": float(tf.score),
            "possible": float(tf.possible),
            "tests": {r.test_case.name: bool(r.passed) for r in results},
            "messages": {
                r.test_case.name: str(r.message or "")[:MAX_MESSAGE]
                for r in results
                if not r.passed
            },
        }
    return out


def grade(spec: dict, here: Path) -> dict:
    import warnings

    import nbformat

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        from otter.execute import grade_notebook

    submission = here / "submission"
    nb_path = submission / spec["notebook"]
    nb = nbformat.read(nb_path, as_version=4)
    got = nb.metadata.get("otter", {}).get("assignment_name")
    if spec.get("assignment") and got != spec["assignment"]:
        return {"error": f"not a notebook of assignment {spec['assignment']!r} (it says {got!r})"}
    # the id the notebook names (build.py --roster writes it), read before any of its
    # code runs; the grader compares it with the roster's and shows it only if plain
    declared = nb.metadata.get("workbench", {})
    declared = declared.get("student_id") if isinstance(declared, dict) else None
    cell = EXPORT_CELL.format(names=spec["export"], folder=str(here / "export"))
    nb.cells.append(nbformat.v4.new_code_cell(cell))
    graded = submission / ".graded.ipynb"
    nbformat.write(nb, graded)
    os.chdir(submission)
    tests = sorted(str(p) for p in Path("tests").glob("*.py"))
    results = grade_notebook(
        str(graded.name),
        tests_glob=[f"./{t}" for t in tests],
        cwd=str(submission),
        test_dir="./tests",
        ignore_errors=True,
        force_python3_kernel=False,
    )
    result = {"questions": {}}
    if isinstance(declared, str):
        result["declared_id"] = declared[:200]
    for name in sorted(results.results):
        tf = results.results[name]
        result["questions"].update(_scores_of([tf]))
    if results.catastrophic_error is not None:
        result["error"] = f"otter: {results.catastrophic_error!r}"[:500]
    outputs = json.dumps([c.get("outputs", []) for c in results.notebook.cells])
    result["memory_error"] = "MemoryError" in outputs
    result["dead_kernel"] = "DeadKernelError" in outputs
    return result


def main() -> None:
    spec_path = Path(sys.argv[1])
    spec = json.loads(spec_path.read_text(encoding="utf-8"))
    if sys.flags.isolated:
        stdlib = os.path.dirname(os.__file__)
        at = next((i + 1 for i, e in enumerate(sys.path) if e == stdlib), len(sys.path))
        sys.path[at:at] = [e for e in spec.get("sys_path", []) if e not in sys.path]
    fd = spec["result_fd"]
    os.set_inheritable(fd, False)  # the kernel and whatever it starts never get the pipe
    private = spec_path.parent
    if spec["mode"] == "namespaces":
        sandbox.enter(str(private), set(spec["readonly"]), tuple(spec["protected"]))
        here = Path(sandbox.INSIDE)
    else:
        here = private / "work"
    sandbox.not_dumpable()
    sandbox.limit(spec["memory"], spec["cpu"])
    os.environ.update(spec["env"])
    os.environ["HOME"] = str(here / "home")
    (here / "home").mkdir(exist_ok=True)
    try:
        result = (grade if spec["task"] == "grade" else recheck)(spec, here)
    except MemoryError:
        result = {"error": "memory"}
    except BaseException as exc:  # noqa: BLE001  (anything the submission provoked)
        result = {"error": f"child: {exc!r}"[:500]}
    with os.fdopen(fd, "w", encoding="utf-8") as out:
        json.dump(result, out)
    sys.stdout.flush()
    os._exit(0)  # now; nothing the submission registered at exit runs


if __name__ == "__main__":
    main()
