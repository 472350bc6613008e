"""The paper study on a busy machine: 2 BLAS threads, the other core loaded.

Run: ``.venv/bin/python benchmarks/busy_machine.py``. BLAS is given 2 threads, as a
user's shell would (no ``OPENBLAS_NUM_THREADS=1``); the library limits them itself around
its small dense work (``workbench/core/threads.py``). The 250-step switching study runs warm
on the quiet machine, then while a second process spins on the other core, and the
slowdown is printed. Target (issue 10): at most 2×.

The quiet run is only as quiet as the machine: other jobs make both runs slower and the
ratio noisier, so the load average is printed with it.
"""

from __future__ import annotations

import os

os.environ["OPENBLAS_NUM_THREADS"] = "2"  # what an unconfigured shell gives on 2 cores
os.environ["OMP_NUM_THREADS"] = "2"

import multiprocessing as mp  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import workbench as wb  # noqa: E402
from workbench.policy import Study, simulate  # noqa: E402

STEPS = 250


def spin(seconds: float) -> None:
    """Keep one core busy for ``seconds`` (pure Python, no BLAS)."""
    end = time.perf_counter() + seconds
    x = 0
    while time.perf_counter() < end:
        x += 1


def run(sc, study, repeat: int = 3) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        simulate(sc, STEPS, "switching", study=study)
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    sc = wb.paper_scenario()
    study = Study(sc)
    t0 = time.perf_counter()
    simulate(sc, 5, "switching", study=study)  # build and warm up
    print(f"build and warm-up: {time.perf_counter() - t0:.2f} s")
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    quiet = run(sc, study)
    print(f"quiet   (load average {load:4.1f}): study {quiet:6.3f} s (best of 3)")
    busy = mp.get_context("spawn").Process(target=spin, args=(120.0,))
    busy.start()
    try:
        time.sleep(0.5)
        loaded = run(sc, study)
    finally:
        busy.terminate()  # the process this benchmark started
        busy.join()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"loaded  (load average {load:4.1f}): study {loaded:6.3f} s (best of 3)")
    ratio = loaded / quiet
    verdict = "met" if ratio <= 2.0 else "NOT met"
    print(f"slowdown loaded / quiet: {ratio:5.2f}   target <= 2: {verdict}")


if __name__ == "__main__":
    main()
