"""The actuator activation policy (30) and the paper's closed-loop study."""

import dataclasses

import numpy as np
import pytest

import workbench as wb
from workbench.policy.switching import Study, simulate, transfer_table
from workbench.reference.arm import min_energy_cost
from workbench.reference.mpc import batch_lq_gain

STEPS = 250  # the paper's 4 time units at h = 0.016


@pytest.fixture(scope="module")
def paper():
    sc = wb.paper_scenario()
    study = Study(sc)
    return sc, study, simulate(sc, STEPS, "switching", study=study)


def test_transfer_table_matches_the_continuous_optimum():
    """J_dmoc of every ordered pair against the Gramian minimum energy (an O(h²) method)."""
    sc = wb.paper_scenario()
    tab = transfer_table(sc)
    arm = wb.Arm(mass=sc.arm_mass, damping=sc.arm_damping, stiffness=sc.arm_stiffness)
    m = len(sc.positions)
    assert tab.cost.shape == (m, m)
    for j, pj in enumerate(sc.positions):
        for i, pi in enumerate(sc.positions):
            q = tab.trajectory[j][i]
            assert q[0] == pytest.approx(pj) and q[-1] == pytest.approx(pi)
            # α = 1/2 converges at second order; N_d = 25 gives an error of ~1e-3.
            exact = min_energy_cost(arm, pj, 0.0, pi, 0.0, sc.transfer_time)
            assert tab.cost[j, i] == pytest.approx(exact, rel=5e-3)
        # Staying is holding against the spring: about ½ (K p)² T, the cost of a constant
        # holding force (the optimum undercuts it by O((ωT)²), ωT ≈ 0.06 here).
        hold = 0.5 * (sc.arm_stiffness * pj) ** 2 * sc.transfer_time
        assert tab.cost[j, j] == pytest.approx(hold, rel=1e-2)


def test_first_decision_rescored_by_a_second_method(paper):
    """Re-score every candidate of the first decision independently: the MPC with the
    sparse formulation and Clarabel (the run uses the condensed QP and DAQP) along paths
    rebuilt here from the DMOC table, and J_dmoc from the continuous Gramian optimum."""
    sc, study, hist = paper
    d = hist.decisions[0]
    N, Nd = sc.horizon, sc.dmoc_steps
    sparse = wb.build_mmpc(
        study.model, N, sc.Q, sc.R, sc.u_bounds, sc.x_bounds, sc.constraint_point,
        slack_weight=sc.slack_weight, slack_quadratic_weight=sc.slack_quadratic_weight,
        formulation="sparse", solver="CLARABEL",
    )  # fmt: skip
    arm = wb.Arm(mass=sc.arm_mass, damping=sc.arm_damping, stiffness=sc.arm_stiffness)
    j = sc.positions.index(d.current)
    scores = []
    for i, c in enumerate(d.candidates):
        if i == j:
            path = np.full(N, d.current)
        else:
            q = study.table.trajectory[j][i]
            path = np.concatenate([q[:Nd], np.full(N - Nd, c.position)])
        sol = sparse.solve(hist.modes[:, 0], path)
        assert sol.ok == c.feasible
        exact = min_energy_cost(arm, d.current, 0.0, c.position, 0.0, sc.transfer_time)
        assert c.dmoc_cost == pytest.approx(exact, rel=5e-3)
        if c.feasible:
            assert c.mpc_cost == pytest.approx(sol.cost, rel=1e-5)
        scores.append(sol.cost + sc.transfer_weight * exact if sol.ok else np.inf)
    assert d.choice == sc.positions[int(np.argmin(scores))]


def test_every_decision_chooses_a_feasible_minimum(paper):
    sc, study, hist = paper
    assert hist.decisions, "the policy must record its decisions"
    tab, w = study.table, sc.transfer_weight
    for d in hist.decisions:
        chosen = next(c for c in d.candidates if c.position == d.choice)
        assert chosen.feasible
        if len(d.candidates) == 1:  # pruned: staying beats every move's transfer cost alone
            j = tab.index(d.current)
            assert d.choice == d.current
            assert chosen.score <= w * min(
                tab.cost[j, i] for i in range(len(sc.positions)) if i != j
            )
            continue
        assert [c.position for c in d.candidates] == list(sc.positions)
        assert all(chosen.score <= c.score for c in d.candidates)
    assert len(hist.decisions[0].candidates) == len(sc.positions)  # the first one in full


def test_the_plant_follows_the_committed_transfer(paper):
    """The actuator applied at each step is the DMOC node the MPC assumed for it: q_0 …
    q_{N_d-1} during the transfer, then the target from the arrival step on."""
    sc, study, hist = paper
    moves = [d for d in hist.decisions if d.moves]
    assert moves, "from the paper's start the policy moves the arm"
    d = moves[0]
    j, i = sc.positions.index(d.current), sc.positions.index(d.choice)
    q = study.table.trajectory[j][i]
    s, Nd = d.step, sc.dmoc_steps
    np.testing.assert_allclose(hist.position[s : s + Nd], q[:Nd], atol=1e-12)
    arrival = s + Nd
    nxt = next((e.step for e in hist.decisions if e.moves and e.step > s), STEPS)
    np.testing.assert_array_equal(hist.position[arrival:nxt], d.choice)
    # and no decision is taken while the arm is in transit
    assert not [e for e in hist.decisions if s < e.step < arrival]


