"""The actuator activation policy (30) and the paper's closed-loop study."""

import dataclasses

import numpy as np
import pytest

import workbench as wb
from workbench.policy import Study, simulate, transfer_table
from workbench.reference.arm import min_energy_cost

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


def test_every_decision_is_the_argmin_of_its_feasible_candidates(paper):
    sc, _, hist = paper
    assert hist.decisions, "the policy must record its decisions"
    for d in hist.decisions:
        assert [c.position for c in d.candidates] == list(sc.positions)
        chosen = next(c for c in d.candidates if c.position == d.choice)
        assert chosen.feasible
        for c in d.candidates:
            expected = c.mpc_cost + sc.transfer_weight * c.dmoc_cost if c.feasible else np.inf
            assert c.score == pytest.approx(expected)
            assert chosen.score <= c.score


def test_switching_loop_stabilizes_and_respects_the_input_bound(paper):
    sc, _, hist = paper
    assert hist.u.shape == (STEPS,) and hist.position.shape == (STEPS,)
    assert np.all(np.abs(hist.u) <= 9.0 + 1e-7)
    # ‖x(0)‖ = 1/√2 and the slowest closed-loop mode decays at least as fast as the
    # slowest open-loop stable mode, λ_2 ≈ -4.26: e^{-4.26·4} ≈ 4e-8. Allow a generous
    # factor for the transients of the transfer and the input saturation.
    assert hist.l2_norm[-1] < 1e-3 * hist.l2_norm[0]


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
    from workbench.report import comparison, run_study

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
        assert "not below the best fixed position" in summary["verdict"]
        assert "greedy" in summary["verdict"]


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
