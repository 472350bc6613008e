r"""The policy (30) and the closed loop on the plate (issue 25) against independent truth.

* the bar: on a strip :math:`[0, 1] \times [0, L_2]` whose kept modes are all
  :math:`(j, 0)`, with an actuator uniform in :math:`\zeta_2` and a gantry whose first
  axis is the bar's arm (the second has no spring, and the candidates share
  :math:`\zeta_2 = L_2/2`), the policy's decisions and the closed loop are the bar's
  under the exact change of units of ``tests/test_mpc_plate.py``: modal state
  :math:`\times\sqrt{L_2}`, input :math:`\times L_2`, :math:`R/L_2`, input bounds,
  :math:`\rho`, :math:`\sigma` and the transfer weight :math:`\times L_2`; the bar's
  side runs the bar's own code path (a Scenario's table, its SwitchingPolicy);
* a diagonal gantry: each transfer costs the sum of its axes' 1-D DMOC costs;
* Remark 1: on a 3×3 grid of Rectangle(1, 0.6) with three unstable modes, the centre
  lies on the nodal lines of (1, 0) and (0, 1): a warning, and the policy records
  staying there as infeasible with that reason, never as a cost;
* the Q1 plant: the switching loop stabilizes from the centre, and keeps the point
  constraint;
* bad input.
"""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest

import workbench as wb
from workbench.loop import closed_loop
from workbench.modal import Rectangle
from workbench.plant import ModalPlant, PlateFiniteElementPlant
from workbench.policy import (
    NodalLineWarning,
    PlateStudy,
    SwitchingPolicy,
    plate_transfer_table,
    simulate_plate,
    transfer_table,
)

pytest.importorskip("daqp")

KAPPA, ETA, DT = 0.15, 1.6631, 0.016
L2 = 0.05  # (L1/L2)^2 = 400: the first 20 modes are (j, 0)
N, ND, W = 30, 10, 1e-5
R, U, X = 0.01, (-9.0, 9.0), (-1.0, 2.0)
RHO, SIGMA = 1e5, 100.0


def bar_side(actuator, width, steps):
    """The bar's loop on the bar's own code path (Scenario, transfer_table, SwitchingPolicy)."""
    sc = dataclasses.replace(
        wb.paper_scenario(),
        horizon=N,
        dmoc_steps=ND,
        positions=(0.1, 0.3, 0.5),
        start_position=0.5,
        transfer_weight=W,
        n_modes=12,
    )
    model = wb.modal_model(sc.pde, 12, DT, actuator, width)
    mpc = wb.build_mmpc(
        model, N, sc.Q, R, U, X, sc.constraint_point, slack_weight=RHO,
        slack_quadratic_weight=SIGMA, formulation="condensed", solver="DAQP",
    )  # fmt: skip
    policy = SwitchingPolicy(sc, mpc, transfer_table(sc), fast=True)
    plant = ModalPlant(sc.pde, DT, 20)
    x0 = lambda z: np.cos(np.pi * z) + 0.3  # noqa: E731  (mode-1 content: 0.5 must move)
    hist = closed_loop(
        mpc, plant, x0, steps, policy, decisions=lambda: policy.decisions, fast=True
    )
    return sc, hist


