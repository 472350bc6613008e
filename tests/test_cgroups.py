"""A grading child's control group caps its processes and its memory in all (issue 11).

``assignments/cgroups.py``. Each limit is checked against what the kernel does: a fork
refused at the cap, a process killed for the group's memory, and nothing left running
after :meth:`Cgroup.close`. Skipped where this machine gives no cgroup to the tests.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "assignments"))

import cgroups  # noqa: E402

AVAILABLE, WHY = cgroups.available()
pytestmark = pytest.mark.skipif(not AVAILABLE, reason=f"no cgroups here: {WHY}")


def test_a_fork_bomb_stops_at_the_cap_and_nothing_outlives_the_group(monkeypatch):
    monkeypatch.setattr(cgroups, "MAX_TASKS", 20)
    group = cgroups.Cgroup(1 << 30)
    folders = list(group.folders)
    code = textwrap.dedent("""
        import os, sys, time
        started = 0
        for _ in range(200):
            try:
                pid = os.fork()
            except OSError:
                break
            if pid == 0:
                os.close(1)
                os.setsid()  # leaves the session: only the group still holds it
                time.sleep(120)
                os._exit(0)
            started += 1
        print(started, flush=True)
        os.close(1)
        """)
    try:
        proc = subprocess.run(
            group.command([sys.executable, "-c", code]),
            stdout=subprocess.PIPE,
            timeout=60,
            close_fds=True,
        )
        started = int(proc.stdout.split()[0])
        # the cap counts the parent too: 19 children, then the kernel refuses
        assert started == 19, started
        # each folder of the group (one per controller in cgroup v1) holds them all
        left = {int(p) for f in folders for p in (f / "cgroup.procs").read_text().split()}
        assert len(left) == 19
    finally:
        group.close()
    time.sleep(0.2)
    for pid in left:  # gone, or dead and not yet reaped by init
        assert _state(pid) in (None, "Z"), (pid, _state(pid))
    assert folders and not any(f.exists() for f in folders)


def _state(pid: int) -> str | None:
    try:
        text = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return None
    return next(line.split()[1] for line in text.splitlines() if line.startswith("State:"))


def test_the_memory_of_all_processes_is_capped():
    group = cgroups.Cgroup(200 << 20)
    # two processes of 150 MB each: each is below the cap, together they are not
    code = textwrap.dedent("""
        import os, time
        pid = os.fork()
        block = bytearray(150 << 20)
        for i in range(0, len(block), 4096):
            block[i] = 1
        time.sleep(1)
        if pid:
            os.waitpid(pid, 0)
        print("survived", flush=True)
        """)
    try:
        proc = subprocess.run(
            group.command([sys.executable, "-c", code]), capture_output=True, timeout=60
        )
        assert proc.stdout.count(b"survived") < 2, proc
        assert group.oom_killed()
    finally:
        group.close()
    # and the same work under a cap it fits in runs through
    group = cgroups.Cgroup(1 << 30)
    try:
        proc = subprocess.run(
            group.command([sys.executable, "-c", code]), capture_output=True, timeout=60
        )
        assert proc.returncode == 0 and proc.stdout.count(b"survived") == 2, proc
        assert not group.oom_killed()
    finally:
        group.close()


@pytest.mark.skipif(not cgroups.cpu_available(), reason="no cgroup cpu controller here")
def test_many_spinners_share_one_quota():
    """Eight processes spinning in their own sessions use at most the group's quota.

    The quota is the kernel's hard cap: over a wall time ``t`` the group's CPU time is
    at most ``cpus * (t + period)`` (no burst is configured), whatever the load.
    """
    cpus = 0.25
    group = cgroups.Cgroup(1 << 30, cpus=cpus)
    assert group.cpu_limited
    code = textwrap.dedent("""
        import os, time
        for _ in range(8):
            if os.fork() == 0:
                os.setsid()
                while True:
                    pass
        time.sleep(1.5)
        """)
    try:
        before = group.cpu_seconds()
        start = time.monotonic()
        subprocess.run(group.command([sys.executable, "-c", code]), timeout=60)
        wall = time.monotonic() - start
        used = group.cpu_seconds() - before
        assert group.throttled()
    finally:
        group.close()
    assert used <= cpus * (wall + cgroups.PERIOD_US / 1e6) + 0.05, (used, wall)
    with pytest.raises(ValueError, match="cpus"):
        cgroups.Cgroup(1 << 30, cpus=0.0)
