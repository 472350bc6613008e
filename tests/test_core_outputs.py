"""Outputs are whole or absent: atomic writes, the run lock, staging and the commit."""

from __future__ import annotations

import json
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pytest  # noqa: E402

from workbench.core import outputs  # noqa: E402
from workbench.core.outputs import (  # noqa: E402
    INCOMPLETE_NAME,
    OutputError,
    RunFolder,
    atomic_write_bytes,
    atomic_write_text,
    check_output_folder,
    save_figure,
    sha256,
)


def test_atomic_write_renames_a_temporary_file_from_the_same_folder(tmp_path, monkeypatch):
    calls = []
    real = os.replace
    monkeypatch.setattr(outputs.os, "replace", lambda a, b: (calls.append((a, b)), real(a, b)))
    path = atomic_write_text(tmp_path / "a.txt", "hello")
    assert path.read_text() == "hello"
    ((src, dst),) = calls
    assert os.path.dirname(src) == str(tmp_path) and dst == tmp_path / "a.txt"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt"]


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path, monkeypatch):
    path = atomic_write_text(tmp_path / "a.txt", "old")

    def broken(a, b):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(outputs.os, "replace", broken)
    with pytest.raises(OSError):
        atomic_write_bytes(path, b"new")
    assert path.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt"]


def test_save_figure_writes_a_whole_png(tmp_path):
    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    path = save_figure(fig, tmp_path / "f.png", dpi=50)
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data.endswith(b"IEND\xaeB`\x82")
    assert len(sha256(path)) == 64


@pytest.mark.parametrize("out", ["", "   "])
def test_an_empty_folder_name_is_refused(out):
    with pytest.raises(OutputError, match="--out must name a folder"):
        check_output_folder(out)


def test_a_file_is_not_a_folder(tmp_path):
    (tmp_path / "f").write_text("x")
    with pytest.raises(OutputError, match="is a file"):
        check_output_folder(tmp_path / "f")
    with pytest.raises(OutputError, match="is a file"):
        check_output_folder(tmp_path / "f" / "sub")


def test_an_unwritable_folder_is_refused(tmp_path, monkeypatch):
    # As root chmod does not stop a write, so the probe is made to fail as it would.
    def denied(folder):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(outputs, "_probe", denied)
    with pytest.raises(OutputError, match="cannot write into"):
        check_output_folder(tmp_path)


@pytest.mark.skipif(os.geteuid() == 0, reason="root can write into a read-only folder")
def test_a_read_only_folder_is_refused(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        with pytest.raises(OutputError, match="cannot write into"):
            check_output_folder(ro)
    finally:
        ro.chmod(0o755)


def _stage(run, files):
    for name, text in files.items():
        atomic_write_text(run.staged(name), text)


def _manifest(run, names):
    entries = outputs.file_entries([run.staged(n) for n in names])
    atomic_write_text(run.staged("summary.json"), json.dumps({"run": {"files": entries}}))


def test_commit_places_every_file_and_removes_the_previous_runs_leftovers(tmp_path):
    out = tmp_path / "out"
    with RunFolder(out) as run:
        _stage(run, {"a.png": "A1", "old_only.png": "O"})
        _manifest(run, ["a.png", "old_only.png"])
        run.commit()
    (out / "notes.txt").write_text("the user's own file")
    with RunFolder(out) as run:
        _stage(run, {"a.png": "A2", "b.png": "B2"})
        _manifest(run, ["a.png", "b.png"])
        placed = run.commit()
    assert [p.name for p in placed][-1] == "summary.json"  # the summary comes last
    names = sorted(p.name for p in out.iterdir())
    assert names == ["a.png", "b.png", "notes.txt", "summary.json"]  # no lock left behind
    assert (out / "a.png").read_text() == "A2"
    listed = json.loads((out / "summary.json").read_text())["run"]["files"]
    assert {f["name"]: f["sha256"] for f in listed} == {
        n: sha256(out / n) for n in ("a.png", "b.png")
    }


def test_an_aborted_run_leaves_the_folder_as_it_was(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "a.png").write_text("old")
    before = {p.name: p.read_text() for p in out.iterdir()}
    with pytest.raises(KeyboardInterrupt), RunFolder(out) as run:
        _stage(run, {"a.png": "new"})
        raise KeyboardInterrupt
    after = {p.name: p.read_text() for p in out.iterdir()}
    assert after == before  # and no lock file left


def test_a_commit_that_dies_midway_leaves_the_folder_marked_incomplete(tmp_path, monkeypatch):
    out = tmp_path / "out"
    real, count = os.replace, []

    def dies_on_the_second_file(a, b):
        if str(a).startswith(str(out / ".staging")):
            count.append(a)
            if len(count) == 2:
                raise OSError(5, "I/O error")
        return real(a, b)

    with RunFolder(out) as run:
        _stage(run, {"a.png": "A", "b.png": "B"})
        _manifest(run, ["a.png", "b.png"])
        monkeypatch.setattr(outputs.os, "replace", dies_on_the_second_file)
        with pytest.raises(OSError):
            run.commit()
    assert (out / INCOMPLETE_NAME).exists()
    assert not (out / "summary.json").exists()


def test_a_second_run_into_the_same_folder_is_refused_while_the_first_holds_it(tmp_path):
    out = tmp_path / "out"
    with RunFolder(out):
        with pytest.raises(OutputError, match="in use by another run"):
            RunFolder(out).open()
    with RunFolder(out):  # free again once the first is done
        pass


# -- every path checked first; a full disk names the file (issue 21) ---------------------


def test_a_file_to_write_is_checked_before_the_run(tmp_path):
    from workbench.core.outputs import check_output_file

    assert check_output_file(tmp_path / "s.toml", "--save-scenario") == tmp_path / "s.toml"
    # inside the output folder that the run creates: that folder is what is checked
    out = tmp_path / "new"
    assert check_output_file(out / "s.toml", "--save-scenario", out=out) == out / "s.toml"
    (tmp_path / "file").write_text("x")
    for path, expected in [
        ("/nonexistent/x.toml", "'/nonexistent' does not exist"),
        (tmp_path, "is a folder"),
        (tmp_path / "file" / "s.toml", "is a file, not a folder"),
        ("", "must name a file"),
    ]:
        with pytest.raises(OutputError, match=expected):
            check_output_file(path, "--save-scenario")


def test_a_full_disk_during_a_write_names_the_file_and_leaves_no_temporary(tmp_path, monkeypatch):
    import errno

    def full(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))  # write(2)/fsync(2): no name

    monkeypatch.setattr(outputs.os, "fsync", full)
    with pytest.raises(OSError) as info:
        atomic_write_text(tmp_path / "a.txt", "x")
    assert info.value.errno == errno.ENOSPC and info.value.filename == str(tmp_path / "a.txt")
    assert list(tmp_path.iterdir()) == []


