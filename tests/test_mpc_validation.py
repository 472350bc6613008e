"""Bad input to the MPC, the closed loop and the study names the argument (issues 10, 12)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import workbench as wb
from workbench.mpc.condensing import MEMORY_BUDGET_BYTES, condensed_bytes
from workbench.policy.switching import simulate


@pytest.fixture(scope="module")
def model():
    return wb.modal_model(wb.ReactionDiffusion(kappa=0.15, eta=1.6631), n_modes=15, dt=0.016)


def build(model, **kw):
    args = {"horizon": 20, "Q": 100.0, "R": 0.01, "u_bounds": (-9, 9), "x_bounds": (-1, 2),
            "constraint_point": 0.41}  # fmt: skip
    args.update(kw)
    return wb.build_mmpc(model, **args)


@pytest.mark.parametrize(
    ("kw", "name"),
    [
        ({"constraint_point": np.array([0.41, 0.5])}, "constraint_point"),
        ({"constraint_point": "0.41"}, "constraint_point"),
        ({"Q": True}, "Q"),
        ({"R": True}, "R"),
        ({"slack_weight": True}, "slack_weight"),
        ({"slack_quadratic_weight": False}, "slack_quadratic_weight"),
        ({"du_weight": True}, "du_weight"),
        ({"du_max": True}, "du_max"),
        ({"Q": "100"}, "Q"),
    ],
)
def test_wrong_types_are_type_errors_naming_the_argument(model, kw, name):
    with pytest.raises(TypeError, match=name):
        build(model, **kw)


@pytest.mark.parametrize(
    ("kw", "name"),
    [
        ({"u_bounds": (math.inf, math.inf)}, "u_bounds"),
        ({"u_bounds": (-math.inf, -math.inf)}, "u_bounds"),
        ({"x_bounds": (math.inf, math.inf)}, "x_bounds"),
        ({"slack_weight": math.nan}, "slack_weight"),
        ({"Q": math.inf}, "Q"),
    ],
)
def test_empty_or_non_finite_values_are_refused(model, kw, name):
    with pytest.raises(ValueError, match=name):
        build(model, **kw)


def test_one_open_side_of_the_input_bounds_is_allowed(model):
    x0 = model.project(lambda z: np.sin(np.pi * z))
    for bounds in [(-math.inf, 9.0), (-9.0, math.inf)]:
        sol = build(model, u_bounds=bounds).solve(0.3 * x0, 0.1)
        assert sol.ok and sol.u_bounds == bounds


def test_condensed_horizon_beyond_the_memory_budget_is_refused_with_the_figure(model):
    need = condensed_bytes(10000, 15)
    assert need > MEMORY_BUDGET_BYTES
    with pytest.raises(ValueError, match=r"horizon = 10000.*GiB.*memory budget of 1 GiB"):
        build(model, horizon=10000, formulation="condensed")


@pytest.mark.parametrize(
    ("args", "error", "name"),
    [
        (("abc", 0.1), TypeError, "x0"),
        ((np.zeros(14), 0.1), ValueError, "x0"),
        ((True, 0.1), TypeError, "x0"),
        ((np.zeros(15), True), TypeError, "positions"),
        ((np.zeros(15), "abc"), TypeError, "positions"),
        ((np.zeros(15), 0.1, True), TypeError, "u_prev"),
        ((np.zeros(15), 0.1, math.inf), ValueError, "u_prev"),
        ((np.zeros(15), 0.1, 0.0, "yes"), TypeError, "fast"),
    ],
)
def test_bad_solve_arguments(model, args, error, name):
    mpc = build(model, formulation="condensed")
    with pytest.raises(error, match=name):
        mpc.solve(*args)


def test_update_refuses_booleans(model):
    mpc = build(model)
    for name in ("Q", "R", "slack_weight", "du_max"):
        with pytest.raises(TypeError, match=name):
            mpc.update(**{name: True})


def test_simulate_needs_a_scenario():
    with pytest.raises(TypeError, match="scenario"):
        simulate("paper", 3)
