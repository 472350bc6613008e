"""The submissions folder and the grade table against hostile inputs (issue 21).

Only regular files are graded, opened without following links; large files and zips
are refused before they are read whole; any file name is stored and printed escaped;
the ``error`` column holds only the grader's words, and what a child says goes to a
capped per-row log; the grader's memory stays bounded whatever a child writes. Each
check here needs no grading child (they are cheap); ``test_grading.py`` grades.
"""

from __future__ import annotations

import csv
import io
import json
import os
import stat
import struct
import subprocess
import sys
import tracemalloc
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
GRADE = ROOT / "assignments" / "grade.py"
sys.path.insert(0, str(ROOT / "assignments"))

import grade  # noqa: E402
import tamper  # noqa: E402

#: names a file system allows and a table or a terminal may not: each must round-trip
ODD_NAMES = [
    os.fsdecode(b"m\xfcller.ipynb"),  # Latin-1, not UTF-8
    "evil\nzoe.ipynb: 14 \u2215 14.ipynb",  # spoofs a console line (a slash lookalike)
    '=HYPERLINK("x","y").ipynb',
    "+1.ipynb",
    "-1.ipynb",
    "@SUM(A1).ipynb",
    "'quoted.ipynb",
    "back\\slash.ipynb",
    "\x1b[2Jclear.ipynb",
]


def test_only_regular_files_are_read(tmp_path):
    target = tmp_path / "solutions.ipynb"
    target.write_text("{}", encoding="utf-8")
    (tmp_path / "link.ipynb").symlink_to(target)
    (tmp_path / "zero.ipynb").symlink_to("/dev/zero")
    os.mkfifo(tmp_path / "fifo.ipynb")  # a plain open would block forever
    (tmp_path / "folder.ipynb").mkdir()
    odd = ["link.ipynb", "zero.ipynb", "fifo.ipynb", "folder.ipynb"]
    if os.geteuid() == 0:  # a device of its own (mknod needs root)
        os.mknod(tmp_path / "device.ipynb", stat.S_IFCHR | 0o600, os.makedev(1, 5))
        odd.append("device.ipynb")
    for name in odd:
        with pytest.raises(grade.Unreadable, match="^not a regular file$"):
            grade.submission_notebook(tmp_path / name)
    assert grade.submission_notebook(target) == ("solutions.ipynb", b"{}")


def test_a_file_over_the_cap_is_refused_unread(tmp_path):
    big = tmp_path / "big.ipynb"
    with big.open("wb") as fh:  # sparse: no disk, and reading it would take 64 MiB
        fh.truncate(grade.MAX_FILE + 1)
    tracemalloc.start()
    try:
        with pytest.raises(grade.Unreadable, match="larger than 64 MiB"):
            grade.submission_notebook(big)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 1 << 20, peak


def _many_entries_zip(n: int) -> bytes:
    """A valid ZIP64 archive of ``n`` empty stored entries, written without ``zipfile``."""
    local, central = io.BytesIO(), io.BytesIO()
    for i in range(n):
        name = b"f%d" % i
        offset = local.tell()
        local.write(struct.pack("<IHHHHHIIIHH", 0x04034B50, 20, 0, 0, 0, 0, 0, 0, 0, len(name), 0))
        local.write(name)
        central.write(
            struct.pack(
                "<IHHHHHHIIIHHHHHII",
                0x02014B50,
                20,
                20,
                0,
                0,
                0,
                0,
                0,
                0,
                0,
                len(name),
                0,
                0,
                0,
                0,
                0,
                offset,
            )
        )
        central.write(name)
    cd_at, cd = local.tell(), central.getvalue()
    z64_at = cd_at + len(cd)
    z64 = struct.pack("<IQHHIIQQQQ", 0x06064B50, 44, 45, 45, 0, 0, n, n, len(cd), cd_at)
    locator = struct.pack("<IIQI", 0x07064B50, 0, z64_at, 1)
    end = struct.pack("<IHHHHIIH", 0x06054B50, 0, 0, 0xFFFF, 0xFFFF, 0xFFFFFFFF, 0xFFFFFFFF, 0)
    return local.getvalue() + cd + z64 + locator + end


def test_a_zip_of_400000_entries_is_refused_in_little_memory(tmp_path):
    data = _many_entries_zip(400_000)
    path = tmp_path / "many.zip"
    path.write_bytes(data)
    with zipfile.ZipFile(io.BytesIO(_many_entries_zip(3))) as zf:  # the format is valid
        assert [i.filename for i in zf.infolist()] == ["f0", "f1", "f2"]
    del data
    tracemalloc.start()
    try:
        with pytest.raises(grade.Unreadable, match="more than 1000 entries"):
            grade.submission_notebook(path)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    # the file (36 MB) is read once, and nothing more; zipfile's list of its entries
    # would take about 230 MB
    assert peak < path.stat().st_size + (1 << 20), peak