@pytest.mark.parametrize(("actuator", "width"), [("point", 0.0), ("box", 0.06)])
def test_the_policy_on_a_strip_is_the_bars(actuator, width):
    steps = 40
    sc, bar = bar_side(actuator, width, steps)
    strip = Rectangle(1.0, L2)
    pde = wb.ReactionDiffusion(KAPPA, ETA, domain=strip)
    plate_width = 0.0 if actuator == "point" else (width, L2)
    model = wb.modal_model(pde, 12, DT, actuator, plate_width)
    assert (pde.wavenumbers(20)[:, 1] == 0).all()
    mpc = wb.build_mmpc(
        model, N, sc.Q, R / L2, (L2 * U[0], L2 * U[1]), X, (sc.constraint_point, L2 / 3),
        slack_weight=L2 * RHO, slack_quadratic_weight=L2 * SIGMA,
        formulation="condensed", solver="DAQP",
    )  # fmt: skip
    arm = wb.Arm.gantry(
        mass=[sc.arm_mass, 3.0], damping=[sc.arm_damping, 0.5], stiffness=[sc.arm_stiffness, 0.0]
    )
    points = [(p, L2 / 2) for p in sc.positions]
    with pytest.warns(NodalLineWarning, match=r"\(0\.5, 0\.025\).*zeta_1 = 0\.5"):
        study = PlateStudy(mpc, arm, points, (0.5, L2 / 2), ND, transfer_weight=L2 * W)
    hist = simulate_plate(
        study, ModalPlant(pde, DT, 20), lambda z1, z2: np.cos(np.pi * z1) + 0.3 + 0 * z2, steps
    )
    rel = 1e-8
    assert hist.position.shape == (steps, 2)
    np.testing.assert_allclose(hist.position[:, 0], bar.position, rtol=0, atol=rel)
    np.testing.assert_allclose(hist.position[:, 1], L2 / 2, rtol=0, atol=rel * L2)
    np.testing.assert_allclose(hist.u, L2 * bar.u, rtol=0, atol=rel * L2 * np.abs(bar.u).max())
    np.testing.assert_allclose(hist.modes, np.sqrt(L2) * bar.modes, rtol=0, atol=rel * np.sqrt(L2))
    np.testing.assert_allclose(hist.l2_norm, np.sqrt(L2) * bar.l2_norm, rtol=rel)
    np.testing.assert_allclose(hist.constraint_value, bar.constraint_value, rtol=0, atol=rel)
    assert hist.cost == pytest.approx(L2 * bar.cost, rel=rel)
    assert len(hist.decisions) == len(bar.decisions) > 1
    assert bar.decisions[0].moves  # the bar's arm leaves 0.5 (Remark 1)
    for d, b in zip(hist.decisions, bar.decisions, strict=True):
        assert d.step == b.step and d.choice == (b.choice, L2 / 2)
        for c, cb in zip(d.candidates, b.candidates, strict=True):
            assert c.position == (cb.position, L2 / 2) and c.feasible == cb.feasible
            if cb.feasible:
                assert c.mpc_cost == pytest.approx(L2 * cb.mpc_cost, rel=rel)
                assert c.dmoc_cost == pytest.approx(cb.dmoc_cost, rel=1e-6)
                assert c.score == pytest.approx(L2 * cb.score, rel=rel)
            else:
                assert "Remark 1" in c.reason and "Remark 1" in cb.reason


def test_a_diagonal_gantrys_transfer_costs_the_sum_of_its_axes():
    """The gantry's table against the 1-D DMOC of each axis, solved alone."""
    masses, dampings, springs = (800.0, 50.0), (0.01, 2.0), (20.0, 5.0)
    arm = wb.Arm.gantry(mass=list(masses), damping=list(dampings), stiffness=list(springs))
    points = np.array([[0.2, 0.1], [0.7, 0.4], [0.5, 0.5]])
    tab = plate_transfer_table(arm, points, ND, DT, plate=Rectangle(1.0, 0.6))
    axes = [
        wb.Arm(mass=m, damping=c, stiffness=k)
        for m, c, k in zip(masses, dampings, springs, strict=True)
    ]
    for j, pj in enumerate(points):
        for i, pi in enumerate(points):
            alone = [wb.build_dmoc(a, pj[d], pi[d], ND, DT).solve() for d, a in enumerate(axes)]
            total = alone[0].cost + alone[1].cost
            assert tab.cost[j, i] == pytest.approx(total, rel=1e-7)
            q = tab.trajectory[j][i]
            assert q.shape == (ND + 1, 2)
            for d in range(2):
                scale = max(np.abs(alone[d].q).max(), 1.0)
                np.testing.assert_allclose(q[:, d], alone[d].q, rtol=0, atol=1e-8 * scale)


PLATE = Rectangle(1.0, 0.6)
GRID = [(a, b) for a in (0.25, 0.5, 0.75) for b in (0.15, 0.3, 0.45)]
CENTRE = (0.5, 0.3)


def plate_study(start=CENTRE, positions=GRID, **kw):
    # kappa = 0.05: lambda_10 = 1.17, lambda_01 = 0.29 > 0 > lambda_11 = -0.19
    pde = wb.ReactionDiffusion(0.05, ETA, domain=PLATE)
    model = wb.modal_model(pde, 10, DT)
    mpc = wb.build_mmpc(
        model, N, 100.0, 0.01, U, X, (0.41, 0.55), formulation="condensed", solver="DAQP"
    )
    arm = wb.Arm.gantry(mass=[1000.0, 1000.0], damping=0.01, stiffness=[20.0, 20.0])
    args = {"dmoc_steps": ND, "transfer_weight": W, **kw}
    return PlateStudy(mpc, arm, positions, start, **args)


