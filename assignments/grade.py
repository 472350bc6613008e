"""Grade a folder of submissions locally, without Docker, and write a grade table.

    python assignments/grade.py AUTOGRADER_ZIP SUBMISSIONS [-o grades.csv]

``AUTOGRADER_ZIP`` is the zip file that ``otter assign`` wrote into ``<dist>/autograder/``.
``SUBMISSIONS`` is a folder of submitted notebooks (``*.ipynb``, or the ``*.zip`` files of
otter's export cell) or a single one. Each submission is graded by otter's own
non-containerized grader, :func:`otter.api.grade_submission` (the Python side of
``otter run``), which executes the notebook in a fresh kernel of *this* Python
environment and then runs the public and hidden tests. The table has one row per
submission: the file name, the score of each question, the total and the points
possible, in the layout of ``otter grade``'s ``final_grades.csv``.

Without Docker nothing isolates a submission from your machine: the students' code runs
with your user's rights. Grade in a throwaway account or container if that matters.
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path


def grade_folder(autograder: Path, submissions: Path) -> list[dict]:
    """Grade every submission in ``submissions``; one dict of scores per submission."""
    from otter.api import grade_submission

    if submissions.is_dir():
        paths = sorted(p for p in submissions.iterdir() if p.suffix in (".ipynb", ".zip"))
    else:
        paths = [submissions]
    if not paths:
        raise SystemExit(f"no .ipynb or .zip submissions in {submissions}")
    rows = []
    for path in paths:
        print(f"grading {path.name} ...", file=sys.stderr, flush=True)
        results = grade_submission(str(path), str(autograder), quiet=True)
        row = {"file": path.name}
        for name in sorted(results.results):
            row[name] = results.get_score(name)
        row["total"] = results.total
        row["possible"] = results.possible
        if results.catastrophic_error is not None:
            row["error"] = repr(results.catastrophic_error)
        rows.append(row)
    return rows


def write_csv(rows: list[dict], out: Path) -> None:
    columns = ["file"]
    for row in rows:
        columns += [k for k in row if k not in columns]
    with out.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.DictWriter(fh, fieldnames=columns)
        writer.writeheader()
        writer.writerows(rows)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("autograder", type=Path, help="the autograder zip from otter assign")
    parser.add_argument("submissions", type=Path, help="a folder of submissions, or one file")
    parser.add_argument("-o", "--output", type=Path, default=Path("grades.csv"))
    args = parser.parse_args(argv)
    if not args.autograder.is_file():
        parser.error(f"autograder zip {args.autograder} does not exist")
    rows = grade_folder(args.autograder, args.submissions)
    write_csv(rows, args.output)
    for row in rows:
        print(f"{row['file']}: {row['total']:g} / {row['possible']:g}")
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
