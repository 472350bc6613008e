"""Speed of the modal MPC on the paper's problem (15 modes, N = 50), in one process.

Run: ``.venv/bin/python benchmarks/mmpc_solve.py``. Every ratio is taken against a
reference measured in the same process, so machine load cancels out as far as possible.

The re-solves are made from the 250 modal states of the paper's closed loop (actuator at
0.1, x(0) = sin(πζ), finite-element plant), the sequence a controller actually meets.

1. Re-solve: median of ``mpc.solve`` (sparse, Clarabel, the defaults) against a direct
   call of Clarabel on the very same problem data (``problem.get_problem_data``), which
   builds a ``clarabel.DefaultSolver`` and solves. Target: ratio <= 1.3.
2. First compile at N = 50, 100, 200 (CVXPY's DPP compilation, COO backend). Target:
   <= 50 ms at N = 50, growing no faster than linearly in N.
3. The condensed formulation with each installed QP solver, through CVXPY and through
   the direct dense path (``fast=True``), and its agreement with Clarabel at tight
   tolerances. Target: the fastest path whose objective is within 1e-6 (relative) of
   the tight reference solves in <= 2 ms.

BLAS is limited to one thread (small dense products; on a 2-core machine extra threads
only contend).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import math  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402

import clarabel  # noqa: E402
import numpy as np  # noqa: E402
import scipy.sparse as sp  # noqa: E402
from cvxpy.reductions.solvers.conic_solvers.clarabel_conif import (  # noqa: E402
    dims_to_solver_cones,
)

from workbench.closed_loop import simulate_fixed  # noqa: E402
from workbench.galerkin import ReactionDiffusion, modal_model  # noqa: E402
from workbench.mmpc import CANON_BACKEND, build_mmpc  # noqa: E402
from workbench.plant import FiniteElementPlant  # noqa: E402

warnings.filterwarnings("ignore")
N, POSITION, ZETA_C = 50, 0.1, 0.41
ARGS = {"Q": 100.0, "R": 0.01, "u_bounds": (-9.0, 9.0), "x_bounds": (-1.0, 2.0)}
TIGHT = {"tol_gap_abs": 1e-11, "tol_gap_rel": 1e-11, "tol_feas": 1e-11}
#: (solver, options, label): the defaults, and OSQP also with tight tolerances
RUNS = (
    ("CLARABEL", {}, "defaults"),
    ("OSQP", {}, "defaults"),
    ("OSQP", {"eps_abs": 1e-9, "eps_rel": 1e-9, "max_iter": 20000, "polish": True}, "tight"),
    ("DAQP", {}, "defaults"),
    ("PIQP", {}, "defaults"),
    ("PROXQP", {}, "defaults"),
    ("HIGHS", {}, "defaults"),
)


def build(model, horizon=N, **kw):
    return build_mmpc(model, horizon, constraint_point=ZETA_C, **ARGS, **kw)


def ms(seconds: float) -> str:
    return f"{1e3 * seconds:8.3f} ms"


def closed_loop_states(model) -> np.ndarray:
    """The 250 modal states the paper's closed loop visits (fast path, DAQP)."""
    mpc = build(model, formulation="condensed", solver="DAQP")
    plant = FiniteElementPlant(model.pde, dt=model.dt, n_nodes=401)
    x0 = lambda z: np.sin(np.pi * z)  # noqa: E731
    hist = simulate_fixed(mpc, plant, x0, POSITION, steps=250, fast=True)
    return hist.modes[:, :-1].T


def resolve_times(mpc, states, fast=False):
    mpc.solve(states[0], POSITION, fast=fast)  # compile / warm up
    times, sols = [], []
    for x in states:
        sol = mpc.solve(x, POSITION, fast=fast)
        times.append(sol.solve_time)
        sols.append(sol)
    return np.array(times), sols


def direct_clarabel_times(mpc, states) -> tuple[np.ndarray, np.ndarray]:
    """Clarabel called directly on the data CVXPY hands it, state by state.

    Two ways: a new ``DefaultSolver`` per solve, and one solver reused with
    ``update(P, q, A, b)`` (what CVXPY itself does on re-solves).
    """
    fresh, reused, solver = [], [], None
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    for x in states:
        mpc.solve(x, POSITION)  # sets the parameters (and solves; not timed)
        data, _, _ = mpc.problem.get_problem_data("CLARABEL", canon_backend=CANON_BACKEND)
        P, q, A, b = sp.triu(data["P"]).tocsc(), data["c"], data["A"], data["b"]
        cones = dims_to_solver_cones(data["dims"])
        start = time.perf_counter()
        result = clarabel.DefaultSolver(P, q, A, b, cones, settings).solve()
        fresh.append(time.perf_counter() - start)
        assert str(result.status) == "Solved"
        start = time.perf_counter()
        if solver is None:
            solver = clarabel.DefaultSolver(P, q, A, b, cones, settings)
        else:
            solver.update(P=P, q=q, A=A, b=b)
        result = solver.solve()
        reused.append(time.perf_counter() - start)
        assert str(result.status) == "Solved"
    return np.array(fresh), np.array(reused[1:])


