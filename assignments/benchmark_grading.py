"""Throughput of ``grade.py``: submissions per minute with ``--jobs 1`` and ``--jobs 2``.

    python assignments/benchmark_grading.py [--copies 20] [--reference-copies N]
        [--assignments a_dmoc b_modal c_mpc]

For each assignment this builds the versions (``build.py``), grades ``--copies`` copies
of the solutions notebook with ``--jobs 1`` and then with ``--jobs 2``, and, as the
reference, with the old serial loop of ``otter.api.grade_submission`` (no sandbox, no
re-check; what ``grade.py`` did before issue 11). It prints the submissions per minute
of each run, the CPU seconds per submission (all processes), and the ratios to the
reference measured in the same process, which stay meaningful on a loaded machine.
``--reference-copies`` grades fewer copies in the reference run (its rate is per
submission either way). One measurement each: on a shared machine the absolute rates
are noisy; the load average is printed before and after every assignment.
"""

from __future__ import annotations

import argparse
import csv
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import build  # noqa: E402

REFERENCE = """
import sys, warnings
from pathlib import Path
warnings.simplefilter("ignore")
from otter.api import grade_submission
for nb in sorted(Path(sys.argv[2]).glob("*.ipynb")):
    grade_submission(str(nb), sys.argv[1], quiet=True)
"""


def rate(cmd: list[str], n: int) -> tuple[float, float]:
    """(submissions per minute, CPU seconds per submission) of one command."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.monotonic()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.monotonic() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return n / (wall / 60), cpu / n


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--copies", type=int, default=20)
    parser.add_argument("--reference-copies", type=int, help="default: --copies")
    parser.add_argument("--assignments", nargs="+", default=sorted(build.MASTERS))
    args = parser.parse_args(argv)
    print(f"{os.cpu_count()} cores; load average {os.getloadavg()[0]:.1f} at the start")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        wheel = build.build_wheel(tmp)
        print("assignment  run        per-min  CPU-s/sub  rate/reference", flush=True)
        for folder in args.assignments:
            dist = tmp / folder
            build.build(folder, dist, wheel)
            (zip_path,) = (dist / "autograder").glob("*.zip")
            solved = dist / "autograder" / build.MASTERS[folder]
            subs = tmp / f"{folder}-subs"
            subs.mkdir()
            for i in range(args.copies):
                (subs / f"s{i:03d}.ipynb").write_bytes(solved.read_bytes())
            n = args.copies
            n_ref = min(args.reference_copies or n, n)
            ref_subs = tmp / f"{folder}-reference-subs"
            ref_subs.mkdir()
            for i in range(n_ref):
                (ref_subs / f"s{i:03d}.ipynb").write_bytes(solved.read_bytes())
            print(f"{folder}: load average {os.getloadavg()[0]:.1f}", flush=True)
            ref = rate([sys.executable, "-c", REFERENCE, str(zip_path), str(ref_subs)], n_ref)
            runs = {"reference": ref}
            for jobs in (1, 2):
                out = tmp / f"grades-{folder}-{jobs}.csv"
                cmd = [sys.executable, str(HERE / "grade.py"), str(zip_path), str(subs)]
                runs[f"jobs={jobs}"] = rate([*cmd, "-o", str(out), "--jobs", str(jobs)], n)
                with out.open(encoding="utf-8") as fh:
                    rows = list(csv.DictReader(fh))
                wrong = [r for r in rows if r["total"] != r["possible"] or r["flags"]]
                if len(rows) != n or wrong:
                    raise SystemExit(f"{folder}: not every copy got full marks: {wrong[:1]}")
            for name, (per_min, cpu) in runs.items():
                ratio = per_min / ref[0]
                copies = n_ref if name == "reference" else n
                print(
                    f"{folder:10}  {name:9}  {per_min:7.2f}  {cpu:9.1f}  {ratio:6.2f}"
                    f"  ({copies} copies)",
                    flush=True,
                )
            print(f"{folder}: load average {os.getloadavg()[0]:.1f}", flush=True)
    print(f"load average {os.getloadavg()[0]:.1f} at the end")
    return 0


if __name__ == "__main__":
    sys.exit(main())
