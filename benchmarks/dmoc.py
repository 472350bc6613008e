"""Re-solve speed of the DMOC transfer (N_d = 25) against a direct Clarabel call.

    .venv/bin/python benchmarks/dmoc.py [--repeats 500]

Prints median wall times over many re-solves with changing start and end positions:

* ``workbench``: ``DMOCProblem.solve(start=..., end=...)``, i.e. setting the DPP
  parameters and calling ``problem.solve`` (no recompilation);
* ``parameter application``: ``problem.get_problem_data(cp.CLARABEL)`` alone, the part
  of the CVXPY overhead that maps new parameter values to solver data;
* ``direct Clarabel``: ``clarabel.DefaultSolver(P, q, A, b, cones).solve()`` on the same
  problem data, which is what the workbench ultimately calls;
* ``Clarabel, update(b=...)``: a persistent solver with presolve off whose right-hand
  side is updated in place: the floor for this problem;

and the ratio workbench / direct Clarabel. Timing depends on the machine and its load;
nothing here is asserted.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import clarabel
import cvxpy as cp
import numpy as np
import scipy.sparse as sp
from cvxpy.reductions.solvers.conic_solvers.clarabel_conif import dims_to_solver_cones

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import workbench as wb  # noqa: E402

POSITIONS = (0.1, 0.3, 0.5, 0.7, 0.9)


def pairs(repeats: int, seed: int = 0):
    """``repeats`` ordered pairs of distinct positions, in random order."""
    rng = np.random.default_rng(seed)
    for _ in range(repeats):
        a, b = rng.choice(POSITIONS, size=2, replace=False)
        yield float(a), float(b)


def median_ms(samples: list[float]) -> float:
    return 1e3 * statistics.median(samples)


def clarabel_data(problem: cp.Problem):
    data, _, _ = problem.get_problem_data(cp.CLARABEL)
    P = sp.triu(data["P"]).tocsc()
    return P, data["c"], data["A"].tocsc(), data["b"], dims_to_solver_cones(data["dims"])


def bench_workbench(tr: wb.DMOCProblem, repeats: int) -> list[float]:
    times = []
    for a, b in pairs(repeats):
        t0 = time.perf_counter()
        tr.solve(start=a, end=b)
        times.append(time.perf_counter() - t0)
    return times


def bench_parameters(tr: wb.DMOCProblem, repeats: int) -> list[float]:
    times = []
    for a, b in pairs(repeats):
        tr.start.value, tr.end.value = a, b
        t0 = time.perf_counter()
        tr.problem.get_problem_data(cp.CLARABEL)
        times.append(time.perf_counter() - t0)
    return times


def bench_direct(tr: wb.DMOCProblem, repeats: int) -> tuple[list[float], float]:
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    times, worst = [], 0.0
    for a, b in pairs(repeats):
        tr.start.value, tr.end.value = a, b
        P, c, A, rhs, cones = clarabel_data(tr.problem)
        t0 = time.perf_counter()
        result = clarabel.DefaultSolver(P, c, A, rhs, cones, settings).solve()
        times.append(time.perf_counter() - t0)
        # same optimum as the workbench (the constant offset of the objective is zero)
        ref = tr.solve().cost
        worst = max(worst, abs(result.obj_val - ref) / ref)
    return times, worst


def bench_update(tr: wb.DMOCProblem, repeats: int) -> list[float]:
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.presolve_enable = False
    P, c, A, rhs, cones = clarabel_data(tr.problem)
    solver = clarabel.DefaultSolver(P, c, A, rhs, cones, settings)
    solver.solve()
    data = []
    for a, b in pairs(repeats):
        tr.start.value, tr.end.value = a, b
        data.append(clarabel_data(tr.problem)[3])
    times = []
    for rhs in data:
        t0 = time.perf_counter()
        solver.update(b=rhs)
        solver.solve()
        times.append(time.perf_counter() - t0)
    return times


CASES = {
    "no bounds (an equality-constrained QP: Clarabel needs 0 iterations)": {},
    "force_bounds=25000 (active on the long moves; interior-point iterations)": {
        "force_bounds": 25_000.0
    },
}


def report(title: str, options: dict, repeats: int) -> None:
    arm = wb.Arm.scaled(10.0)
    t0 = time.perf_counter()
    tr = wb.build_dmoc(arm, start=0.1, end=0.3, steps=25, dt=0.016, **options)
    build = time.perf_counter() - t0
    t0 = time.perf_counter()
    tr.solve()
    first = time.perf_counter() - t0

    workbench = median_ms(bench_workbench(tr, repeats))
    params = median_ms(bench_parameters(tr, repeats))
    direct_times, agreement = bench_direct(tr, repeats)
    direct = median_ms(direct_times)
    update = median_ms(bench_update(tr, repeats))

    print(f"DMOC transfer, Fig. 2 arm, N_d = 25, h = 0.016, {title}; {repeats} re-solves")
    print(f"  build_dmoc                         {1e3 * build:8.3f} ms (once)")
    print(f"  first solve (compiles, DPP)        {1e3 * first:8.3f} ms (once)")
    print(f"  workbench re-solve, median         {workbench:8.3f} ms")
    print(f"    of which parameter application   {params:8.3f} ms")
    print(f"  direct Clarabel (setup + solve)    {direct:8.3f} ms")
    print(f"  Clarabel update(b=...) + solve     {update:8.3f} ms")
    print(f"  ratio workbench / direct Clarabel  {workbench / direct:8.1f}")
    print(f"  largest relative cost difference   {agreement:8.1e}")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=500)
    args = parser.parse_args(argv)
    for title, options in CASES.items():
        report(title, options, args.repeats)
        print()


if __name__ == "__main__":
    main()