def test_the_commit_calls_back_once_every_file_is_placed_with_signals_still_held(tmp_path):
    import signal

    seen = []

    def on_commit():
        held = signal.pthread_sigmask(signal.SIG_BLOCK, [])
        placed = sorted(n for n in os.listdir(out) if not n.startswith(".staging-"))
        seen.append(({signal.SIGINT, signal.SIGTERM} <= held, placed))

    out = tmp_path / "o"
    with RunFolder(out) as run:
        atomic_write_text(run.staged("a.txt"), "a")
        atomic_write_text(run.staged("summary.json"), "{}")
        run.commit(on_commit=on_commit)
    assert seen == [(True, [".workbench.lock", "a.txt", "summary.json"])]


def test_no_lock_file_stays_and_a_held_folder_is_still_refused(tmp_path):
    out = tmp_path / "o"
    with RunFolder(out):
        assert (out / outputs.LOCK_NAME).exists()
        with pytest.raises(outputs.OutputError, match="in use by another run"):
            RunFolder(out).open()
    assert list(out.iterdir()) == []
    with RunFolder(out):  # the next run takes the folder again
        with pytest.raises(outputs.OutputError, match="in use by another run"):
            RunFolder(out).open()
    assert list(out.iterdir()) == []


def test_a_run_that_opened_the_lock_before_its_removal_takes_the_new_one(tmp_path, monkeypatch):
    """The race of removing a lock file: B opens it, A removes it and lets go, B locks it.

    B then holds a lock on a file without a name, which a third run C would not see: B
    must notice and lock the file at the lock's path instead, so that C is refused.
    """
    import fcntl

    out = tmp_path / "o"
    first = RunFolder(out).open()
    path = out / outputs.LOCK_NAME
    stale = open(path, "a+")  # noqa: SIM115 - B opened the file while A held it
    calls = []

    def open_as_a_ends(name, *args, **kwargs):
        calls.append(name)
        if len(calls) == 1:
            first.close()  # A ends between B's open and B's lock
            return stale
        return open(name, *args, **kwargs)

    monkeypatch.setattr(outputs, "open", open_as_a_ends, raising=False)
    run = RunFolder(out).open()
    monkeypatch.undo()
    assert len(calls) == 2 and stale.closed  # B dropped the nameless file, took the new
    held, there = os.fstat(run._lock.fileno()), os.stat(path)
    assert (held.st_dev, held.st_ino) == (there.st_dev, there.st_ino)
    with open(path) as third, pytest.raises(BlockingIOError):  # C cannot lock it
        fcntl.flock(third.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    run.close()
    assert not path.exists()
