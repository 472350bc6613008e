"""Time the paper's 250-step closed-loop study (4 time units) and each of its phases.

Run: ``.venv/bin/python benchmarks/closed_loop.py``. Prints the time of each phase —
building the model, the MPC, the plant and the DMOC transfer table; the switching
closed loop, split into MPC solves, plant steps and the rest — and, as a reference run
in the same process, the same loop with the actuator fixed, with their ratio.

Targets (issue 10), quiet 2-core machine: the switching study warm in <= 1 s (goal
0.4 s), an MPC re-solve <= 0.5 ms median. The time of the plant's steps is printed as a
load gauge: on a quiet machine they take about 0.14 s, and the ratio of the MPC's time to
theirs does not depend on the load.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

import workbench as wb  # noqa: E402
from workbench.policy import Study, simulate  # noqa: E402

STEPS = 250


class Timed:
    """Wrap a method and add up the time spent in it."""

    def __init__(self, obj, name: str) -> None:
        self.obj, self.name, self.inner = obj, name, getattr(obj, name)
        self.seconds, self.calls, self.times = 0.0, 0, []
        setattr(obj, name, self)

    def __call__(self, *args, **kwargs):
        t0 = time.perf_counter()
        try:
            return self.inner(*args, **kwargs)
        finally:
            self.times.append(time.perf_counter() - t0)
            self.seconds += self.times[-1]
            self.calls += 1

    def reset(self) -> None:
        self.seconds, self.calls, self.times = 0.0, 0, []


def clock(fn):
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def main() -> None:
    sc = wb.paper_scenario()
    study = Study(sc)
    print(f"paper study: {STEPS} steps of h = {sc.dt} ({STEPS * sc.dt:g} time units)")
    print(f"MPC: {sc.mpc_formulation} formulation, solver {sc.mpc_solver}\n")
    print("build phases")
    for name in ("model", "mpc", "plant", "table"):
        _, s = clock(lambda name=name: getattr(study, name))
        print(f"  {name:<28s} {1e3 * s:8.1f} ms")
    solve = Timed(study.mpc, "solve")
    step = Timed(study.plant, "step")

    simulate(sc, 5, "switching", study=study)  # warm caches (first DAQP call, imports)
    solve.reset(), step.reset()
    fixed, t_fixed = clock(lambda: simulate(sc, STEPS, "fixed", study=study))
    n_fixed, fixed_solves = solve.calls, np.array(solve.times)
    solve.reset(), step.reset()
    hist, t_switch = clock(lambda: simulate(sc, STEPS, "switching", study=study))
    switch_solves, n_steps, t_steps = np.array(solve.times), step.calls, step.seconds
    solve.reset()
    t_again = clock(lambda: simulate(sc, STEPS, "switching", study=study))[1]
    again_solves = np.array(solve.times)
    medians = []  # the fixed loop three more times: the median re-solve of each run
    for _ in range(3):
        solve.reset()
        simulate(sc, STEPS, "fixed", study=study)
        medians.append(float(np.median(solve.times)))

    print("\nswitching closed loop")
    print(f"  total                        {1e3 * t_switch:8.1f} ms")
    print(f"  MPC solves ({switch_solves.size:5d})           {1e3 * switch_solves.sum():8.1f} ms")
    print(f"  plant steps ({n_steps:4d})           {1e3 * t_steps:8.1f} ms")
    rest = t_switch - switch_solves.sum() - t_steps
    print(f"  read-out, policy, bookkeeping {1e3 * rest:7.1f} ms")
    print(f"  decisions                    {len(hist.decisions):8d}")
    print(f"  certified fallbacks          {hist.fallbacks:8d}")
    print(f"  ratio MPC solves / plant steps {switch_solves.sum() / t_steps:6.2f}")
    print("\nreference: the same loop with the actuator fixed at the start position")
    print(f"  total ({n_fixed} MPC solves)      {1e3 * t_fixed:8.1f} ms")
    print(f"  ratio switching / fixed      {t_switch / t_fixed:8.2f}")
    print(f"  per MPC solve: switching {1e3 * switch_solves.mean():.2f} ms (mean)")
    print("\nthe switching loop again, every actuator path built (its QP and DAQP model)")
    print(f"  total                        {1e3 * t_again:8.1f} ms")
    print("\nMPC re-solves in the running loop (median, the plant stepping in between)")
    print(
        f"  fixed loop ({fixed_solves.size} solves)       {1e3 * np.median(fixed_solves):8.3f} ms"
    )
    print(f"  switching loop, paths built  {1e3 * np.median(again_solves):8.3f} ms")
    print(f"  fixed loop, three more runs  {', '.join(f'{1e3 * m:.3f}' for m in medians)} ms")
    resolve = min([float(np.median(fixed_solves)), *medians])  # the least disturbed run
    verdict = "meets" if t_switch <= 1.0 else "MISSES"
    goal = "meets" if t_switch <= 0.4 else "misses"
    print(f"\n{verdict} the 1 s target; {goal} the 0.4 s goal (quiet machine)")
    verdict = "meets" if resolve <= 0.5e-3 else "MISSES"
    print(f"{verdict} the 0.5 ms re-solve target (best run's median {1e3 * resolve:.3f} ms)")
    assert fixed.cost > 0 and hist.cost > 0


if __name__ == "__main__":
    main()
