"""Outputs that are whole or absent: atomic writes, a run lock and a manifest.

Every file of the workbench is written to a temporary name in its final folder and
renamed into place (:func:`atomic_write_bytes`, :func:`atomic_write_text`,
:func:`save_figure`): ``os.replace`` is atomic on POSIX, so a reader sees the old file or
the new one, never a truncated one.

A run of the main job writes several files that belong together. :class:`RunFolder`
makes them appear together:

1. :meth:`RunFolder.open` checks the folder (not empty-named, not a file, writable),
   takes an exclusive lock (``fcntl.flock`` on ``DIR/.workbench.lock``; a second run
   into the same folder is refused with a clear message) and creates a hidden staging
   folder ``DIR/.staging-<pid>``. The lock file is removed when the run ends (while it
   is still locked: a run that opened it meanwhile sees that it is gone and locks the
   one there then), so no lock file stays behind.
2. Every file is rendered into the staging folder.
3. :meth:`RunFolder.commit` writes the marker ``DIR/INCOMPLETE``, removes the files of
   the previous run (those its ``summary.json`` lists), renames the staged files into
   place with the summary last, and removes the marker. SIGINT and SIGTERM are blocked
   while it does so.

An interrupted run therefore leaves the folder as it was (the staging folder is removed
on the way out), or, if it was killed in the middle of the commit, marked by
``INCOMPLETE``; never a truncated figure next to the files of an older run.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import hashlib
import io
import os
import shutil
import signal
import tempfile
from collections.abc import Callable
from pathlib import Path

#: Name of the lock file inside an output folder; it exists only while a run holds it.
LOCK_NAME = ".workbench.lock"
#: How often a run re-takes a lock file that its holder removed meanwhile.
LOCK_ATTEMPTS = 100
#: Marker present in an output folder while a run commits its files.
INCOMPLETE_NAME = "INCOMPLETE"
#: The summary that lists a run's files; written last.
MANIFEST_NAME = "summary.json"


#: Causes of a refused write that are the machine's, not the workbench's: a full disk, a
#: quota, a read-only file system, a file too large, an I/O error, a permission. The
#: command line reports them in one line naming the folder, with exit code 1.
DISK_ERRORS = frozenset(
    {errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EFBIG, errno.EIO, errno.EACCES, errno.EPERM}
)


class OutputError(ValueError):
    """The output folder cannot be used: empty name, a file, not writable, or locked."""


def atomic_write(path: str | Path, write: Callable[[str], object]) -> Path:
    """Write ``path`` whole or not at all: ``write(tmp)`` on a temporary name beside it.

    The temporary file (in the same folder, so that the rename is atomic) is synced to
    disk, given mode 0644 and renamed over ``path``; on any failure it is removed and
    ``path`` is left as it was. An :class:`OSError` (a full disk, say) names ``path`` in
    its ``filename`` when the system call did not. The process's umask is never read or
    changed.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        write(tmp)
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException as err:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        if isinstance(err, OSError) and err.filename is None and err.errno is not None:
            raise OSError(err.errno, err.strerror, str(path)) from err
        raise
    return path


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """:func:`atomic_write` of ``data``."""
    return atomic_write(path, lambda tmp: Path(tmp).write_bytes(data))


def atomic_write_text(path: str | Path, text: str) -> Path:
    """:func:`atomic_write_bytes` of ``text`` encoded as UTF-8."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def figure_bytes(fig, fmt: str = "png", **savefig_kwargs) -> bytes:
    """Render a Matplotlib figure in memory, in format ``fmt``, and close it."""
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, **savefig_kwargs)
    plt.close(fig)
    return buf.getvalue()


def save_figure(fig, path: str | Path, **savefig_kwargs) -> Path:
    """Render a Matplotlib figure in memory, then write it atomically to ``path``.

    The format follows the suffix of ``path`` (e.g. ``.png``). The figure is closed.
    """
    path = Path(path)
    data = figure_bytes(fig, path.suffix.lstrip(".") or "png", **savefig_kwargs)
    return atomic_write_bytes(path, data)


def sha256(path: str | Path) -> str:
    """The SHA-256 hex digest of a file."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def check_output_folder(out: str | Path, flag: str = "--out") -> Path:
    """Return ``out`` as a Path if a run can write into it, else raise :class:`OutputError`.

    The name must not be empty, an existing path must be a folder, and the folder (or
    the nearest existing parent, if it does not exist yet) must accept a new file, which
    is checked by creating and removing one.
    """
    if out is None or not str(out).strip():
        raise OutputError(f"{flag} must name a folder, got an empty name")
    path = Path(out)
    if path.exists() and not path.is_dir():
        raise OutputError(f"{flag} {str(path)!r} is a file, not a folder")
    probe_dir = path
    while not probe_dir.exists():
        probe_dir = probe_dir.parent
    if not probe_dir.is_dir():
        raise OutputError(f"{flag} {str(path)!r}: {str(probe_dir)!r} is a file, not a folder")
    try:
        _probe(probe_dir)
    except OSError as err:
        raise OutputError(
            f"{flag} {str(path)!r}: cannot write into {str(probe_dir)!r} ({err.strerror or err})"
        ) from None
    return path


