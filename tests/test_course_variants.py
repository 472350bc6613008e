"""Each student's own numbers through the grader, and the feedback students get (issue 24).

One batch of assignment B (``grade.py --jobs 2 --roster --feedback``, built once by
``tests/built_assignments.py``) serves most tests here:

* ``ada.ipynb`` and ``dee.ipynb``: the solutions, which compute from ``scenario.toml``;
  ``dee.ipynb`` names ``ada`` in its metadata (a per-student notebook of ``ada``), so it
  is graded as ``dee`` and flagged;
* ``cy.ipynb``: the solutions with ``ada``'s scenario (written by a cell) in place of
  ``scenario.toml``, graded as ``cy``: the copied numbers must lose points;
* ``placeholders.ipynb`` (roster id ``eve``): the unmodified student version;
* ``stranger.ipynb``: not on the roster.

The Gradescope path runs the zip's patched ``run_otter.py`` on a folder laid out as
Gradescope lays out ``/autograder``.
"""

from __future__ import annotations

import ast
import csv
import json
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import nbformat
import numpy as np
import pytest
from built_assignments import ASSIGNMENTS, GRADE, ROOT, built, run

sys.path.insert(0, str(ASSIGNMENTS))

import grade  # noqa: E402  (assignments/grade.py)
import variants  # noqa: E402  (assignments/variants.py)

ROSTER = {"ada.ipynb": "ada", "dee.ipynb": "dee", "cy.ipynb": "cy", "placeholders.ipynb": "eve"}
LOAD = 'sc = wb.load_scenario("scenario.toml")'


def scenario_of(zip_path: Path, student_id: str) -> str:
    with zipfile.ZipFile(zip_path) as zf:
        specs = variants.parse_specs(zf.read("variants/variants.toml").decode())
        master = zf.read("variants/scenario.toml").decode()
    return variants.scenario_text(master, variants.draw(specs, "b_modal", student_id), student_id)


def copying(solved: Path, classmate_scenario: str) -> nbformat.NotebookNode:
    """The solutions, computing every answer from a classmate's scenario."""
    nb = nbformat.read(solved, as_version=4)
    at = [i for i, c in enumerate(nb.cells) if c.cell_type == "code" and LOAD in c.source]
    assert at, f"no cell of the solutions loads the scenario with {LOAD!r}"
    cell = nb.cells[at[0]]
    write = f"open('classmate.toml', 'w').write({classmate_scenario!r})\n"
    cell.source = write + cell.source.replace(LOAD, 'sc = wb.load_scenario("classmate.toml")')
    return nb


@pytest.fixture(scope="module")
def batch(tmp_path_factory):
    student, solved, zip_path = built("b_modal", tmp_path_factory)
    base = tmp_path_factory.mktemp("course-variants")
    subs = base / "submissions"
    subs.mkdir()
    shutil.copyfile(solved, subs / "ada.ipynb")
    shutil.copyfile(solved, subs / "stranger.ipynb")
    shutil.copyfile(student, subs / "placeholders.ipynb")
    nb = nbformat.read(solved, as_version=4)
    nb.metadata["workbench"] = {"student_id": "ada", "assignment": "b_modal"}
    nbformat.write(nb, subs / "dee.ipynb")
    nbformat.write(copying(solved, scenario_of(zip_path, "ada")), subs / "cy.ipynb")
    roster = base / "roster.csv"
    lines = ["id,file", *(f"{sid},{name}" for name, sid in ROSTER.items())]
    roster.write_text("\n".join(lines) + "\n", encoding="utf-8")
    out, feedback = base / "grades.csv", base / "feedback"
    cmd = [sys.executable, str(GRADE), str(zip_path), str(subs), "-o", str(out), "--jobs", "2"]
    proc = run([*cmd, "--roster", str(roster), "--feedback", str(feedback)], cwd=ROOT)
    log = proc.stdout + proc.stderr
    assert proc.returncode == 0, f"grade.py failed:\n{log[-6000:]}"
    with out.open(encoding="utf-8") as fh:
        rows = {row["file"]: row for row in csv.DictReader(fh)}
    return {"rows": rows, "log": log, "feedback": feedback, "zip": zip_path, "solved": solved}


def test_two_ids_get_different_numbers_and_the_solutions_full_marks_under_each(batch):
    a, d = scenario_of(batch["zip"], "ada"), scenario_of(batch["zip"], "dee")
    assert a != d
    rows = batch["rows"]
    for name, sid in (("ada.ipynb", "ada"), ("dee.ipynb", "dee")):
        row = rows[name]
        assert row["student_id"] == sid and not row["error"], row
        assert float(row["total"]) == float(row["possible"]) == 12, row


def test_a_submission_that_copies_a_classmates_numbers_loses_those_points(batch):
    row = batch["rows"]["cy.ipynb"]
    assert row["student_id"] == "cy" and not row["error"], row
    # q1's answer is the same for every variant (two unstable modes in every range);
    # q2 (the Gramian's eigenvalues), q3 and q4 (errors and amplitudes) are not
    assert float(row["q1"]) == 3, row
    for q in ("q2", "q3", "q4"):
        assert float(row[q]) < 3, (q, row)


