"""Run one grading step of one submission in a sandbox: a child process with limits.

The grader (``grade.py``) starts every child with :func:`command`. What the child gets
depends on what the operating system allows; :func:`probe` finds out once per batch and
returns one of

``"namespaces"``
    Linux user, mount, PID, network, IPC and UTS namespaces (``unshare`` from
    util-linux). The child sees a new root file system built from read-only bind mounts
    of the system (``/usr``, a few files of ``/etc``), of the Python environment and of
    the ``workbench`` package, plus its private folder at ``/grading`` (the only place it
    can write, besides a small ``/tmp``). Nothing else of the machine exists for it: not
    the autograder zip, not the solutions notebook beside it, not the other
    submissions, not the grader's ``/proc``. It has no network (only a loopback device,
    for the Jupyter kernel), cannot see or signal processes outside its PID namespace,
    and every process it leaves behind dies with it. It runs without capabilities (as
    ``nobody`` where the user namespace can map that user).
``"process"``
    No namespaces (not Linux, or ``unshare`` refused): the child is only a separate
    process in its own session, with the resource limits below, working on private
    copies. It can read and write whatever your user can, and it has the network.

In both modes the child runs under ``resource.setrlimit`` limits (address space, CPU
time, file size, no core dumps) and the grader enforces a wall-clock timeout.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import resource
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

#: where the private folder appears inside a ``"namespaces"`` sandbox
INSIDE = "/grading"

#: the uid/gid of ``nobody``, which a child runs as when the user namespace maps it
NOBODY = 65534

#: files of ``/etc`` the child may read (Python, Jupyter and matplotlib need no others)
ETC_FILES = (
    "/etc/ld.so.cache",
    "/etc/localtime",
    "/etc/passwd",
    "/etc/group",
    "/etc/nsswitch.conf",
    "/etc/hosts",
    "/etc/fonts",
    "/etc/mime.types",
)

# mount(2) and prctl(2) constants (linux/fs.h, linux/prctl.h)
MS_RDONLY, MS_NOSUID, MS_NODEV, MS_NOEXEC = 1, 2, 4, 8
MS_REMOUNT, MS_BIND, MS_REC, MS_PRIVATE = 32, 4096, 16384, 1 << 18
MS_RELATIME, MS_NOATIME, MS_NODIRATIME = 1 << 21, 1024, 2048
MNT_DETACH = 2
PR_SET_NO_NEW_PRIVS, PR_CAPBSET_DROP, PR_SET_PDEATHSIG = 38, 24, 1


def unshare_command(root: bool) -> list[str]:
    """The ``unshare`` prefix: all namespaces.

    As root no user namespace is needed (the child becomes ``nobody`` after building its
    sandbox); otherwise a user namespace maps the user to root inside, and the child
    drops every capability after building its sandbox.
    """
    users = [] if root else ["--user", "--map-root-user"]
    return [
        "unshare",
        *users,
        "--mount",
        "--pid",
        "--fork",
        "--kill-child",
        "--net",
        "--ipc",
        "--uts",
        "--propagation",
        "private",
    ]


def probe() -> tuple[str, str]:
    """``(mode, reason)``: ``"namespaces"`` if a test child can build its sandbox here."""
    if not sys.platform.startswith("linux"):
        return "process", f"no namespaces on {sys.platform}"
    if shutil.which("unshare") is None:
        return "process", "util-linux 'unshare' is not installed"
    script = (
        "import sys; sys.path.insert(0, sys.argv[1]); import sandbox;"
        "sandbox.enter(sys.argv[2], set(sys.argv[3:])); import json; print('ok')"
    )
    cmd = [*unshare_command(os.geteuid() == 0), sys.executable, "-c", script]
    folder = tempfile.mkdtemp(prefix="grade-probe-")
    try:
        os.makedirs(os.path.join(folder, "work"))
        proc = subprocess.run(
            [*cmd, str(Path(__file__).parent), folder, *python_paths()],
            capture_output=True,
            text=True,
            timeout=120,
        )
    except (OSError, subprocess.TimeoutExpired) as exc:
        return "process", f"unshare failed: {exc}"
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    if proc.returncode != 0 or proc.stdout.strip() != "ok":
        last = (proc.stderr.strip().splitlines() or ["no output"])[-1]
        return "process", f"unshare refused: {last}"
    how = "as nobody" if os.geteuid() == 0 else "in a user namespace, without capabilities"
    return "namespaces", f"mount, PID, network namespaces, read-only system, {how}"


def command(mode: str, argv: list[str]) -> list[str]:
    """The command line of a child in ``mode`` that runs ``argv`` (a Python command)."""
    if mode == "namespaces":
        return [*unshare_command(os.geteuid() == 0), *argv]
    return list(argv)


def python_paths() -> set[str]:
    """Folders the child needs read-only: the interpreter, its libraries, the workbench."""
    import importlib.util

    paths = {sys.prefix, sys.base_prefix, sys.exec_prefix, sys.base_exec_prefix}
    spec = importlib.util.find_spec("workbench")  # found, not imported
    if spec is None or spec.origin is None:
        raise RuntimeError("the workbench is not installed in this Python environment")
    paths.add(str(Path(spec.origin).resolve().parent))
    for entry in sys.path:
        if entry and "site-packages" in entry and os.path.isdir(entry):
            paths.add(entry)
    return {str(Path(p).resolve()) for p in paths}


# ---------------------------------------------------------------------------------------
# inside the child


def _libc():
    libc = ctypes.CDLL(ctypes.util.find_library("c"), use_errno=True)
    libc.mount.argtypes = [ctypes.c_char_p] * 3 + [ctypes.c_ulong, ctypes.c_char_p]
    return libc


def _check(rc: int, what: str) -> None:
    if rc != 0:
        err = ctypes.get_errno()
        raise OSError(err, f"{what}: {os.strerror(err)}")


def _mount(libc, src, dst, fstype, flags, data=None) -> None:
    enc = [None if s is None else str(s).encode() for s in (src, dst, fstype, data)]
    rc = libc.mount(enc[0], enc[1], enc[2], flags, enc[3])
    _check(rc, f"mount {src} on {dst}")


def _bind_readonly(libc, src: str, dst: str) -> None:
    """Bind ``src`` at ``dst`` read-only, keeping the flags the kernel locks."""
    _mount(libc, src, dst, None, MS_BIND | MS_REC)
    st = os.statvfs(src)
    keep = 0
    for bit, flag in (
        (os.ST_NOSUID, MS_NOSUID),
        (os.ST_NODEV, MS_NODEV),
        (os.ST_NOEXEC, MS_NOEXEC),
        (os.ST_NOATIME, MS_NOATIME),
        (os.ST_NODIRATIME, MS_NODIRATIME),
        (os.ST_RELATIME, MS_RELATIME),
    ):
        if st.f_flag & bit:
            keep |= flag
    _mount(libc, None, dst, None, MS_REMOUNT | MS_BIND | MS_RDONLY | MS_NOSUID | keep)


def _graft(libc, newroot: str, src: str) -> None:
    """Make ``src`` (a file, folder or symlink of the host) appear read-only in newroot."""
    if not os.path.lexists(src):
        return
    dst = newroot + src
    if os.path.islink(src) and os.path.dirname(src) == "/":
        if not os.path.lexists(dst):
            os.symlink(os.readlink(src), dst)
        return
    src = os.path.realpath(src)
    dst = newroot + src
    if os.path.isdir(src):
        os.makedirs(dst, exist_ok=True)
    else:
        os.makedirs(os.path.dirname(dst), exist_ok=True)
        if not os.path.exists(dst):
            open(dst, "w").close()
    _bind_readonly(libc, src, dst)


def _loopback_up() -> None:
    import fcntl
    import socket
    import struct

    siocsifflags, iff_up, iff_loopback, iff_running = 0x8914, 0x1, 0x8, 0x40
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        ifr = struct.pack("16sH14s", b"lo", iff_up | iff_loopback | iff_running, b"")
        fcntl.ioctl(s, siocsifflags, ifr)


def _drop_privileges(libc) -> None:
    """Become ``nobody`` if mapped, and drop every capability for good."""
    _check(libc.prctl(PR_SET_NO_NEW_PRIVS, 1, 0, 0, 0), "no_new_privs")
    for cap in range(64):
        if libc.prctl(PR_CAPBSET_DROP, cap, 0, 0, 0) != 0:
            break  # past the last capability this kernel knows
    try:
        os.setgroups([])
        os.setgid(NOBODY)
        os.setuid(NOBODY)
    except OSError:
        pass  # only our own user is mapped: stay its root, without capabilities

    class Header(ctypes.Structure):
        _fields_ = [("version", ctypes.c_uint32), ("pid", ctypes.c_int)]

    class Data(ctypes.Structure):
        _fields_ = [(n, ctypes.c_uint32) for n in ("effective", "permitted", "inheritable")]

    header, data = Header(0x20080522, 0), (Data * 2)()
    _check(libc.capset(ctypes.byref(header), ctypes.byref(data)), "capset")


def enter(private: str, readonly: set[str], protected: tuple[str, ...] = ()) -> None:
    """Build the sandbox of a ``"namespaces"`` child and move into it.

    Runs first thing in the child, as PID 1 of its new namespaces. ``private`` (a host
    folder) becomes ``/grading``, the only writable folder; ``readonly`` are the host
    paths to show read-only besides the system's; ``protected`` are paths inside the
    private folder (the tests, the scenario file) kept read-only there. Afterwards the
    host's file system is unmounted from the child's view, and the child has no
    capabilities left.
    """
    libc = _libc()
    _mount(libc, None, "/", None, MS_REC | MS_PRIVATE)
    newroot = os.path.join(private, ".root")
    os.makedirs(newroot, exist_ok=True)
    _mount(libc, "tmpfs", newroot, "tmpfs", MS_NOSUID | MS_NODEV, "size=16m,mode=755")
    for top in ("/bin", "/sbin", "/lib", "/lib32", "/lib64", "/libx32", "/usr"):
        _graft(libc, newroot, top)
    # a private /tmp, before the read-only paths: the Python environment or the package
    # may live below /tmp (a checkout there), and they are grafted on top of it
    os.makedirs(newroot + "/tmp")
    _mount(libc, "tmpfs", newroot + "/tmp", "tmpfs", MS_NOSUID | MS_NODEV, "size=512m,mode=1777")
    for path in (*ETC_FILES, *sorted(readonly)):
        _graft(libc, newroot, path)
    # the private folder, writable
    work = os.path.join(private, "work")
    os.makedirs(newroot + INSIDE)
    _mount(libc, work, newroot + INSIDE, None, MS_BIND | MS_REC)
    for rel in protected:
        _bind_readonly(libc, os.path.join(work, rel), os.path.join(newroot + INSIDE, rel))
    # /dev with the harmless devices only, /tmp, /proc of the new PID namespace
    os.makedirs(newroot + "/dev")
    _mount(libc, "tmpfs", newroot + "/dev", "tmpfs", MS_NOSUID | MS_NOEXEC, "size=1m,mode=755")
    os.makedirs(newroot + "/dev/shm")
    for dev in ("null", "zero", "full", "random", "urandom"):
        open(newroot + "/dev/" + dev, "w").close()
        _mount(libc, "/dev/" + dev, newroot + "/dev/" + dev, None, MS_BIND)
    os.symlink("/proc/self/fd", newroot + "/dev/fd")
    _mount(libc, "tmpfs", newroot + "/dev/shm", "tmpfs", MS_NOSUID | MS_NODEV, "size=256m")
    os.makedirs(newroot + "/proc")
    _mount(libc, "proc", newroot + "/proc", "proc", MS_NOSUID | MS_NODEV | MS_NOEXEC)
    # swap roots and forget the host's
    os.makedirs(newroot + "/.old")
    libc.syscall.restype = ctypes.c_long
    sys_pivot_root = 155 if os.uname().machine == "x86_64" else 41
    _check(
        libc.syscall(sys_pivot_root, newroot.encode(), (newroot + "/.old").encode()),
        "pivot_root",
    )
    os.chdir("/")
    _check(libc.umount2(b"/.old", MNT_DETACH), "umount old root")
    os.rmdir("/.old")
    _mount(libc, None, "/", None, MS_REMOUNT | MS_BIND | MS_RDONLY | MS_NOSUID | MS_NODEV)
    _loopback_up()
    if _maps_nobody():
        for folder, _, files in os.walk(INSIDE):
            for name in (folder, *(os.path.join(folder, f) for f in files)):
                try:
                    os.chown(name, NOBODY, NOBODY)
                except OSError:
                    pass  # a protected (read-only) path stays root's
    _drop_privileges(libc)
    os.chdir(INSIDE)


def _maps_nobody() -> bool:
    with open("/proc/self/uid_map") as fh:
        for line in fh:
            inner, _, count = (int(x) for x in line.split())
            if inner <= NOBODY < inner + count:
                return True
    return False


def limit(memory_bytes: int, cpu_seconds: int) -> None:
    """Resource limits for the child and everything it starts (the kernel included)."""
    resource.setrlimit(resource.RLIMIT_AS, (memory_bytes, memory_bytes))
    resource.setrlimit(resource.RLIMIT_CPU, (cpu_seconds, cpu_seconds))
    resource.setrlimit(resource.RLIMIT_FSIZE, (1 << 30, 1 << 30))
    resource.setrlimit(resource.RLIMIT_CORE, (0, 0))


def not_dumpable() -> None:
    """Keep processes of the same user out of ``/proc/<pid>/fd`` and ptrace (Linux)."""
    if sys.platform.startswith("linux"):
        pr_set_dumpable = 4
        _libc().prctl(pr_set_dumpable, 0, 0, 0, 0)