def check_output_file(path: str | Path, flag: str, out: str | Path | None = None) -> Path:
    """Return ``path`` if a run can write the file there, else raise :class:`OutputError`.

    The name must not be empty or name a folder, and its folder must exist and accept a
    new file (checked by creating and removing one). The file's folder may also be the
    run's output folder ``out``, which the run creates: then ``out`` is checked.
    """
    if path is None or not str(path).strip():
        raise OutputError(f"{flag} must name a file, got an empty name")
    path = Path(path)
    if path.is_dir() or str(path).endswith(os.sep):
        raise OutputError(f"{flag} {str(path)!r} is a folder, not a file")
    folder = path.parent
    if out is not None and folder.resolve() == Path(out).resolve():
        check_output_folder(out, flag)
        return path
    if not folder.exists():
        raise OutputError(f"{flag} {str(path)!r}: the folder {str(folder)!r} does not exist")
    if not folder.is_dir():
        raise OutputError(f"{flag} {str(path)!r}: {str(folder)!r} is a file, not a folder")
    try:
        _probe(folder)
    except OSError as err:
        raise OutputError(
            f"{flag} {str(path)!r}: cannot write into {str(folder)!r} ({err.strerror or err})"
        ) from None
    return path


def _probe(folder: Path) -> None:
    """Create and remove a file in ``folder``; raises OSError if that is not possible."""
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=".workbench-probe-")
    os.close(fd)
    os.unlink(tmp)


@contextlib.contextmanager
def signals_blocked():
    """Hold SIGINT and SIGTERM until the block ends (they are delivered afterwards)."""
    mask = {signal.SIGINT, signal.SIGTERM}
    old = signal.pthread_sigmask(signal.SIG_BLOCK, mask)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


