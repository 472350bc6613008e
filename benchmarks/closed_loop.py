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

import workbench as wb  # noqa: E402
from workbench.policy import Study, simulate  # noqa: E402

STEPS = 250


class Timed:
    """Wrap a method and add up the time spent in it."""

    def __init__(self, obj, name: str) -> None:
        self.obj, self.name, self.inner = obj, name, getattr(obj, name)
        self.seconds, self.calls = 0.0, 0
        setattr(obj, name, self)

    def __call__(self, *args, **kwargs):
        t0 = time.perf_counter()
        try:
            return self.inner(*args, **kwargs)
        finally:
            self.seconds += time.perf_counter() - t0
            self.calls += 1

    def reset(self) -> None:
        self.seconds, self.calls = 0.0, 0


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
    n_fixed = solve.calls
    solve.reset(), step.reset()
    hist, t_switch = clock(lambda: simulate(sc, STEPS, "switching", study=study))

    print("\nswitching closed loop")
    print(f"  total                        {1e3 * t_switch:8.1f} ms")
    print(f"  MPC solves ({solve.calls:5d})           {1e3 * solve.seconds:8.1f} ms")
    print(f"  plant steps ({step.calls:4d})           {1e3 * step.seconds:8.1f} ms")
    rest = t_switch - solve.seconds - step.seconds
    print(f"  read-out, policy, bookkeeping {1e3 * rest:7.1f} ms")
    print(f"  decisions                    {len(hist.decisions):8d}")
    print(f"  certified fallbacks          {hist.fallbacks:8d}")
    print(f"  ratio MPC solves / plant steps {solve.seconds / step.seconds:6.2f}")
    print("\nreference: the same loop with the actuator fixed at the start position")
    print(f"  total ({n_fixed} MPC solves)      {1e3 * t_fixed:8.1f} ms")
    print(f"  ratio switching / fixed      {t_switch / t_fixed:8.2f}")
    print(f"  per MPC solve: switching {1e3 * solve.seconds / solve.calls:.2f} ms")
    verdict = "meets" if t_switch <= 1.0 else "MISSES"
    goal = "meets" if t_switch <= 0.4 else "misses"
    print(f"\n{verdict} the 1 s target; {goal} the 0.4 s goal (quiet machine)")
    assert fixed.cost > 0 and hist.cost > 0


if __name__ == "__main__":
    main()
