r"""The modal MPC on the plate (issue 25) against independent truth.

* the bar: on a thin strip whose kept modes are the :math:`(j, 0)`, with a box actuator
  across the strip, the plate's problem is the bar's under the exact change of units
  :math:`x = \sqrt{L_2}\,\bar x`, :math:`u = L_2 \bar u` (the same profile, uniform in
  :math:`\zeta_2`, and the same heat per unit of :math:`\zeta_2`), with
  :math:`R = \bar R / L_2`, :math:`\rho = L_2 \bar\rho`, :math:`\sigma = L_2 \bar\sigma`
  and the input bounds times :math:`L_2`: its cost is :math:`L_2` times the bar's and its
  plan :math:`L_2` times the bar's;
* the fast path: the sparse problem solved by Clarabel at tight tolerances;
* Remark 1: a point actuator on the nodal line :math:`\zeta_1 = L_1/2` of the unstable
  mode :math:`(1, 0)` cannot meet the terminal equality (29f).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import workbench as wb
from workbench.modal import Rectangle

KAPPA, ETA, DT = 0.15, 1.6631, 0.016
N, Q, R = 50, 100.0, 0.01
U_BOUNDS, X_BOUNDS = (-9.0, 9.0), (-1.0, 2.0)
TIGHT = {"tol_gap_abs": 1e-11, "tol_gap_rel": 1e-11, "tol_feas": 1e-11}
L2 = 0.05  # (L1/L2)^2 = 400: the 15 modes kept are (j, 0), j = 0..14
PLATE = Rectangle(1.0, 0.6)


@pytest.fixture
def direct_solvers():
    """fast=True goes through DAQP. Skip where it is not installed."""
    pytest.importorskip("daqp")


def bar_and_strip(actuator="box", width=0.06):
    bar = wb.modal_model(wb.ReactionDiffusion(KAPPA, ETA), 15, DT, actuator, width)
    plate_width = 0.0 if actuator == "point" else (width, L2)
    strip = wb.modal_model(
        wb.ReactionDiffusion(KAPPA, ETA, domain=Rectangle(1.0, L2)), 15, DT, actuator, plate_width
    )
    assert (strip.pde.wavenumbers(15)[:, 1] == 0).all()
    return bar, strip


def mpc_pair(bar, strip, formulation, **kw):
    """The bar's problem and the strip's in the units of the module docstring."""
    base = {"horizon": N, "x_bounds": X_BOUNDS, "formulation": formulation, **kw}
    if formulation == "condensed":
        base["solver"] = "DAQP"
    else:
        base["solver_opts"] = TIGHT
    b = wb.build_mmpc(bar, Q=Q, R=R, u_bounds=U_BOUNDS, constraint_point=0.41, **base)
    s = wb.build_mmpc(
        strip, Q=Q, R=R / L2, u_bounds=(L2 * U_BOUNDS[0], L2 * U_BOUNDS[1]),
        constraint_point=(0.41, 0.3 * L2), slack_weight=L2 * 1e5,
        slack_quadratic_weight=L2 * 100.0, **base,
    )  # fmt: skip
    return b, s


@pytest.mark.parametrize(
    ("formulation", "fast", "rel"),
    [("condensed", True, 1e-9), ("sparse", False, 1e-7)],  # certified; interior point
)
@pytest.mark.parametrize("scale", [0.5, 1.0])  # the point constraint inactive / active
def test_the_mpc_on_a_strip_is_the_bar_mpc(formulation, fast, rel, scale, request):
    if fast:
        request.getfixturevalue("direct_solvers")
    bar, strip = bar_and_strip()
    x0_bar = scale * bar.project(lambda z: np.sin(np.pi * z))
    x0 = strip.project(lambda z1, z2: scale * np.sin(np.pi * z1) + 0.0 * z2)
    np.testing.assert_allclose(x0, np.sqrt(L2) * x0_bar, atol=1e-14)
    q1 = np.linspace(0.3, 0.1, N)  # the actuator moves; across the strip, q2 is any
    q = np.column_stack([q1, np.linspace(0.0, L2, N)])
    b, s = mpc_pair(bar, strip, formulation)
    sb, ss = b.solve(x0_bar, q1, fast=fast), s.solve(x0, q, fast=fast)
    assert sb.ok and ss.ok and not (fast and (sb.fallback or ss.fallback))
    assert ss.cost == pytest.approx(L2 * sb.cost, rel=rel)
    np.testing.assert_allclose(ss.u, L2 * sb.u, rtol=0, atol=rel * L2 * np.abs(sb.u).max())
    np.testing.assert_allclose(ss.constraint_value, sb.constraint_value, atol=rel * 2.0)
    assert ss.positions.shape == (N, 2) and ss.t.shape == (N + 1,)
    if scale == 1.0:  # from sin(pi zeta) the lower bound binds (the paper's start)
        assert sb.constraint_value.min() < X_BOUNDS[0] + 1e-6, sb.constraint_value.min()


# -- the fast path against the sparse problem, a moving actuator in the plane ---------
@pytest.fixture(scope="module")
def plate_model():
    return wb.modal_model(wb.ReactionDiffusion(KAPPA, ETA, domain=PLATE), 20, DT)


def plate_mpc(model, **kw):
    args = {
        "horizon": N, "Q": Q, "R": R, "u_bounds": U_BOUNDS, "x_bounds": X_BOUNDS,
        "constraint_point": (0.41, 0.3),
    }  # fmt: skip
    args.update(kw)
    return wb.build_mmpc(model, **args)


CIRCLE = np.column_stack(
    [0.5 + 0.3 * np.cos(np.linspace(0, np.pi, N)), 0.3 + 0.2 * np.sin(np.linspace(0, np.pi, N))]
)
CASES = {
    "fixed point": {"positions": (0.2, 0.15), "scale": 0.5},
    "moving along an arc": {"positions": CIRCLE, "scale": 1.0},
    "moving, with Δu": {"positions": CIRCLE[::-1], "scale": 0.7, "du_weight": 0.1, "du_max": 3.0},
    "hard constraint": {"positions": CIRCLE, "scale": 0.6, "slack_weight": math.inf},
}


@pytest.mark.usefixtures("direct_solvers")
@pytest.mark.parametrize("case", list(CASES))
def test_fast_path_equals_the_sparse_problem_on_the_plate(plate_model, case):
    kw = dict(CASES[case])
    positions, scale = kw.pop("positions"), kw.pop("scale")
    x0 = scale * plate_model.project(lambda z1, z2: np.sin(np.pi * z1) * (1.0 + z2))
    fast_mpc = plate_mpc(plate_model, formulation="condensed", solver="DAQP", **kw)
    fast = fast_mpc.solve(x0, positions, u_prev=0.5, fast=True)
    ref = plate_mpc(plate_model, solver_opts=TIGHT, **kw).solve(x0, positions, u_prev=0.5)
    assert fast.ok and ref.ok and not fast.fallback
    assert fast.cost == pytest.approx(ref.cost, rel=1e-8)
    np.testing.assert_allclose(fast.u, ref.u, atol=1e-6 * np.abs(ref.u).max())
    np.testing.assert_allclose(fast.slack, ref.slack, atol=1e-6)
    # the plan is the plate model's own open loop
    x = plate_model.simulate(x0, fast.u, np.broadcast_to(positions, (N, 2)))
    np.testing.assert_allclose(fast.x, x, atol=1e-9 * np.abs(x).max())
    assert fast_mpc.solve(x0, positions, u_prev=0.5, fast=True).cost == fast.cost  # cached path


# -- Remark 1 on the plate ------------------------------------------------------------
@pytest.mark.parametrize(("formulation", "fast"), [("sparse", False), ("condensed", True)])
def test_a_point_on_a_nodal_line_of_an_unstable_mode_is_infeasible(
    plate_model, formulation, fast, request
):
    if fast:
        request.getfixturevalue("direct_solvers")
    jk = PLATE.mode_indices(20)
    unstable = jk[: plate_model.n_unstable].tolist()
    assert unstable == [[0, 0], [1, 0]]
    assert PLATE.nodal_lines(2)[1] == ((1, 0.5),)  # mode (1, 0) vanishes on zeta_1 = 0.5
    x0 = 0.5 * plate_model.project(lambda z1, z2: np.sin(np.pi * z1) + 0.0 * z2)
    x0[1] = 0.1  # mode (1, 0) is unstable and blind from the line
    mpc = plate_mpc(plate_model, formulation=formulation, solver="DAQP" if fast else "CLARABEL")
    line = np.column_stack([np.full(N, 0.5), np.linspace(0.05, 0.55, N)])  # along the line
    for positions in ((0.5, 0.2), line):
        sol = mpc.solve(x0, positions, fast=fast)
        assert sol.status == "infeasible" and sol.cost == math.inf and not sol.ok
        assert sol.u is None and "node" in sol.hint and "[1]" in sol.hint
        with pytest.raises(wb.InfeasibleError):
            sol.raise_for_status()
    assert mpc.solve(x0, (0.45, 0.2), fast=fast).ok  # off the line


# -- bad input ------------------------------------------------------------------------
def test_the_plate_mpc_refuses_bad_positions_and_points(plate_model):
    mpc = plate_mpc(plate_model)
    x0 = np.zeros(20)
    for bad in [(1.2, 0.3), np.full((N, 2), 0.7), [[0.2, -0.1]] * N]:  # outside the plate
        with pytest.raises(ValueError, match="positions"):
            mpc.solve(x0, bad)
    for bad in [0.3, np.full(N, 0.3), np.full((N - 1, 2), 0.3), np.full((N, 3), 0.3)]:
        with pytest.raises(ValueError, match="positions"):
            mpc.solve(x0, bad)
    with pytest.raises(ValueError, match="constraint_point"):
        plate_mpc(plate_model, constraint_point=(0.4, 0.9))
    with pytest.raises(ValueError, match="constraint_point"):
        plate_mpc(plate_model, constraint_point=0.41)
    with pytest.raises(ValueError, match="constraint_point"):
        plate_mpc(plate_model, constraint_point=[(0.4, 0.3), (0.2, 0.1)])