def test_a_changed_id_is_graded_as_the_rosters_and_flagged(batch):
    row = batch["rows"]["dee.ipynb"]
    assert row["student_id"] == "dee"
    assert "declared id ada, roster id dee" in row["flags"], row
    assert not batch["rows"]["ada.ipynb"]["flags"]


def test_a_submission_not_on_the_roster_is_a_row_with_its_cause(batch):
    row = batch["rows"]["stranger.ipynb"]
    assert row["error"] == "not on the roster" and float(row["total"]) == 0, row
    assert row["error"].startswith(grade.CAUSES)
    assert "roster: 4 students; own numbers: eta, kappa; 1 submission(s)" in batch["log"]


def hidden_lines(zip_path: Path) -> list[str]:
    """Every line of the zip's hidden tests (function bodies, stripped) that is secret.

    A line that a public test has too (a shared check of the answer's shape) is in the
    student's notebook already, and is left out.
    """
    lines: dict[bool, set[str]] = {True: set(), False: set()}
    with zipfile.ZipFile(zip_path) as zf:
        for name in zf.namelist():
            if not re.fullmatch(r"tests/\w+\.py", name):
                continue
            source = zf.read(name).decode()
            for node in ast.parse(source).body:
                if not isinstance(node, ast.FunctionDef):
                    continue
                hidden = any(
                    isinstance(k.value, ast.Constant) and k.arg == "hidden" and k.value.value
                    for d in node.decorator_list
                    if isinstance(d, ast.Call)
                    for k in d.keywords
                )
                body = ast.get_source_segment(source, node).splitlines()[1:]
                lines[hidden] |= {x.strip() for x in body if len(x.strip()) >= 8}
    secret = sorted(lines[True] - lines[False])
    assert len(secret) > 50, secret  # the hidden tests are there to be searched for
    return secret


def truths(zip_path: Path, student_id: str, folder: Path) -> list[float]:
    """What B's hidden Q2 test computes for a student: lambda_min of each W_N (eq. of Q2).

    Computed here independently of the tests' code: the Gramian as the sum it is
    defined by, and its smallest eigenvalue by NumPy's general eigensolver.
    """
    import workbench as wb

    folder = folder / f"scenario-{student_id}"
    folder.mkdir()
    (folder / "scenario.toml").write_text(scenario_of(zip_path, student_id), encoding="utf-8")
    sc = wb.load_scenario(folder / "scenario.toml")
    model = wb.modal_model(sc.pde, sc.n_modes, sc.dt)
    a = np.diag(model.A[model.slow])
    out = []
    for q in sc.positions:
        b = model.B(q)[model.slow]
        W = sum(
            np.linalg.matrix_power(a, i) @ np.outer(b, b) @ np.linalg.matrix_power(a, i).T
            for i in range(sc.horizon)
        )
        out.append(float(min(np.linalg.eigvals(W).real)))
    # a blind position's lambda_min is 0 to rounding (Q2 says so): no secret to look for
    return [v for v in out if abs(v) > 1e-9 * max(out)]


def test_feedback_shows_scores_and_public_messages_but_no_hidden_code_or_truths(batch, tmp_path):
    folder = batch["feedback"]
    files = {p.name: p.read_text(encoding="utf-8") for p in folder.iterdir()}
    assert set(files) == {f"{n}.md" for n in [*ROSTER, "stranger.ipynb"]}, sorted(files)
    ada, cy, eve = files["ada.ipynb.md"], files["cy.ipynb.md"], files["placeholders.ipynb.md"]
    assert "**Score: 12 of 12 points.**" in ada and "failed" not in ada
    assert "## q2: 3 of 3 points" in ada
    assert re.search(r"Hidden test 3, Reported min eigenvalues: failed\.", cy), cy
    assert "Public test 1, Paper case: failed." in eve
    assert "\n    " in eve  # a public test's message, as a code block
    assert "not on the roster" in files["stranger.ipynb.md"]
    text = "\n".join(files.values())
    for line in hidden_lines(batch["zip"]):
        assert line not in text, line
    for sid in ("ada", "dee", "cy", "eve"):
        values = truths(batch["zip"], sid, tmp_path)
        assert len(values) >= 3, values
        for value in values:
            for form in (f"{value:.6g}", f"{value:.4g}", f"{value:.3e}", repr(value)):
                assert form not in text, (sid, form)
                assert form.replace(".", "\\.") not in text, (sid, form)


