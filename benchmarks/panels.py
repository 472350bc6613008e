"""Slider response of the MMPC panel: one re-solve plus redraw (target < 150 ms).

    .venv/bin/python benchmarks/panels.py [--repeats 30] [--busy]

Prints median wall times, all measured in this process:

* ``panel update (DPP)``: what a slider release of Q, R, a bound or a slack weight costs,
  from setting the control's value to the new PNG in the image widget (parameter update,
  re-solve, redraw, PNG encoding, readout);
* ``panel update (rebuild)``: the same for a structural control (η: a new modal model
  and a new CVXPY problem, compiled on its first solve);
* ``panel update (DPP, new limits)``: the same for u bounds that change the input
  axis's limits each time, so that the figure is drawn in full, not blitted
  (``PlanFigure.png``);
* its parts: ``MMPCProblem.solve`` alone, and the redraw (``PlanFigure.update`` plus PNG
  encoding) alone, blitted and in full;
* ``reference``: the PNG encoding of a bare one-line matplotlib figure of the same size,
  a measure of this machine's rendering speed;

and the ratios panel / solve and panel / reference, which move less with the machine's
load than the times themselves. With ``--busy`` everything is measured again while a
second process spins on the other core (``busy_machine.spin``), as on a shared machine.
Nothing here is asserted.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import workbench as wb  # noqa: E402
from workbench import panels  # noqa: E402

TARGET_MS = 150.0


def median_ms(samples: list[float]) -> float:
    return 1e3 * statistics.median(samples)


def time_updates(panel, name: str, values: list) -> list[float]:
    times = []
    for v in values:
        t0 = time.perf_counter()
        panel.controls[name].value = v  # fires the observer, as a slider release does
        times.append(time.perf_counter() - t0)
        if panel.error is not None:
            raise RuntimeError(panel.error)
    return times


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=30)
    parser.add_argument("--busy", action="store_true", help="again with the other core busy")
    args = parser.parse_args(argv)
    measure(args.repeats, "no load added")
    if args.busy:
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        from busy_machine import spin

        busy = mp.get_context("spawn").Process(target=spin, args=(600.0,))
        busy.start()
        try:
            time.sleep(0.5)
            measure(args.repeats, "the other core busy")
        finally:
            busy.terminate()  # the process this benchmark started
            busy.join()
    return 0


def measure(n: int, label: str) -> None:
    """Time the panel's updates and their parts ``n`` times; print medians and ratios."""
    panel = panels.mpc_panel()
    R = [0.01 * (1.05 if k % 2 else 1.0) for k in range(n + 2)]
    time_updates(panel, "R", R[:2])  # warm-up
    dpp = time_updates(panel, "R", R[2:])
    bounds = [(-12.0, 12.0) if k % 2 else (-9.0, 9.0) for k in range(max(5, n // 3))]
    new_limits = time_updates(panel, "u_bounds", bounds)
    panel.set(u_bounds=(-9.0, 9.0))
    builds = panel.cache.builds

    eta = [1.6631 + 0.01 * (k % 2 + 1) for k in range(max(5, n // 5))]
    rebuild = time_updates(panel, "eta", eta)
    panel.set(eta=1.6631)

    mpc, sol = panel.cache.mpc, panel.result
    x0 = mpc.model.project(wb.paper_scenario().initial_condition)
    solve = []
    for _ in range(n):
        t0 = time.perf_counter()
        mpc.solve(x0, 0.1)
        solve.append(time.perf_counter() - t0)

    drawing = panels.PlanFigure()
    redraw = []
    for _ in range(n):
        t0 = time.perf_counter()
        panels.figure_png(drawing.update(sol, mpc.model))
        redraw.append(time.perf_counter() - t0)

    full = []
    for _ in range(n):
        t0 = time.perf_counter()
        drawing.invalidate()
        panels.figure_png(drawing.update(sol, mpc.model))
        full.append(time.perf_counter() - t0)

    ref_fig = Figure(figsize=drawing.fig.get_size_inches())
    ref_fig.add_subplot().plot(np.arange(50), np.sin(np.arange(50)))
    panels.figure_png(ref_fig)
    reference = []
    for _ in range(n):
        t0 = time.perf_counter()
        panels.figure_png(ref_fig)
        reference.append(time.perf_counter() - t0)

    rows = [
        ("panel update (DPP)", dpp),
        ("panel update (rebuild)", rebuild),
        ("panel update (DPP, new limits)", new_limits),
        ("MMPCProblem.solve", solve),
        ("redraw + PNG", redraw),
        ("full redraw + PNG", full),
        ("reference: bare figure PNG", reference),
    ]
    load = os.getloadavg()[0]
    print(f"MMPC panel, paper problem (15 modes, N = 50), {n} repeats, median wall times;")
    print(f"{label}, load average {load:.1f} (other jobs included)")
    for name, samples in rows:
        print(f"  {name:<32} {median_ms(samples):8.1f} ms")
    print(f"  builds during the DPP updates: {builds} (the default one only)")
    p, s, r = median_ms(dpp), median_ms(solve), median_ms(reference)
    print(f"  ratio panel update / solve      {p / s:6.2f}")
    print(f"  ratio panel update / reference  {p / r:6.2f}")
    verdict = "meets" if p <= TARGET_MS else "misses"
    print(f"  target <= {TARGET_MS:g} ms for one re-solve + redraw: {verdict} ({p:.0f} ms)")


if __name__ == "__main__":
    sys.exit(main())
