"""The plate panel of notebook 08, driven programmatically (as ``test_panels.py``).

Each test moves sliders the way a release does (``set`` fires the same observer) and
checks what follows from the model: Remark 1 on the plate, the nodal line of mode
(0, 1) at :math:`\\zeta_2 = L_2/2`, the caches kept across a change of the weight.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from workbench import panels
from workbench.plots.style import layout_problems
from workbench.scenario import load_plate_scenario

SCENARIO = Path(__file__).resolve().parents[1] / "examples" / "plate.toml"


@pytest.fixture(scope="module")
def plate():
    return panels.plate_panel(load_plate_scenario(SCENARIO))


def test_the_default_reports_the_nodal_line_candidates_infeasible_with_the_reason(plate):
    """The middle column lies on the nodal line ζ1 = 0.5 of the unstable mode (1, 0)."""
    assert plate.error is None
    run = plate.result
    assert set(run.infeasible) == {(0.5, 0.15), (0.5, 0.3), (0.5, 0.45)}
    for reason in run.infeasible.values():
        assert "Remark 1" in reason and "(1, 0)" in reason and "zeta_1 = 0.5" in reason
    assert plate.numbers["infeasible candidates"] == 3
    assert len(run.warnings) == 3
    # staying on the line is infeasible: the policy moves off it
    assert run.decision.choice[0] != 0.5 and run.decision.moves
    assert plate.numbers["unstable modes"] == "(0,0) (1,0)"


def test_the_figures_are_clear_and_shown_statically(plate):
    assert len(plate.figures) == 3
    for fig in plate.figures:
        assert layout_problems(fig) == []
    bundle, meta = plate._repr_mimebundle_()
    assert "image/png" in bundle and meta["image/png"]["alt"]


def test_the_aspect_ratio_moves_the_nodal_line_of_mode_01():
    """φ_01 = cos(πζ2/L2) vanishes at ζ2 = L2/2; past L2 = π√(κ/η) it is unstable."""
    panel = panels.plate_panel(load_plate_scenario(SCENARIO))
    (line,) = panel.result.nodal_line_of(0, 1)
    assert line.axis == 2 and line.position == pytest.approx(0.3)
    panel.set(aspect=0.8)
    assert panel.error is None
    (line,) = panel.result.nodal_line_of(0, 1)
    assert line.position == pytest.approx(0.4)
    assert panel.numbers["nodal line of (0,1)"] == "ζ2 = 0.4"
    assert 0.8 > math.pi * math.sqrt(0.1 / 1.6631)
    assert "(0,1)" in panel.numbers["unstable modes"]
    # the middle row (ζ2 = 0.4, scaled with L2) is now blind to (0, 1) as well
    for p in [(0.25, 0.4), (0.75, 0.4)]:
        assert "(0, 1)" in panel.result.infeasible[p]


def test_the_transfer_weight_keeps_the_mpc_and_changes_only_the_scores():
    """w enters only the scores (30): the MPC costs of every candidate stay."""
    panel = panels.plate_panel(load_plate_scenario(SCENARIO))
    before = {c.position: c.mpc_cost for c in panel.result.decision.candidates}
    panel.set(transfer_weight=1e-3)
    after = panel.result.decision.candidates
    for c in after:
        if c.feasible:
            assert c.mpc_cost == pytest.approx(before[c.position], rel=1e-9)
            assert c.score == pytest.approx(c.mpc_cost + 1e-3 * c.dmoc_cost, rel=1e-9)


def test_a_box_actuator_centred_on_the_line_is_still_blind():
    """By symmetry a box centred on ζ1 = 0.5 has B_10 = 0 too: Remark 1 stays."""
    panel = panels.plate_panel(load_plate_scenario(SCENARIO))
    panel.set(width=0.1)
    assert panel.error is None
    assert panel.result.scenario.actuator == "box"
    assert {p for p in panel.result.infeasible if p[0] == 0.5} == {
        (0.5, 0.15),
        (0.5, 0.3),
        (0.5, 0.45),
    }


def test_an_update_recomputes_the_spectrum_with_the_new_value(plate):
    """A release of η re-runs the study with it (how long it takes is for a benchmark, not
    a test): the eigenvalues are the closed form with the new η."""
    plate.set(eta=1.7)
    assert plate.error is None
    run = plate.result
    sc = run.scenario
    assert sc.eta == 1.7
    jk = np.asarray(run.indices, dtype=float)
    closed = 1.7 - sc.kappa * np.pi**2 * (
        jk[:, 0] ** 2 / sc.length_1**2 + jk[:, 1] ** 2 / sc.length_2**2
    )
    np.testing.assert_allclose(run.eigenvalues, closed, rtol=1e-12, atol=1e-12)