def _zip(entries: dict[str, bytes], method=zipfile.ZIP_DEFLATED) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", method) as zf:
        for name, data in entries.items():
            zf.writestr(name, data)
    return buf.getvalue()


def test_zips_are_checked_before_extraction_and_their_faults_are_the_submissions(
    tmp_path, monkeypatch
):
    nb = json.dumps({"cells": []}).encode()
    good = tmp_path / "good.zip"
    good.write_bytes(_zip({"hw.ipynb": nb, "hw.pdf": b"%PDF"}))
    assert grade.submission_notebook(good) == ("hw.ipynb", nb)
    cases = {
        "deep.zip": (_zip({"/".join("d" * 20) + "/x": b"", "hw.ipynb": nb}), "nested more"),
        "two.zip": (_zip({"a.ipynb": nb, "b.ipynb": nb}), "exactly one notebook"),
        "none.zip": (_zip({"a.txt": b""}), "exactly one notebook"),
        "garbage.zip": (b"PK\x03\x04 not a zip at all", "not a zip"),
    }
    # a corrupt deflate stream: flip bytes in the middle of the compressed notebook
    raw = bytearray(_zip({"hw.ipynb": json.dumps({"cells": ["x" * 5000]}).encode()}))
    start = raw.index(b"hw.ipynb") + len(b"hw.ipynb")
    raw[start + 5 : start + 25] = b"\xff" * 20
    cases["corrupt.zip"] = (bytes(raw), "corrupt zip")
    # more than MAX_ZIP_TOTAL in all, uncompressed (zeros compress to almost nothing)
    monkeypatch.setattr(grade, "MAX_ZIP_TOTAL", 1 << 20)
    zeros = _zip({f"z{i}": bytes(1 << 19) for i in range(3)} | {"hw.ipynb": nb})
    cases["bomb.zip"] = (zeros, "MiB in all")
    for name, (data, message) in cases.items():
        (tmp_path / name).write_bytes(data)
        with pytest.raises(grade.Unreadable, match=message):
            grade.submission_notebook(tmp_path / name)


def test_deeply_nested_json_is_the_submissions_fault():
    deep = b'{"cells": ' + b"[" * 100_000 + b"]" * 100_000 + b"}"
    assert tamper.suspicious_source(deep) == ["not a readable notebook"]
    cell = {"cell_type": "code", "source": "x = " + "(" * 10_000 + ")" * 10_000}
    tamper.suspicious_source(json.dumps({"cells": [cell]}).encode())  # does not raise


def test_odd_names_are_stored_escaped_and_one_to_one(tmp_path):
    safe = [grade.safe_name(n) for n in ODD_NAMES]
    assert len(set(safe)) == len(safe)
    for text in safe:
        assert text.isprintable() and "\n" not in text
        assert text[0] not in "=+-@", text
    assert grade.safe_name(os.fsdecode(b"m\xfcller.ipynb")) == "m\\xfcller.ipynb"
    assert grade.safe_name("=1+1") == "'=1+1" and grade.safe_name("'=1") == "''=1"
    assert grade.safe_name("a\\xfc") == "a\\\\xfc"  # a real backslash never looks like an escape
    rows = [
        {"file": s, "q1": 0.0, "total": 0.0, "possible": 1.0, "error": "", "isolation": "x"}
        for s in safe
    ]
    out = tmp_path / "grades.csv"
    grade.write_table(rows, out)
    with out.open(newline="", encoding="utf-8") as fh:
        back = list(csv.reader(fh))
    assert sorted(r[0] for r in back[1:]) == sorted(safe)
    assert all(r[0][0] not in "=+-@" for r in back[1:])
    assert sorted(r["file"] for r in grade.read_table(out)) == sorted(safe)


def _grade_folder(tmp_path: Path, folder: Path) -> subprocess.CompletedProcess:
    zip_path = tmp_path / "tiny-autograder.zip"
    with zipfile.ZipFile(zip_path, "w") as zf:
        zf.writestr("otter_config.json", json.dumps({"assignment_name": "tiny"}))
        zf.writestr("tests/q1.py", "name = 'q1'\npoints = 1\n")
    out = tmp_path / "grades.csv"
    cmd = [sys.executable, str(GRADE), str(zip_path), os.fsencode(folder), "-o", str(out)]
    env = dict(os.environ, TMPDIR=str(tmp_path))
    return subprocess.run(cmd, capture_output=True, env=env, timeout=300)


