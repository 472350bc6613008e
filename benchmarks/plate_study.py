r"""Time the plate study of issue 25 (the policy (30) on a heated plate), warm, and its growth.

Run: ``.venv/bin/python benchmarks/plate_study.py [--quick | --busy]``.

The study: the PDE on ``Rectangle(1, 0.6)`` (Neumann), :math:`\kappa = 0.05`,
:math:`\eta = 1.6631` (the bar's), so that three modes are unstable: :math:`\lambda_{00} =
1.66`, :math:`\lambda_{10} = 1.17`, :math:`\lambda_{01} = 0.29`, and
:math:`\lambda_{11} = -0.20` is the first stable one. 30 modes (they end between
:math:`(2, 4)` and :math:`(7, 0)`, not inside a repeated eigenvalue), :math:`h = 0.016`,
the bar's paper study otherwise: :math:`N = 50`, :math:`Q = 100`, :math:`R = 0.01`,
:math:`u \in [-9, 9]`, :math:`x(\zeta_c) \in [-1, 2]` at :math:`\zeta_c = (0.41, 0.55)`,
:math:`N_d = 25`, :math:`w = 10^{-5}`; a gantry (mass 1000, damping 0.01, stiffness 20
per axis); 9 candidates on the 3×3 grid :math:`\{0.2, 0.45, 0.8\} \times \{0.1, 0.25,
0.5\}`, which avoids the unstable modes' nodal lines :math:`\zeta_1 = 0.5` (mode
(1, 0)) and :math:`\zeta_2 = 0.3` (mode (0, 1)) — a centred grid would put 5 of its 9
points on them, and the policy would report those infeasible by Remark 1 (the printed
count of infeasible candidate evaluations says none is); start at (0.2, 0.1); the Q1
plant (:class:`~workbench.plant.plate.PlateFiniteElementPlant`) on 41 × 41 nodes;
250 samples (4 time units).

1. Build phases (cold), the first switching run (which builds every actuator path's QP
   and DAQP model), then the same run warm, three times, split into MPC solves, plant
   steps, the plant's read-out (the modal state each sample; the record of the run after
   it) and the rest (the policy, bookkeeping). The MPC is the condensed
   formulation solved by DAQP with its certified fast path (``PlateStudy.fast`` is
   true for ``formulation="condensed"``, and :func:`~workbench.policy.plate.simulate_plate`
   passes it on). Target (issue 25): at most 3 s warm, on this 2-core machine.
2. The reference, in the same process: the same study with the sparse CVXPY problem and
   Clarabel (``formulation="sparse"``, the default; ``PlateStudy.fast`` is then false and
   every solve goes through CVXPY). It is slow, so it runs the first ``REF_STEPS`` = 50
   samples (warm: its DPP problem compiled first), against the fast study on the same 50
   samples; its 250-sample time is estimated as its mean solve time times the fast
   run's number of solves, plus the fast run's plant steps, read-out and rest. The decisions and
   inputs of both are compared.
3. Growth: the warm run for n_modes in {10, 20, 30, 40} on the 41 × 41 grid, and for
   grids 21², 41², 61², 81² at 30 modes: time per phase (MPC solves, plant steps,
   read-out, the DMOC table — built once per study, cold, not part of the run — and the
   rest). ``--quick``: 50 samples here.

``--busy``: section 1's warm run quiet and then with the other core spinning
(:func:`busy_machine.spin`), and the slowdown. Nothing is asserted; the load averages
(1, 5, 15 min) are printed at each section, as other jobs share the machine. BLAS is
limited to one thread (small dense products; on 2 cores extra threads only contend).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import multiprocessing as mp  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

import workbench as wb  # noqa: E402
from workbench.modal import Rectangle  # noqa: E402
from workbench.plant import PlateFiniteElementPlant  # noqa: E402
from workbench.policy import NodalLineWarning, PlateStudy, simulate_plate  # noqa: E402

PLATE = Rectangle(1.0, 0.6)
KAPPA, ETA, DT = 0.05, 1.6631, 0.016
N_MODES, N_NODES, HORIZON, STEPS, REF_STEPS = 30, 41, 50, 250, 50
Q, R, U, X, ZETA_C = 100.0, 0.01, (-9.0, 9.0), (-1.0, 2.0), (0.41, 0.55)
DMOC_STEPS, WEIGHT = 25, 1e-5
GRID = tuple((a, b) for a in (0.2, 0.45, 0.8) for b in (0.1, 0.25, 0.5))
START = GRID[0]
MODES, GRIDS = (10, 20, 30, 40), (21, 41, 61, 81)
TARGET = 3.0
#: the plant's read-outs in the loop: modal state each sample, the record after the loop
READ_OUT = ("initial_state", "modal_coordinates", "profile", "point_value", "l2_norm")


def x0_plate(z1, z2):
    """The initial profile: content in each unstable mode."""
    return 0.6 * np.cos(np.pi * z1) + 0.4 * np.cos(np.pi * z2 / 0.6) + 0.2 + 0.0 * z1 * z2


class Timed:
    """Wrap a method of an object and add up the time spent in it."""

    def __init__(self, obj, name: str) -> None:
        self.inner = getattr(obj, name)
        self.reset()
        setattr(obj, name, self)

    def __call__(self, *args, **kwargs):
        t0 = time.perf_counter()
        try:
            return self.inner(*args, **kwargs)
        finally:
            self.times.append(time.perf_counter() - t0)

    def reset(self) -> None:
        self.times = []

    @property
    def seconds(self) -> float:
        return float(sum(self.times))


def clock(fn):
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def load() -> str:
    if not hasattr(os, "getloadavg"):
        return "load average n/a"
    return "load average " + ", ".join(f"{v:.2f}" for v in os.getloadavg())


def build(n_modes: int = N_MODES, n_nodes: int = N_NODES, formulation: str = "condensed"):
    """The study and its plant, and the time of each build phase (cold)."""
    phases = {}
    pde = wb.ReactionDiffusion(KAPPA, ETA, domain=PLATE)
    model, phases["model"] = clock(lambda: wb.modal_model(pde, n_modes, DT))
    solver = "DAQP" if formulation == "condensed" else "CLARABEL"
    mpc, phases["mpc"] = clock(
        lambda: wb.build_mmpc(
            model, HORIZON, Q, R, U, X, ZETA_C, formulation=formulation, solver=solver
        )
    )
    arm = wb.Arm.gantry(mass=[1000.0, 1000.0], damping=0.01, stiffness=[20.0, 20.0])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        study, phases["study"] = clock(
            lambda: PlateStudy(mpc, arm, GRID, START, DMOC_STEPS, transfer_weight=WEIGHT)
        )
    nodal = sum(issubclass(w.category, NodalLineWarning) for w in caught)
    plant, phases["plant"] = clock(lambda: PlateFiniteElementPlant(PLATE, KAPPA, ETA, DT, n_nodes))
    _, phases["table"] = clock(lambda: study.table)
    return study, plant, phases, nodal


class Run:
    """One closed-loop run of a study, split into its phases."""

    def __init__(self, study, plant, steps: int) -> None:
        solve, step = Timed(study.mpc, "solve"), Timed(plant, "step")
        reads = [Timed(plant, name) for name in READ_OUT]
        try:
            self.hist, self.total = clock(lambda: simulate_plate(study, plant, x0_plate, steps))
        finally:
            del study.mpc.solve, plant.step  # back to the class's methods
            for name in READ_OUT:
                delattr(plant, name)
        self.solves, self.n_solves = solve.seconds, len(solve.times)
        self.median = float(np.median(solve.times)) if solve.times else float("nan")
        self.plant, self.n_steps = step.seconds, len(step.times)
        self.read = sum(r.seconds for r in reads)
        self.rest = self.total - self.solves - self.plant - self.read
        cands = [c for d in self.hist.decisions for c in d.candidates]
        self.infeasible = sum(not c.feasible for c in cands)
        self.evaluations = len(cands)


def warm(study, plant, steps: int, repeat: int = 3) -> tuple[Run, list[float]]:
    """``repeat`` warm runs; the fastest, and every total."""
    runs = [Run(study, plant, steps) for _ in range(repeat)]
    return min(runs, key=lambda r: r.total), [r.total for r in runs]


def ms(seconds: float) -> str:
    return f"{1e3 * seconds:8.1f} ms"


def section_study():
    print(
        f"1. The plate study: {N_MODES} modes, N = {HORIZON}, 9 candidates, Q1 plant "
        f"{N_NODES} x {N_NODES}, {STEPS} samples ({STEPS * DT:g} time units); {load()}"
    )
    study, plant, phases, nodal = build()
    model = study.model
    jk = model.pde.wavenumbers(model.n_modes)[: model.n_unstable].tolist()
    print(f"   unstable modes {jk}, eigenvalues {np.round(model.eigenvalues[:4], 3).tolist()}")
    print(f"   nodal-line warnings for the grid: {nodal}")
    print("   build (cold)")
    for name, s in phases.items():
        print(f"     {name:<24s} {ms(s)}")
    first = Run(study, plant, STEPS)
    print(f"   first switching run (builds every path) {ms(first.total)}")
    best, totals = warm(study, plant, STEPS)
    print("   warm run (best of 3)")
    print(
        f"     total                  {ms(best.total)}   (runs: "
        f"{', '.join(f'{t:.2f}' for t in totals)} s)"
    )
    print(
        f"     MPC solves ({best.n_solves:5d})     {ms(best.solves)}   "
        f"median {1e3 * best.median:.3f} ms"
    )
    print(f"     plant steps ({best.n_steps:4d})     {ms(best.plant)}")
    print(f"     plant read-out         {ms(best.read)}   (modal state, the record)")
    print(f"     policy, bookkeeping    {ms(best.rest)}")
    h = best.hist
    print(
        f"     decisions {len(h.decisions)}, candidate evaluations {best.evaluations}, "
        f"infeasible {best.infeasible}, certified fallbacks {h.fallbacks}"
    )
    print(f"     cost {h.cost:.6g}, ||x(T)|| / ||x(0)|| = {h.l2_norm[-1] / h.l2_norm[0]:.3f}")
    verdict = "meets" if best.total <= TARGET else "MISSES"
    print(f"   {verdict} the {TARGET:g} s target (warm, best of 3); {load()}\n")
    return study, plant, phases, best


def section_reference(study, plant, best_fast):
    print(f"2. Reference: the same study, sparse CVXPY problem + Clarabel; {load()}")
    ref, ref_plant, ref_phases, _ = build(formulation="sparse")
    print(f"   build (cold): mpc {ms(ref_phases['mpc'])}")
    _, t_compile = clock(lambda: Run(ref, ref_plant, 2))
    print(f"   first 2 samples (DPP compile, first solves) {ms(t_compile)}")
    r = Run(ref, ref_plant, REF_STEPS)
    f, _ = warm(study, plant, REF_STEPS, repeat=2)
    print(f"   first {REF_STEPS} samples, warm")
    print(
        f"     sparse Clarabel        {ms(r.total)}   ({r.n_solves} solves, median "
        f"{1e3 * r.median:.2f} ms, plant {ms(r.plant).strip()}, "
        f"read-out {ms(r.read).strip()}, rest {ms(r.rest).strip()})"
    )
    print(
        f"     condensed DAQP fast    {ms(f.total)}   ({f.n_solves} solves, median "
        f"{1e3 * f.median:.3f} ms)"
    )
    print(
        f"     ratio fast / sparse    {f.total / r.total:8.3f}   "
        f"(MPC solves alone {f.solves / r.solves:.4f})"
    )
    du = np.max(np.abs(r.hist.u - f.hist.u)) / max(np.max(np.abs(r.hist.u)), 1.0)
    same = [a.choice for a in r.hist.decisions] == [b.choice for b in f.hist.decisions]
    print(f"     same decisions: {same}; largest input difference {du:.1e} (relative)")
    mean = r.solves / max(r.n_solves, 1)
    est = mean * best_fast.n_solves + best_fast.plant + best_fast.read + best_fast.rest
    print(
        f"   estimated {STEPS}-sample sparse study: {est:.1f} s ({best_fast.n_solves} solves "
        f"x {1e3 * mean:.2f} ms mean + the fast run's plant, read-out and rest); "
        f"ratio fast / sparse {best_fast.total / est:.3f}"
    )
    print(f"   {load()}\n")


def growth_row(label: str, study, plant, phases, steps: int, best: Run | None = None) -> None:
    if best is None:
        Run(study, plant, steps)  # builds every path
        best, _ = warm(study, plant, steps, repeat=2)
    print(
        f"   {label:<12s} {best.total:7.2f} s {best.solves:7.2f} s ({best.n_solves:5d}, "
        f"{1e3 * best.median:6.3f} ms) {best.plant:7.3f} s {best.read:8.3f} s "
        f"{phases['table']:7.3f} s {best.rest:7.3f} s"
    )


def section_growth(steps: int, base=None) -> None:
    print(f"3. Growth: warm run of {steps} samples (best of 2), per phase; {load()}")
    header = (
        f"   {'':<12s} {'total':>9s} {'MPC solves (count, median)':>28s} "
        f"{'plant':>9s} {'read-out':>10s} {'DMOC table':>10s} {'rest':>9s}"
    )
    for title, configs in (
        (f"modes, grid {N_NODES} x {N_NODES}", [(n, N_NODES) for n in MODES]),
        (f"grid, {N_MODES} modes", [(N_MODES, g) for g in GRIDS]),
    ):
        print(f"   by {title}")
        print(header)
        for n, g in configs:
            label = f"{n} modes" if title.startswith("modes") else f"{g} x {g}"
            if base is not None and (n, g) == (N_MODES, N_NODES) and steps == STEPS:
                growth_row(label, *base)  # section 1's measurement
                continue
            study, plant, phases, _ = build(n, g)
            growth_row(label, study, plant, phases, steps)
    print(f"   {load()}\n")


def section_busy(study, plant) -> None:
    from busy_machine import spin  # noqa: PLC0415 (sets BLAS threads only before numpy)

    print(f"busy: the warm study, quiet and with the other core loaded; {load()}")
    quiet, _ = warm(study, plant, STEPS, repeat=2)
    print(f"   quiet   {quiet.total:6.2f} s (best of 2); {load()}")
    busy = mp.get_context("spawn").Process(target=spin, args=(120.0,))
    busy.start()
    try:
        time.sleep(0.5)
        loaded, _ = warm(study, plant, STEPS, repeat=2)
    finally:
        busy.terminate()  # the process this benchmark started
        busy.join()
    print(f"   loaded  {loaded.total:6.2f} s (best of 2); {load()}")
    print(f"   slowdown loaded / quiet {loaded.total / quiet.total:5.2f}\n")


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    warnings.filterwarnings("ignore", category=NodalLineWarning)
    t0 = time.perf_counter()
    study, plant, phases, best = section_study()
    if "--busy" in argv:
        section_busy(study, plant)
        return
    section_reference(study, plant, best)
    steps = 50 if "--quick" in argv else STEPS
    section_growth(steps, base=(study, plant, phases, STEPS, best))
    print(f"benchmark wall time {time.perf_counter() - t0:.0f} s; {load()}")


if __name__ == "__main__":
    main()
