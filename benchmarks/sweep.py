"""Speed of a parameter sweep on Dask: 1 against 2 local worker processes.

Run: ``.venv/bin/python benchmarks/sweep.py [STEPS]`` (default 125 samples = 2 time units).

A 16-point grid (4 transfer weights × 4 arm masses, the switching policy) runs three
times in this process: in this process without Dask (``client="synchronous"``, the
reference), on a LocalCluster of 1 worker, and on a LocalCluster of 2 workers (one
thread each). Each cluster is started, and its workers have imported the workbench,
before the clock starts; the per-worker caches start empty, as in a real sweep. Prints:

* the wall time of each run and the speedup of 2 workers over 1 (target >= 1.7 on two
  idle cores; on a shared, busy machine it is lower, since the second worker competes
  with other processes for the second core);
* the time per scenario (wall time × workers / scenarios);
* the memory (resident set) of each worker after its run;
* the largest difference between the runs' numbers (they must agree to 1e-12).
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

import workbench as wb  # noqa: E402
from workbench.sweeps.runner import local_client  # noqa: E402

GRID = {
    "transfer_weight": [1e-6, 1e-5, 1e-4, 1e-3],
    "arm_mass": [100.0, 300.0, 1000.0, 3000.0],
}
NUMBERS = ["cost", "max_abs_input", "worst_violation", "final_l2_norm"]


def _rss() -> int:
    import psutil

    return psutil.Process().memory_info().rss


def _warm() -> bool:
    import workbench.sweeps.worker  # noqa: F401  (the import is what takes time)

    return True


def run(steps: int, client):
    t0 = time.perf_counter()
    df = wb.sweep(wb.paper_scenario(), GRID, steps, ("switching",), client=client, progress=False)
    return df, time.perf_counter() - t0


def main() -> None:
    steps = int(sys.argv[1]) if len(sys.argv) > 1 else 125
    n = int(np.prod([len(v) for v in GRID.values()]))
    print(f"sweep: {n} scenarios (transfer_weight x arm_mass), switching policy, {steps} steps")
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at start\n")

    ref, t_ref = run(steps, "synchronous")
    print(f"in this process, no Dask   {t_ref:7.1f} s   {t_ref / n:6.2f} s/scenario")
    results = {}
    for workers in (1, 2):
        with local_client(workers) as client:
            client.run(_warm)
            df, t = run(steps, client)
            rss = client.run(_rss)
        results[workers] = (df, t)
        mem = ", ".join(f"{v / 2**20:.0f} MiB" for v in rss.values())
        print(
            f"LocalCluster, {workers} worker{'s' if workers > 1 else ' '}  {t:7.1f} s   "
            f"{t * workers / n:6.2f} s/scenario   memory per worker: {mem}"
        )
    (_, t1), (_, t2) = results[1], results[2]
    print(f"\nspeedup 2 workers / 1 worker: {t1 / t2:.2f}   (target >= 1.7 on 2 idle cores)")
    print(f"Dask overhead, 1 worker / in-process: {t1 / t_ref:.2f}")
    diff = max(
        float(np.max(np.abs(df[c].to_numpy(float) - ref[c].to_numpy(float))))
        for df, _ in results.values()
        for c in NUMBERS
    )
    print(f"largest difference between the runs' numbers: {diff:.1e}")
    print(f"load average at the end: {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