def test_switching_loop_stabilizes_within_a_derived_bound(paper):
    """After the arm has arrived and the constraints have released, the MPC is the linear
    law u = K x of the unconstrained batch least-squares plan (numpy, workbench.reference),
    so ‖x(T)‖ <= 1.1 ‖(Ã + B̃K)^(T - t_a)‖ ‖x(t_a)‖, the 10 % allowing for the modes the
    model leaves out (as in tests/test_mpc_closed_loop.py)."""
    sc, study, hist = paper
    model, p = study.model, hist.position[-1]
    Bd = model.B(np.full(sc.horizon, p))
    L = batch_lq_gain(model.A, Bd, sc.Q, sc.R, model.n_unstable, tail_steps=1500)
    linear = L[0] @ hist.modes[:, :-1]
    moving = np.flatnonzero(hist.position != p)
    start = int(moving[-1]) + 1 if moving.size else 0
    off = np.flatnonzero(np.abs(hist.u - linear)[start:] > 1e-5 * 9.0)
    ta = start + (int(off[-1]) + 1 if off.size else 0)
    assert ta < STEPS // 2, "the loop must settle into the linear law"
    A_cl = np.diag(model.A) + np.outer(model.B(p), L[0])
    gain = np.linalg.norm(np.linalg.matrix_power(A_cl, STEPS - ta), 2)
    bound = 1.1 * gain * np.linalg.norm(hist.modes[:, ta])
    assert hist.l2_norm[-1] < bound < 1e-2 * hist.l2_norm[0]
    assert np.all(np.abs(hist.u) <= 9.0 + 1e-7)


def test_the_arm_moves_when_moving_clearly_pays():
    """At ζ = 0.5 the actuator cannot reach mode 1 (φ_1(0.5) = 0, Remark 1), so an initial
    profile with mode-1 content makes staying infeasible: the terminal equality (29f) on the
    unstable mode 1 cannot be met. The policy must move the arm off 0.5."""
    sc = dataclasses.replace(
        wb.paper_scenario(), start_position=0.5, initial_profile="cosine", initial_amplitude=0.5
    )
    hist = simulate(sc, 60, "switching")
    first = hist.decisions[0]
    stay = next(c for c in first.candidates if c.position == 0.5)
    assert not stay.feasible
    assert first.moves and first.choice != 0.5
    assert np.any(hist.position != 0.5)
    assert np.all(np.abs(hist.u) <= 9.0 + 1e-7)


def test_decisions_are_reproducible():
    sc = dataclasses.replace(wb.paper_scenario(), start_position=0.5, initial_profile="cosine")
    a, b = simulate(sc, 40, "switching"), simulate(sc, 40, "switching")
    assert [(d.step, d.choice) for d in a.decisions] == [(d.step, d.choice) for d in b.decisions]
    np.testing.assert_array_equal(a.u, b.u)


def test_fixed_policy_never_moves(paper):
    sc, study, _ = paper
    hist = simulate(sc, 30, "fixed", position=0.3, study=study)
    assert np.all(hist.position == 0.3) and hist.decisions == ()


@pytest.mark.parametrize("steps", [0, -3])
def test_bad_steps(steps):
    with pytest.raises(ValueError, match="steps"):
        simulate(wb.paper_scenario(), steps)


def test_bad_policy_and_position():
    sc = wb.paper_scenario()
    with pytest.raises(ValueError, match="policy"):
        simulate(sc, 5, "random")
    with pytest.raises(ValueError, match="position"):
        simulate(sc, 5, "fixed", position=1.5)


@pytest.fixture(scope="module")
def study_summary():
    from workbench.report.results import comparison, run_study

    result = run_study(wb.paper_scenario(), STEPS)
    return result, comparison(result)


def test_switching_beats_never_moving_and_the_summary_explains_the_best_fixed(study_summary):
    result, summary = study_summary
    sc = result.scenario
    stay = result.fixed[sc.start_position]
    assert result.switching.cost < stay.cost
    for run in summary["runs"].values():
        assert run["max_abs_input"] <= 9.0 + 1e-7
    best = min(r.cost for r in result.fixed.values())
    if result.switching.cost >= best:
        # The cheaper fixed run starts elsewhere: the summary must say so, not blame the
        # policy's one-horizon scoring (its predictions match the closed loop).
        assert "compares two start positions" in summary["verdict"]
        assert "Predicted against closed-loop costs" in summary["verdict"]


def test_weight_sweep_agrees_with_rerunning_the_policy(study_summary):
    """The summary's "what if" table re-scores the first decision's candidates; running
    the policy again with each weight must make the same first choice."""
    result, summary = study_summary
    sc = result.scenario
    for row in summary["first_decision_by_weight"][::2]:
        rerun = simulate(dataclasses.replace(sc, transfer_weight=row["weight"]), 1)
        assert rerun.decisions[0].choice == row["choice"]
    choices = {r["choice"] for r in summary["first_decision_by_weight"]}
    assert len(choices) > 1, "the decision must depend on the transfer weight"


def test_decision_interval_spaces_the_decisions():
    sc = dataclasses.replace(
        wb.paper_scenario(), decision_interval=5, start_position=0.5, initial_profile="cosine"
    )
    hist = simulate(sc, 40, "switching")
    steps = [d.step for d in hist.decisions]
    assert steps[0] == 0
    for a, b in zip(steps, steps[1:], strict=False):
        assert b - a >= 5
