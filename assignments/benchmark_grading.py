"""Throughput of ``grade.py``: submissions per minute with ``--jobs 1`` and ``--jobs 2``.

    python assignments/benchmark_grading.py [--copies 20] [--assignments a_dmoc b_modal c_mpc]

For each assignment this builds the versions (``build.py``), grades ``--copies`` copies
of the solutions notebook with ``--jobs 1`` and then with ``--jobs 2``, and prints the
submissions per minute of each run and their ratio (the speed-up of the second job,
measured in the same process so that it stays meaningful on a loaded machine). One
measurement each: on a shared machine the absolute rates are noisy.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import build  # noqa: E402


def rate(zip_path: Path, folder: Path, jobs: int, out: Path) -> float:
    """Submissions per minute of one ``grade.py`` run over ``folder``."""
    out.unlink(missing_ok=True)
    n = len(list(folder.glob("*.ipynb")))
    cmd = [sys.executable, str(HERE / "grade.py"), str(zip_path), str(folder), "-o", str(out)]
    start = time.monotonic()
    subprocess.run([*cmd, "--jobs", str(jobs)], check=True, stdout=subprocess.DEVNULL)
    return n / ((time.monotonic() - start) / 60)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--copies", type=int, default=20)
    parser.add_argument("--assignments", nargs="+", default=sorted(build.MASTERS))
    args = parser.parse_args(argv)
    print(f"{os.cpu_count()} cores; load average {os.getloadavg()[0]:.1f} at the start")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        wheel = build.build_wheel(tmp)
        print("assignment  per-min(jobs=1)  per-min(jobs=2)  ratio  s/submission(jobs=1)")
        for folder in args.assignments:
            dist = tmp / folder
            build.build(folder, dist, wheel)
            (zip_path,) = (dist / "autograder").glob("*.zip")
            solved = dist / "autograder" / build.MASTERS[folder]
            subs = tmp / f"{folder}-subs"
            subs.mkdir()
            for i in range(args.copies):
                (subs / f"s{i:03d}.ipynb").write_bytes(solved.read_bytes())
            one = rate(zip_path, subs, 1, tmp / "g1.csv")
            two = rate(zip_path, subs, 2, tmp / "g2.csv")
            print(f"{folder:10}  {one:15.2f}  {two:15.2f}  {two / one:5.2f}  {60 / one:8.1f}")
    print(f"load average {os.getloadavg()[0]:.1f} at the end")
    return 0


if __name__ == "__main__":
    sys.exit(main())
