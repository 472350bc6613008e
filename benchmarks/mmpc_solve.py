"""Speed and accuracy of the modal MPC, every path, in one process.

Run: ``.venv/bin/python benchmarks/mmpc_solve.py [--quick | --resolve]``. Every speed figure is
printed with a ratio to a reference measured in the same process, so that machine load
cancels out as far as possible.

1. Re-solve in the loop (the paper's problem: 15 modes, N = 50), from the 250 modal
   states of the paper's closed loop: ``mpc.solve(..., fast=True)`` against the bare
   ``daqp.Model`` update-and-solve on the very same QP (the issue's anchor, 0.16 ms),
   timed alternately state by state (3 passes), and against the sparse Clarabel
   default. Target: median <= 0.5 ms. ``--resolve``: this section only.
2. Scaling: time per solve and accuracy for n_modes in {15, 30, 60} and N in {50, 100,
   200, 500, 1000}, per path — the default (sparse, Clarabel), condensed + DAQP fast
   (first solve, which sets the path up, and hot re-solves), and condensed + DAQP through
   CVXPY (N <= 200: its DPP compile grows too fast beyond). Accuracy: relative cost error
   against sparse Clarabel at tolerance 1e-11. ``--quick``: 15 modes, N <= 200.
3. First compile of the CVXPY problems at N = 50, 100, 200.
4. The condensed formulation per installed QP solver through CVXPY (skipped with
   ``--quick``).

BLAS is limited to one thread (small dense products; on a 2-core machine extra threads
only contend).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402

import numpy as np  # noqa: E402

from workbench.loop import simulate_fixed  # noqa: E402
from workbench.modal import (
    ReactionDiffusion,
    modal_model,  # noqa: E402
)
from workbench.mpc import build_mmpc  # noqa: E402
from workbench.mpc.fast import DAQP_SETTINGS  # noqa: E402
from workbench.mpc.problem import CANON_BACKEND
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


def fast_and_bare_times(mpc, states, repeats: int = 3):
    """``mpc.solve(..., fast=True)`` and the anchor, DAQP's model object alone (updated
    and hot-started) on the very same QPs, timed alternately state by state so that
    machine load hits both alike. Returns both time arrays and the fast solutions."""
    import daqp

    data = mpc._path(*mpc._check_positions(POSITION))["data"]
    sense = np.zeros(data.nz + len(data.A), dtype=np.int32)
    sense[data.nz :][data.equality] = 5
    qps = []
    for x in states:
        f, bl, bu, _ = data.vectors(x, 0.0, mpc._bounds())
        qps.append((f, np.concatenate([data.lb, bl]), np.concatenate([data.ub, bu])))
    model = daqp.Model()
    model.settings = DAQP_SETTINGS
    f, lo, hi = qps[0]
    model.setup(data.H, f, data.A, hi, lo, sense)
    mpc.solve(states[0], POSITION, fast=True)  # set the path up
    t_fast, t_bare, sols = [], [], []
    for _ in range(repeats):
        for x, (f, lo, hi) in zip(states, qps, strict=True):
            sol = mpc.solve(x, POSITION, fast=True)
            t_fast.append(sol.solve_time)
            sols.append(sol)
            start = time.perf_counter()
            model.update(f=f, bupper=hi, blower=lo)
            model.solve()
            t_bare.append(time.perf_counter() - start)
    return np.array(t_fast), np.array(t_bare), sols[: len(states)]


def section_resolve(model, states):
    print("1. Re-solve in the loop, paper problem (15 modes, N = 50), 250 closed-loop states")
    fast = build(model, formulation="condensed", solver="DAQP")
    t_fast, t_bare, sols = fast_and_bare_times(fast, states)
    t_sparse, ref = resolve_times(build(model), states)
    err = max(abs(s.cost - r.cost) / r.cost for s, r in zip(sols, ref, strict=True))
    med = float(np.median(t_fast))
    print(f"   median mpc.solve(fast=True)           {ms(med)}")
    print(f"   median bare daqp.Model update+solve   {ms(np.median(t_bare))}   (same QPs)")
    print(f"   median mpc.solve, sparse Clarabel     {ms(np.median(t_sparse))}   (the default)")
    print(f"   ratio fast / bare DAQP                {med / np.median(t_bare):8.2f}")
    print(f"   ratio fast / sparse Clarabel          {med / np.median(t_sparse):8.3f}")
    print(f"   largest relative cost difference to the default: {err:.1e};"
          f" fallbacks {fast.fallbacks}")  # fmt: skip
    print(f"   target median <= 0.5 ms: {_ok(med <= 5e-4)}")
    print()


def section_scaling(quick: bool):
    modes = (15,) if quick else (15, 30, 60)
    horizons = (50, 100, 200) if quick else (50, 100, 200, 500, 1000)
    print("2. Scaling (paper weights and bounds, x0 = sin(πζ), actuator at 0.1; 3 re-solves)")
    print("   time per solve; err = relative cost error against sparse Clarabel at 1e-11")
    head = f"   {'n':>3s} {'N':>5s}  {'default':>11s} {'err':>8s}  {'fast 1st':>11s}"
    print(head + f" {'fast hot':>11s} {'err':>8s}  {'cvxpy DAQP':>11s} {'err':>8s}")
    for n in modes:
        model = modal_model(ReactionDiffusion(kappa=0.15, eta=1.6631), n_modes=n, dt=0.016)
        x0 = model.project(lambda z: np.sin(np.pi * z))
        xs = [x0 * (1 + 1e-3 * k) for k in range(1, 4)]
        for N in horizons:
            truth = build(model, N, solver_opts=TIGHT).solve(x0, POSITION)
            row = f"   {n:3d} {N:5d}"
            default = build(model, N)
            default.solve(x0, POSITION)
            t = [default.solve(x, POSITION).solve_time for x in xs]
            row += f"  {ms(np.median(t))} {_err(default.solve(x0, POSITION), truth)}"
            fast = build(model, N, formulation="condensed", solver="DAQP")
            first = fast.solve(x0, POSITION, fast=True)
            t = [fast.solve(x, POSITION, fast=True).solve_time for x in xs]
            row += f"  {ms(first.solve_time)} {ms(np.median(t))} {_err(first, truth)}"
            if N <= 200:
                fast.solve(x0, POSITION)  # compile
                t = [fast.solve(x, POSITION).solve_time for x in xs]
                row += f"  {ms(np.median(t))} {_err(fast.solve(x0, POSITION), truth)}"
            else:
                row += f"  {'(skipped)':>11s}"
            print(row, flush=True)
    print()


def _err(sol, truth) -> str:
    if not (sol.ok and truth.ok):
        return f"{sol.status[:8]:>8s}"
    return f"{abs(sol.cost - truth.cost) / abs(truth.cost):8.1e}"


def section_compile(model):
    print(f"3. First compile (CVXPY DPP compilation, canon_backend={CANON_BACKEND!r})")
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
    print("4. Condensed formulation per QP solver (median over the 250 closed-loop states)")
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
    quick = "--quick" in sys.argv[1:]
    only_resolve = "--resolve" in sys.argv[1:]
    model = modal_model(ReactionDiffusion(kappa=0.15, eta=1.6631), n_modes=15, dt=0.016)
    print("MMPC benchmark: h = 0.016, actuator at 0.1, the paper's weights (§III)")
    load = ", ".join(f"{v:.1f}" for v in os.getloadavg())
    print(f"load average (1, 5, 15 min): {load} on {os.cpu_count()} cores\n")
    states = closed_loop_states(model)
    section_resolve(model, states)
    if only_resolve:
        return
    section_scaling(quick)
    section_compile(model)
    if not quick:
        section_condensed(model, states)


if __name__ == "__main__":
    main()
