"""The times the README quotes: the notebooks, ``reproduce``, the test suite, the installs.

    .venv/bin/python benchmarks/times.py                 # notebooks and reproduce
    .venv/bin/python benchmarks/times.py --suite --busy  # + the whole suite, a core busy
    .venv/bin/python benchmarks/times.py --install       # + fresh installs of each level

Each part is timed by wall clock, as a user waits for it:

* ``notebooks``: every notebook in ``notebooks/``, one after the other, executed the way
  the tests and the site run them (a kernel of this interpreter, in the notebooks'
  folder), with the slowest cells of each (``--cells N``, from nbclient's timing
  metadata), so it is clear what to cut when the total grows;
* ``reproduce``: ``python3 tasks.py reproduce`` (the main job, as the README runs it) into
  a temporary folder, ``--repeat`` times (3), warm; the best and the median;
* ``suite`` (``--suite``): ``python -m pytest -n 2`` as ``tasks.py test`` runs it;
  ``--busy`` keeps one core busy meanwhile (a spinning process, stopped at the end), the
  load the README's figure allows for;
* ``install`` (``--install``): a fresh venv in a temporary folder, then ``pip install``
  of ``.``, ``.[notebooks]`` and ``.[test]`` in turn (each on top of the one before,
  as ``tasks.py`` does), with the disk each adds. pip's cache makes these faster than a
  first install on a new machine.

The machine's load changes these times. So a reference is measured in this same process
before and after (a fixed NumPy and pure-Python workload, under a second on a free core),
and every time is also printed in units of that reference, which moves less with the
load; the load averages are printed too. Nothing here is asserted.
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def reference() -> float:
    """Seconds of a fixed workload: dense solves and a pure-Python loop."""
    rng = np.random.default_rng(0)
    a = rng.standard_normal((100, 100)) + 100 * np.eye(100)
    t0 = time.perf_counter()
    for _ in range(100):
        np.linalg.solve(a, a)
    total = 0
    for k in range(1_500_000):
        total += k % 7
    return time.perf_counter() - t0


def _fmt(seconds: float) -> str:
    if seconds < 90:
        return f"{seconds:.1f} s"
    return f"{int(seconds // 60)} min {seconds % 60:02.0f} s"


def _cell_seconds(cell) -> float:
    timing = cell.get("metadata", {}).get("execution", {})
    try:
        start = dt.datetime.fromisoformat(timing["iopub.execute_input"].replace("Z", "+00:00"))
        end = dt.datetime.fromisoformat(timing["shell.execute_reply"].replace("Z", "+00:00"))
    except (KeyError, ValueError):
        return float("nan")
    return (end - start).total_seconds()


def time_notebooks(n_cells: int) -> float:
    from workbench.site import execute_notebook

    total = 0.0
    for path in sorted((ROOT / "notebooks").glob("*.ipynb")):
        t0 = time.perf_counter()
        nb = execute_notebook(path)
        seconds = time.perf_counter() - t0
        total += seconds
        print(f"  {path.name:28s} {_fmt(seconds):>10s}", flush=True)
        code = [(k, c) for k, c in enumerate(nb.cells) if c.cell_type == "code"]
        slow = sorted(code, key=lambda kc: -_cell_seconds(kc[1]))[:n_cells]
        for k, cell in slow:
            first = cell.source.strip().splitlines()[0][:60] if cell.source.strip() else ""
            print(f"      cell {k:3d}  {_cell_seconds(cell):6.1f} s  {first}")
    return total


def _timed(cmd: list[str], **kw) -> float:
    t0 = time.perf_counter()
    run = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, **kw)
    seconds = time.perf_counter() - t0
    if run.returncode not in (0,):
        print(run.stdout[-2000:], run.stderr[-2000:], sep="\n")
        raise SystemExit(f"{' '.join(cmd)} failed with {run.returncode}")
    return seconds


def time_reproduce(repeat: int) -> list[float]:
    """``repeat`` warm runs of the main job, each the way the README gives it
    (``python3 tasks.py reproduce``, which checks the venv and starts the job in it)."""
    tasks = Path(__file__).resolve().parents[1] / "tasks.py"
    seconds = []
    for _ in range(repeat):
        with tempfile.TemporaryDirectory() as tmp:
            seconds.append(_timed(["python3", str(tasks), "reproduce", "--out", tmp]))
        print(f"  python3 tasks.py reproduce {_fmt(seconds[-1]):>10s}", flush=True)
    return seconds


def time_suite(busy: bool) -> float:
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    spinner = None
    if busy:
        spinner = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        return _timed([sys.executable, "-m", "pytest", "-n", "2", "-q"], env=env)
    finally:
        if spinner is not None:
            spinner.kill()
            spinner.wait()


def _disk(folder: Path) -> int:
    return sum(p.stat().st_size for p in folder.rglob("*") if p.is_file() and not p.is_symlink())


def time_install() -> list[tuple[str, float, int]]:
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        venv = Path(tmp) / "venv"
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
        py = str(venv / "bin" / "python")
        subprocess.run([py, "-m", "pip", "install", "-q", "--upgrade", "pip"], check=True)
        before = _disk(venv)
        for spec in (".", ".[notebooks]", ".[test]"):
            seconds = _timed([py, "-m", "pip", "install", "-q", spec])
            size = _disk(venv)
            rows.append((spec, seconds, size - before))
            before = size
            print(
                f"  pip install {spec:14s} {_fmt(seconds):>10s}  +{rows[-1][2] / 1e6:.0f} MB,"
                f" the venv {size / 1e6:.0f} MB in all"
            )
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--suite", action="store_true", help="time the whole test suite")
    parser.add_argument("--busy", action="store_true", help="keep a core busy for --suite")
    parser.add_argument("--install", action="store_true", help="time fresh installs")
    parser.add_argument("--no-notebooks", action="store_true")
    parser.add_argument("--no-reproduce", action="store_true")
    parser.add_argument("--cells", type=int, default=3, help="slowest cells shown per notebook")
    parser.add_argument("--repeat", type=int, default=3, help="warm runs of reproduce")
    args = parser.parse_args(argv)

    print(f"{os.cpu_count()} cores, load averages {os.getloadavg()}", flush=True)
    ref0 = reference()
    times: dict[str, float] = {}
    if not args.no_notebooks:
        print("notebooks, one after the other:", flush=True)
        times["notebooks"] = time_notebooks(args.cells)
    if not args.no_reproduce:
        runs = time_reproduce(args.repeat)
        times[f"reproduce, best of {len(runs)}"] = min(runs)
        times[f"reproduce, median of {len(runs)}"] = float(np.median(runs))
    if args.suite:
        times["suite" + (" (a core busy)" if args.busy else "")] = time_suite(args.busy)
    if args.install:
        print("fresh installs (with whatever pip has cached):", flush=True)
        for spec, seconds, _ in time_install():
            times[f"install {spec}"] = seconds
    ref = (ref0 + reference()) / 2
    print(f"\nreference workload {ref:.2f} s; load averages now {os.getloadavg()}")
    print(f"{'':28s} {'wall':>10s} {'× reference':>12s}")
    for name, seconds in times.items():
        print(f"{name:28s} {_fmt(seconds):>10s} {seconds / ref:12.0f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