class RunFolder:
    """A locked output folder whose files appear together; see the module docstring.

    Use it as a context manager::

        with RunFolder(out) as run:
            save_figure(fig, run.staged("fig.png"))
            run.commit(manifest_writer)

    Leaving the block without :meth:`commit` (an exception, SIGINT) removes the staging
    folder and leaves ``out`` as it was.
    """

    def __init__(self, out: str | Path, flag: str = "--out") -> None:
        self.out = check_output_folder(out, flag)
        self.flag = flag
        self.staging: Path | None = None
        self._lock = None
        self.committed: list[Path] = []

    # -- lock and staging -------------------------------------------------------------
    def open(self) -> RunFolder:
        self.out.mkdir(parents=True, exist_ok=True)
        self._lock = self._take_lock()
        for old in self.out.glob(".staging-*"):  # left by a run that was killed
            shutil.rmtree(old, ignore_errors=True)
        self.staging = Path(tempfile.mkdtemp(dir=self.out, prefix=f".staging-{os.getpid()}-"))
        return self

    def _take_lock(self):
        """Open and lock ``DIR/.workbench.lock``; refuse if another run holds it.

        The run that holds the lock removes the file before it lets go of it (see
        :meth:`close`), so a run that opened the file just before may lock a file that no
        longer has a name: after locking, the file open here must still be the one at
        the lock's path, or the lock is taken again on the file there now.
        """
        path = self.out / LOCK_NAME
        for _ in range(LOCK_ATTEMPTS):
            lock = open(path, "a+")  # noqa: SIM115 (held until close)
            try:
                fcntl.flock(lock.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as err:
                lock.close()
                if err.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                    raise OutputError(
                        f"{self.flag} {str(self.out)!r} is in use by another run (it holds "
                        f"{LOCK_NAME}); wait for it to finish or choose another folder"
                    ) from None
                raise
            if _same_file(lock, path):
                return lock
            lock.close()  # its holder removed it meanwhile: lock the one there now
        raise OutputError(
            f"{self.flag} {str(self.out)!r}: other runs keep taking {LOCK_NAME}; "
            "wait for them to finish or choose another folder"
        )

    def close(self) -> None:
        if self.staging is not None:
            shutil.rmtree(self.staging, ignore_errors=True)
            self.staging = None
        if self._lock is not None:
            # No lock file stays behind: remove it while it is still held, so that no
            # other run can hold it at the same moment; a run that opened it before
            # the removal finds that it is gone once it gets the lock (_take_lock).
            if _same_file(self._lock, self.out / LOCK_NAME):
                with contextlib.suppress(FileNotFoundError):
                    (self.out / LOCK_NAME).unlink()
            fcntl.flock(self._lock.fileno(), fcntl.LOCK_UN)
            self._lock.close()
            self._lock = None

    def __enter__(self) -> RunFolder:
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()

    def staged(self, name: str) -> Path:
        """Where to write the file ``name`` of this run before the commit."""
        if self.staging is None:
            raise RuntimeError("RunFolder is not open")
        if Path(name).name != name or name.startswith("."):
            raise ValueError(f"name must be a plain file name, got {name!r}")
        return self.staging / name

    def staged_files(self) -> list[Path]:
        """The files staged so far, sorted by name."""
        return sorted(p for p in self.staging.iterdir() if p.is_file())

    # -- commit ---------------------------------------------------------------------
    def commit(
        self,
        last: tuple[str, ...] = ("summary.md", MANIFEST_NAME),
        on_commit: Callable[[], None] | None = None,
    ) -> list[Path]:
        """Move every staged file into the folder, the files ``last`` at the end.

        The files of the previous run that this run does not rewrite (read from the old
        ``summary.json``) are removed, so nothing of an older run looks current.
        ``on_commit`` is called once every file is in place, while SIGINT and SIGTERM are
        still blocked (the command line marks its run as done there, so that a signal
        held until then no longer stops it). Returns the final paths in the order they
        were placed.
        """
        names = [p.name for p in self.staged_files()]
        order = [n for n in names if n not in last] + [n for n in last if n in names]
        with signals_blocked():
            marker = self.out / INCOMPLETE_NAME
            atomic_write_text(
                marker,
                "A run of the workbench is placing its files here, or was killed while "
                "doing so: the files in this folder may come from different runs.\n",
            )
            for stale in previous_run_files(self.out):
                if stale not in names:
                    with contextlib.suppress(FileNotFoundError):
                        (self.out / stale).unlink()
            placed = []
            for name in order:
                os.replace(self.staging / name, self.out / name)
                placed.append(self.out / name)
            _fsync_dir(self.out)
            marker.unlink()
            _fsync_dir(self.out)
            self.committed = placed
            if on_commit is not None:
                on_commit()
        return placed


def _same_file(handle, path: Path) -> bool:
    """Whether the open file ``handle`` is the file at ``path`` (which may be gone)."""
    try:
        there = os.stat(path)
    except FileNotFoundError:
        return False
    here = os.fstat(handle.fileno())
    return (here.st_dev, here.st_ino) == (there.st_dev, there.st_ino)


def previous_run_files(out: Path) -> list[str]:
    """Names of the files that the last complete run in ``out`` listed in its summary."""
    import json

    try:
        data = json.loads((out / MANIFEST_NAME).read_text(encoding="utf-8"))
        files = [f["name"] for f in data["run"]["files"]] + [MANIFEST_NAME]
    except (OSError, ValueError, KeyError, TypeError):
        return []
    return [n for n in files if isinstance(n, str) and Path(n).name == n and n != LOCK_NAME]


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def file_entries(paths) -> list[dict]:
    """``[{"name", "bytes", "sha256"}]`` for the files ``paths``."""
    return [{"name": p.name, "bytes": p.stat().st_size, "sha256": sha256(p)} for p in paths]


def manifest_markdown(run: dict | None) -> str:
    """The Markdown section of the summary that lists a run's files and their SHA-256."""
    if not run:
        return ""
    lines = [
        "",
        "## This run",
        "",
        f"Workbench {run['version']}, finished {run['time']}. "
        "The scenario is in summary.json (`scenario`).",
        "",
        "| file | bytes | SHA-256 |",
        "|---|---:|---|",
    ]
    lines += [f"| {f['name']} | {f['bytes']} | `{f['sha256']}` |" for f in run["files"]]
    return "\n".join(lines) + "\n"
