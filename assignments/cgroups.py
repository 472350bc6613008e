"""A control group per grading child: a cap on its processes and on its memory in all.

``setrlimit`` limits each process of a submission on its own: address space, CPU time,
file size. It cannot bound how many processes a submission starts (a fork bomb takes
every process ID of the machine) or how much memory they hold together (a handful of
processes at the address-space limit each, or the files of ``/tmp`` and ``/dev/shm``
inside the sandbox, which are memory). A Linux control group can: ``pids.max`` bounds
the processes and threads of everything in the group, and the memory controller bounds
their memory together, page cache and tmpfs files included. The ``cpu`` controller
bounds their CPU time together: a group gets at most ``cpus`` cores' worth of each
scheduling period (``cpu.max`` in v2, ``cpu.cfs_quota_us`` in v1), however many
processes or sessions it starts, so a submission that spins in 480 processes takes its
own share and no one else's.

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
import math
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
    """Controller -> the folder to create groups in, or None where there is none.

    ``pids`` and ``memory`` are required; ``cpu`` (and, in v1, ``cpuacct``, which
    counts the group's CPU time) are used where they exist.
    """
    if (ROOT / "cgroup.controllers").is_file():  # v2: one hierarchy
        enabled = set((ROOT / "cgroup.subtree_control").read_text().split())
        if {"pids", "memory"} <= enabled:
            return {c: ROOT for c in ("pids", "memory", "cpu") if c in enabled}
        return None
    folders = {c: ROOT / c for c in ("pids", "memory")}  # v1: one hierarchy each
    if all((f / "cgroup.procs").is_file() for f in folders.values()):
        for c in ("cpu", "cpuacct"):
            if (ROOT / c / "cgroup.procs").is_file():
                folders[c] = ROOT / c
        return folders
    return None


def cpu_available() -> bool:
    """True if groups here also get a CPU share (the ``cpu`` controller)."""
    try:
        layout = _layout()
    except OSError:
        return False
    return layout is not None and "cpu" in layout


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
    how = f"a cgroup per submission: at most {MAX_TASKS} tasks, its memory"
    if "cpu" in layout:
        return True, how + " and its share of the CPU"
    return True, how + "; no cpu controller, so no CPU share"


#: the scheduling period of a group's CPU quota (microseconds; the kernel's default)
PERIOD_US = 100_000


class Cgroup:
    """One child's control group: ``MAX_TASKS`` tasks, ``memory`` bytes, ``cpus`` cores.

    ``cpus`` (a positive float, or None for no CPU limit) is the CPU time the group
    may use per unit of wall time, all its processes together; it is applied where
    the ``cpu`` controller is available (:attr:`cpu_limited` says if it was).
    """

    def __init__(self, memory: int, cpus: float | None = None):
        if cpus is not None and not (math.isfinite(cpus) and cpus > 0):
            raise ValueError(f"cpus must be a positive number of cores, not {cpus!r}")
        layout = _layout()
        if layout is None:
            raise OSError("no pids and memory controllers to use")
        name = f"workbench-grade-{os.getpid()}-{next(_counter)}"
        self.folders: list[Path] = []
        self.cpu_limited = False
        self._cpu: Path | None = None  # the folder with cpu.stat
        self._usage: Path | None = None  # the folder that counts CPU time
        try:
            for controller, parent in layout.items():
                folder = parent / name
                if folder not in self.folders:
                    folder.mkdir()
                    self.folders.append(folder)
                if controller == "cpu":
                    self._cpu = folder
                    if (folder / "cpu.stat").is_file() and self._usage is None:
                        self._usage = folder  # v2: usage_usec in cpu.stat
                    if cpus is not None:
                        self._limit_cpu(folder, cpus)
                elif controller == "cpuacct":
                    self._usage = folder
                elif controller == "pids":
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

    def _limit_cpu(self, folder: Path, cpus: float) -> None:
        quota = max(int(cpus * PERIOD_US), 1000)  # the kernel's least quota is 1 ms
        if (folder / "cpu.max").exists():  # v2
            (folder / "cpu.max").write_text(f"{quota} {PERIOD_US}")
        else:  # v1
            (folder / "cpu.cfs_period_us").write_text(str(PERIOD_US))
            (folder / "cpu.cfs_quota_us").write_text(str(quota))
        self.cpu_limited = True

    def cpu_seconds(self) -> float | None:
        """CPU time used so far by all the group's processes, or None where not counted."""
        try:
            if self._usage is None:
                return None
            if (self._usage / "cpuacct.usage").exists():  # v1, nanoseconds
                return int((self._usage / "cpuacct.usage").read_text()) / 1e9
            return self._stat().get("usage_usec", 0) / 1e6  # v2
        except (OSError, ValueError):
            return None

    def throttled(self) -> bool:
        """True if the group was held back at its CPU quota at least once."""
        return self._stat().get("nr_throttled", 0) > 0

    def _stat(self) -> dict[str, int]:
        if self._cpu is None:
            return {}
        try:
            lines = (self._cpu / "cpu.stat").read_text().splitlines()
        except OSError:
            return {}
        out = {}
        for line in lines:
            key, _, value = line.partition(" ")
            if value.strip().isdigit():
                out[key] = int(value)
        return out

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