def x0_plate(z1, z2):
    return 0.6 * np.cos(np.pi * z1) + 0.4 * np.cos(np.pi * z2 / 0.6) + 0.2 + 0.0 * z1 * z2


def test_the_centre_of_a_grid_is_refused_by_remark_1():
    with pytest.warns(NodalLineWarning) as record:
        study = plate_study()
    # five of the nine lie on a nodal line: the middle column and the middle row
    assert len(record) == 5
    texts = [str(w.message) for w in record]
    assert any(re.search(r"\(0\.5, 0\.3\).*\(1, 0\).*zeta_1 = 0\.5", t) for t in texts)
    assert all(w.filename == __file__ for w in record)  # they point at the caller's line
    model = study.model
    jk = model.pde.wavenumbers(model.n_modes)[: model.n_unstable].tolist()
    assert jk == [[0, 0], [1, 0], [0, 1]]  # three unstable modes
    centre = [r for r in study.unstable_nodes(x0_plate) if r["position"] == CENTRE]
    assert sorted(r["indices"] for r in centre) == [(0, 1), (1, 0)]
    lines = {r["indices"]: r["lines"] for r in centre}
    assert lines[(1, 0)] == ((1, 0.5),) and lines[(0, 1)] == ((2, 0.3),)
    assert all(abs(r["content"]) > 0.1 for r in centre)
    # controllability of the unstable modes: zero exactly on a nodal line (Remark 1)
    ctrl = study.controllability()
    on_line = [p[0] == 0.5 or p[1] == 0.3 for p in GRID]
    assert np.all(ctrl[on_line] == 0.0) and np.all(ctrl[~np.array(on_line)] > 0.0)
    hist = simulate_plate(study, ModalPlant(study.model.pde, DT, 40), x0_plate, 12)
    first = hist.decisions[0]
    stay = next(c for c in first.candidates if c.position == CENTRE)
    assert not stay.feasible and stay.score == np.inf
    assert "Remark 1" in stay.reason and "(1, 0)" in stay.reason and "(0, 1)" in stay.reason
    assert first.moves
    assert all(d.choice != CENTRE for d in hist.decisions)
    assert not np.any(np.all(hist.position[1:] == CENTRE, axis=1))


def test_the_closed_loop_on_the_q1_plant_stabilizes_and_keeps_the_constraint():
    with pytest.warns(NodalLineWarning):
        study = plate_study()
    plant = PlateFiniteElementPlant(PLATE, 0.05, ETA, DT, n_nodes=(21, 15))
    hist = simulate_plate(study, plant, x0_plate, 200)
    assert hist.position.shape == (200, 2) and hist.decisions[0].moves
    assert hist.z.shape == (21 * 21, 2) and hist.profile.shape == (201, 21 * 21)
    assert hist.l2_norm[-1] < 0.15 * hist.l2_norm[0]
    # the plant's x(zeta_c) within the bounds, to the solver's tolerance and spillover
    assert hist.worst_violation(X) <= 1e-6 * max(abs(X[0]), abs(X[1]))
    assert np.all(np.abs(hist.u) <= U[1] + 1e-7)


@pytest.mark.filterwarnings("ignore::workbench.policy.nodes.NodalLineWarning")
@pytest.mark.parametrize(
    ("positions", "match"),
    [
        ([(0.5, 0.3), (1.2, 0.3)], "positions must lie in the plate"),
        ([(0.5, 0.3), (0.2, -0.1)], "positions must lie in the plate"),
        ([0.5, 0.3], r"positions must .*shape \(k, 2\)"),
        ([(0.5, 0.3, 0.1)], r"positions must .*shape \(k, 2\)"),
        ([(0.5, 0.3), (0.5, 0.3)], "positions must be distinct"),
    ],
)
def test_bad_candidates(positions, match):
    with pytest.raises(ValueError, match=match):
        plate_study(positions=positions)


@pytest.mark.filterwarnings("ignore::workbench.policy.nodes.NodalLineWarning")
def test_bad_start_arm_and_plant():
    with pytest.raises(ValueError, match="start_position"):
        plate_study(start=(0.1, 0.1))
    with pytest.raises(ValueError, match="arm"):
        dataclasses.replace(plate_study(), arm=wb.Arm(mass=1.0))
    study = plate_study()
    bar_plant = ModalPlant(wb.ReactionDiffusion(KAPPA, ETA), DT, 20)
    with pytest.raises(ValueError, match="plant"):
        simulate_plate(study, bar_plant, x0_plate, 3)
