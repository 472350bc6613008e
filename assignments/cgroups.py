"""A control group per grading child: a cap on its processes and on its memory in all.

``setrlimit`` limits each process of a submission on its own: address space, CPU time,
file size. It cannot bound how many processes a submission starts (a fork bomb takes
every process ID of the machine) or how much memory they hold together (a handful of
processes at the address-space limit each, or the files of ``/tmp`` and ``/dev/shm``
inside the sandbox, which are memory). A Linux control group can: ``pids.max`` bounds
the processes and threads of everything in the group, and the memory controller bounds
their memory together, page cache and tmpfs files included.

Where the grader may create groups (as root, with the ``pids`` and ``memory``
controllers of cgroup v1, or of cgroup v2 at the root of the hierarchy), each child runs
in a group of its own: :meth:`Cgroup.command` wraps its command line so that it joins
the group before it runs anything, every process it starts is in the group too, and
:meth:`Cgroup.close` kills whatever is left in it (in the ``"process"`` sandbox too,
where a process that left its session would otherwise outlive the grading) and
removes the group. Elsewhere :func:`available` says why not, and the children run
without.
"""

from __future__ import annotations

import itertools
import os
import shlex
import signal
import time
from pathlib import Path

ROOT = Path("/sys/fs/cgroup")

#: processes and threads of one submission, all of them (a Jupyter kernel has about 20)
MAX_TASKS = 512

_counter = itertools.count(1)


def _layout() -> dict[str, Path] | None:
    """Controller -> the folder to create groups in, or None where there is none."""
    if (ROOT / "cgroup.controllers").is_file():  # v2: one hierarchy
        enabled = (ROOT / "cgroup.subtree_control").read_text().split()
        if {"pids", "memory"} <= set(enabled):
            return {"pids": ROOT, "memory": ROOT}
        return None
    folders = {c: ROOT / c for c in ("pids", "memory")}  # v1: one hierarchy each
    if all((f / "cgroup.procs").is_file() for f in folders.values()):
        return folders
    return None


def available() -> tuple[bool, str]:
    """``(True, how)`` if this process can create a group with both limits, else why not."""
    if not ROOT.is_dir():
        return False, "no cgroup file system"
    try:
        layout = _layout()
    except OSError as exc:
        return False, f"cgroups unreadable: {exc}"
    if layout is None:
        return False, "no pids and memory controllers to use"
    try:
        group = Cgroup(1 << 30)
    except OSError as exc:
        return False, f"cannot create a cgroup: {exc.strerror or exc}"
    group.close()
    return True, f"a cgroup per submission: at most {MAX_TASKS} tasks, and its memory"


class Cgroup:
    """One child's control group: ``MAX_TASKS`` tasks and ``memory`` bytes in all."""

    def __init__(self, memory: int):
        layout = _layout()
        if layout is None:
            raise OSError("no pids and memory controllers to use")
        name = f"workbench-grade-{os.getpid()}-{next(_counter)}"
        self.folders: list[Path] = []
        try:
            for controller, parent in layout.items():
                folder = parent / name
                if folder not in self.folders:
                    folder.mkdir()
                    self.folders.append(folder)
                if controller == "pids":
                    (folder / "pids.max").write_text(str(MAX_TASKS))
                elif (folder / "memory.max").exists():  # v2
                    (folder / "memory.max").write_text(str(memory))
                    if (folder / "memory.swap.max").exists():
                        (folder / "memory.swap.max").write_text("0")
                else:  # v1; memsw (memory and swap) exists where swap is accounted
                    (folder / "memory.limit_in_bytes").write_text(str(memory))
                    if (folder / "memory.memsw.limit_in_bytes").exists():
                        (folder / "memory.memsw.limit_in_bytes").write_text(str(memory))
        except OSError:
            self.close()
            raise

    def command(self, argv: list[str]) -> list[str]:
        """``argv`` behind a shell that moves itself into the group, then runs it."""
        procs = [shlex.quote(str(f / "cgroup.procs")) for f in self.folders]
        joins = " && ".join(f"echo $$ > {p}" for p in procs)
        return ["/bin/sh", "-c", f'{joins} && exec "$@"', "sh", *argv]

    def oom_killed(self) -> bool:
        """True if the kernel killed a process of the group for its memory limit."""
        for folder in self.folders:
            for name in ("memory.events", "memory.oom_control"):  # v2, v1
                try:
                    text = (folder / name).read_text()
                except OSError:
                    continue
                for line in text.splitlines():
                    key, _, value = line.partition(" ")
                    if key == "oom_kill" and value.strip() not in ("", "0"):
                        return True
        return False

    def close(self) -> None:
        """Kill every process still in the group, then remove the group."""
        for folder in self.folders:
            for _ in range(50):
                try:
                    pids = (folder / "cgroup.procs").read_text().split()
                except OSError:
                    break
                for pid in pids:
                    try:
                        os.kill(int(pid), signal.SIGKILL)
                    except (ProcessLookupError, PermissionError, ValueError):
                        pass
                try:
                    folder.rmdir()
                    break
                except OSError:  # busy until the killed processes are gone
                    time.sleep(0.02)
        self.folders = []