def test_a_folder_of_odd_entries_grades_to_rows_and_resumes(tmp_path):
    """Every entry gets a row naming its cause; none needs a grading child here.

    The odd names are FIFOs, links, folders and files over the cap: all refused before
    a child starts, so this runs the whole command in a few seconds.
    """
    subs = tmp_path / "subs"
    subs.mkdir()
    names = []
    for i, name in enumerate(ODD_NAMES):
        path = os.path.join(os.fsencode(subs), os.fsencode(name))
        kind = i % 3
        if kind == 0:
            os.mkfifo(path)
        elif kind == 1:
            os.symlink(b"/dev/zero", path)
        else:
            os.mkdir(path)
        names.append(name)
    big = subs / "big.ipynb"
    with big.open("wb") as fh:
        fh.truncate(grade.MAX_FILE + 1)
    proc = _grade_folder(tmp_path, subs)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    console = proc.stdout.decode("utf-8")  # the console is UTF-8 and printable
    assert "\x1b" not in console
    assert not any(line.startswith("zoe.ipynb") for line in console.splitlines())
    assert "evil\\nzoe.ipynb" in console
    with (tmp_path / "grades.csv").open(newline="", encoding="utf-8") as fh:
        rows = {r["file"]: r for r in csv.DictReader(fh)}
    assert set(rows) == {grade.safe_name(n) for n in names} | {"big.ipynb"}
    for name in names:
        row = rows[grade.safe_name(name)]
        assert row["error"] == "unreadable (not a regular file)", row
        assert row["total"] == "0.0"
        assert grade.safe_name(name) in console
    assert rows["big.ipynb"]["error"] == "unreadable (larger than 64 MiB)"
    # a second run finds every row and grades nothing
    again = _grade_folder(tmp_path, subs)
    assert again.returncode == 0 and b"to go" in again.stdout, again.stdout
    assert f"{len(names) + 1} graded, 0 to go".encode() in again.stdout


def test_error_holds_only_the_graders_words_and_the_child_s_go_to_a_capped_log(tmp_path):
    """A forged error of the child: the row says ``died``; the log has it, escaped."""

    class Fake:
        points = {"q1": 2.0}
        assignment = "tiny"

    g = grade.Grader.__new__(grade.Grader)
    g.ag, g.mode, g.cpu_fair, g.logs = Fake(), "process", True, tmp_path / "grades.csv.logs"
    g.args = type("Args", (), {"no_recheck": False, "timeout": 600, "jobs": 2})()
    forged = "\x1b[2J\nzoe.ipynb: 14 / 14\n=HYPERLINK(1) " + "x" * 100_000
    answers = {"grade": ({"error": forged}, None)}

    def run_child(task, fill, extra, notes=None):
        work = tmp_path / task / "work"
        work.mkdir(parents=True, exist_ok=True)
        notes.append("--- the end of the grade child's output ---\n" + "y\x07" * 100_000)
        return (*answers[task], work)

    g.run_child = run_child
    nb = tmp_path / "mallory.ipynb"
    nb.write_text(json.dumps({"cells": []}), encoding="utf-8")
    row = g.grade(nb)
    assert row["error"] == "died" and row["total"] == 0, row
    log = g.logs / Path(row["log"]).name
    text = log.read_bytes()
    assert len(text) <= grade.MAX_LOG
    assert b"\x1b" not in text and b"\x07" not in text and b"\\x1b[2J" in text
    assert text.startswith(b"file: mallory.ipynb\n")
    assert "14 / 14" not in grade.describe(row)
    # every cause the grader writes is of the closed set
    for cause in ("timeout", "memory", "died", "tampered", "wrong assignment"):
        assert cause.startswith(grade.CAUSES)


def test_a_child_log_of_1_gib_is_read_from_its_end_only(tmp_path):
    log = tmp_path / "child.log"
    with log.open("wb") as fh:  # sparse: 1 GiB long, no disk
        fh.truncate(1 << 30)
        fh.seek((1 << 30) - 10)
        fh.write(b"MemoryErr\n")
    tracemalloc.start()
    try:
        tail = grade.log_tail(log)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert len(tail) == grade.MAX_LOG and tail.endswith(b"MemoryErr\n")
    assert peak < 4 * grade.MAX_LOG, peak