def section_resolve(model, states):
    print("1. Re-solve on the paper problem (sparse, Clarabel defaults)")
    mpc = build(model)
    wrapped, sols = resolve_times(mpc, states)
    fresh, reused = direct_clarabel_times(mpc, states)
    solver_only = np.array([s.solver_time for s in sols])
    direct = min(np.median(fresh), np.median(reused))
    ratio = np.median(wrapped) / direct
    print(f"   median mpc.solve                      {ms(np.median(wrapped))}")
    print(f"   median direct Clarabel, new solver    {ms(np.median(fresh))}   (same data)")
    print(f"   median direct Clarabel, update+solve  {ms(np.median(reused))}   (same data)")
    print(f"   median Clarabel solve alone           {ms(np.median(solver_only))}   (its report)")
    verdict = _ok(ratio <= 1.3)
    print(f"   ratio mpc.solve / faster direct call  {ratio:8.3f}     target <= 1.3: {verdict}")
    print()


def section_compile(model):
    print(f"2. First compile (CVXPY DPP compilation, canon_backend={CANON_BACKEND!r})")
    cold = build(model).compile()
    print(f"   cold, first in this process (N = {N}): {ms(cold)}")
    results = {}
    for formulation in ("sparse", "condensed"):
        row = []
        for horizon in (50, 100, 200):
            row.append(
                min(build(model, horizon, formulation=formulation).compile() for _ in range(3))
            )
        results[formulation] = row
        growth = row[2] / row[0]
        print(
            f"   {formulation:9s} N = 50, 100, 200: "
            + ", ".join(f"{1e3 * t:6.1f}" for t in row)
            + f" ms   growth 200/50 = {growth:4.2f} (linear: 4),"
            f" 200/100 = {row[2] / row[1]:4.2f} (linear: 2)"
        )
    sparse = results["sparse"]
    linear = sparse[2] / sparse[0] <= 4.0 and sparse[2] / sparse[1] <= 2.0 * 1.1
    print(f"   target sparse <= 50 ms at N = 50: {_ok(sparse[0] <= 0.05)};"
          f" no faster than linear: {_ok(linear)}")  # fmt: skip
    print()


def section_condensed(model, states):
    print("3. Condensed formulation per QP solver (median over the 250 closed-loop states)")
    reference = build(model, solver_opts=TIGHT)
    ref = [reference.solve(x, POSITION) for x in states]
    ref_cost = np.array([s.cost for s in ref])
    ref_u = np.array([s.u for s in ref])
    print("   reference: sparse, Clarabel at tol 1e-11; 'direct' is fast=True (qpsolvers)")
    print(
        f"   {'solver':18s} {'path':7s} {'median':>11s} {'max':>11s}"
        "  rel. cost err  max |du|  not optimal"
    )
    best = (math.inf, "")
    for name, opts, label in RUNS:
        for fast in (False, True):
            path, tag = ("direct" if fast else "cvxpy"), f"{name} ({label})"
            try:
                mpc = build(model, formulation="condensed", solver=name, solver_opts=opts)
                times, sols = resolve_times(mpc, states, fast=fast)
            except Exception as err:  # a solver interface that fails here is reported
                print(f"   {tag:18s} {path:7s} failed: {type(err).__name__}: {str(err)[:50]}")
                continue
            good = np.array([s.ok for s in sols])
            if not good.any():
                print(f"   {tag:18s} {path:7s} no solve optimal")
                continue
            cost = np.array([s.cost for s in sols])[good]
            err = np.max(np.abs(cost - ref_cost[good]) / ref_cost[good])
            u = np.array([s.u for s, g in zip(sols, good, strict=True) if g])
            du = np.max(np.abs(u - ref_u[good]))
            median = float(np.median(times))
            print(
                f"   {tag:18s} {path:7s} {ms(median)} {ms(np.max(times))}"
                f"  {err:13.1e}  {du:8.1e}  {np.count_nonzero(~good):5d}"
            )
            if good.all() and err <= 1e-6 and median < best[0]:
                best = (median, f"{tag}, {path}")
    print(f"   fastest accurate path: {best[1]}: {ms(best[0])} per solve;"
          f" target <= 2 ms: {_ok(best[0] <= 0.002)}")  # fmt: skip
    print()


def _ok(flag: bool) -> str:
    return "met" if flag else "NOT met"


def main() -> None:
    model = modal_model(ReactionDiffusion(kappa=0.15, eta=1.6631), n_modes=15, dt=0.016)
    print("MMPC benchmark: 15 modes, N = 50, h = 0.016, actuator at 0.1 (paper §III)\n")
    section_compile(model)  # first, so that the cold compile is really the first
    states = closed_loop_states(model)
    section_resolve(model, states)
    section_condensed(model, states)


if __name__ == "__main__":
    main()