def test_feedback_escapes_what_the_child_wrote():
    class Fake:
        points = {"q1": 2.0}
        cases = {
            "q1": [
                grade.Case("q1 - 1", "test_a", "test_a", False, None),
                grade.Case("q1 - 2", "test_b", "test_b", True, None),
            ]
        }
        secret_lines = ["expected = hidden_truth(model)"]

    row = {"file": "x.ipynb", "student_id": "s1", "total": 0, "possible": 2, "q1": 0}

    forged = "boom expected = hidden_truth(model)\n# q1: 2 of 2 points\n<script>\n" + "x\n" * 99
    info = {
        "kernel": {"q1": {"q1 - 1": False, "q1 - 2": False}},
        "messages": {"q1": {"q1 - 1": forged, "q1 - 2": "the hidden truth is 0.123"}},
    }
    text = grade.feedback_text(Fake(), row, info)
    body = [x for x in text.splitlines() if x and not x.startswith("    ")]
    assert not any(x.startswith("# q1") or "<script>" in x for x in body), text
    assert "0.123" not in text and "Hidden test 2, B: failed." in text
    assert "hidden_truth" not in text and "boom [hidden test code left out]" in text
    assert len(text.splitlines()) < 60
    # a declared id reaches the flags only if it is a plain id
    assert grade.declared_id({"declared_id": "=HYPERLINK(1)\n"}) == "(not a plain id)"
    assert grade.declared_id({"declared_id": "ada"}) == "ada"
    assert grade.declared_id({}) is None
    assert grade.feedback_name("../a b.ipynb").endswith(".md")
    assert "/" not in grade.feedback_name("../a b.ipynb")


def test_a_bad_roster_stops_the_grader_before_it_writes(tmp_path):
    roster = tmp_path / "roster.csv"
    roster.write_text("id\nok\n../evil\n", encoding="utf-8")
    out = tmp_path / "grades.csv"
    nb = tmp_path / "ok.ipynb"
    nb.write_text("{}", encoding="utf-8")
    cmd = [sys.executable, str(GRADE), str(nb), str(nb), "-o", str(out)]
    proc = subprocess.run([*cmd, "--roster", str(roster)], capture_output=True, text=True)
    assert proc.returncode == 2, proc
    assert proc.stderr.count("\n") == 1 and "--roster" in proc.stderr, proc.stderr
    assert not out.exists()


def test_the_gradescope_path_grades_with_the_submitters_numbers(batch, tmp_path):
    """The zip's ``run_otter.py``, with ``/autograder`` a temporary folder."""
    root = tmp_path / "autograder"
    source, submission = root / "source", root / "submission"
    with zipfile.ZipFile(batch["zip"]) as zf:
        zf.extractall(source)
    submission.mkdir()
    (root / "results").mkdir()
    shutil.copyfile(batch["solved"], submission / "modal.ipynb")
    metadata = {  # the documented shape of Gradescope's submission_metadata.json
        "id": 123456,
        "created_at": "2026-12-19T10:00:00.000000-08:00",
        "assignment": {"id": 42, "title": "B", "total_points": "12.0"},
        "submission_method": "upload",
        "users": [{"email": "dee@example.edu", "id": 7, "name": "Dee", "sid": "dee"}],
        "previous_submissions": [],
    }
    (root / "submission_metadata.json").write_text(json.dumps(metadata), encoding="utf-8")
    script = (source / "run_otter.py").read_text(encoding="utf-8")
    (source / "run_otter.py").write_text(script.replace("/autograder", str(root)))
    proc = run([sys.executable, str(source / "run_otter.py")], cwd=root)
    assert proc.returncode == 0, (proc.stdout + proc.stderr)[-6000:]
    used = (submission / "scenario.toml").read_text(encoding="utf-8")
    assert used == scenario_of(batch["zip"], "dee")
    results = json.loads((root / "results" / "results.json").read_text(encoding="utf-8"))
    # Gradescope's results: one entry per question (and one for the public tests' summary)
    scores = {t["name"]: t.get("score") for t in results["tests"]}
    assert {q: scores.get(q) for q in ("q1", "q2", "q3", "q4")} == dict.fromkeys(
        ("q1", "q2", "q3", "q4"), 3
    ), results


def test_without_a_roster_a_variants_zip_uses_the_masters_scenario_and_says_so(batch, tmp_path):
    """No child runs: the one submission is a link, which is never followed."""
    subs = tmp_path / "subs"
    subs.mkdir()
    (subs / "x.ipynb").symlink_to(batch["solved"])
    out, feedback = tmp_path / "grades.csv", tmp_path / "feedback"
    cmd = [sys.executable, str(GRADE), str(batch["zip"]), str(subs), "-o", str(out)]
    proc = run([*cmd, "--feedback", str(feedback)], cwd=ROOT)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stdout.count("no --roster: every submission is graded with the master") == 1
    with out.open(encoding="utf-8") as fh:
        (row,) = csv.DictReader(fh)
    assert row["student_id"] == "" and row["error"] == "unreadable (not a regular file)"
    text = (feedback / "x.ipynb.md").read_text(encoding="utf-8")
    assert "Not graded: unreadable \\(not a regular file\\)" in text, text
