"""The MMPC figures draw what they are given (they hold no model code)."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.figure import Figure

from workbench.core.errors import InfeasibleError
from workbench.modal.galerkin import modal_model
from workbench.modal.pde import ReactionDiffusion
from workbench.mpc.build import build_mmpc
from workbench.plots.mmpc import plot_history, plot_plan


@pytest.fixture(scope="module")
def plan():
    model = modal_model(ReactionDiffusion(kappa=0.15, eta=1.6631), n_modes=15, dt=0.016)
    mpc = build_mmpc(model, 50, 100.0, 0.01, (-9, 9), (-1, 2), 0.41)
    return model, mpc.solve(model.project(lambda z: np.sin(np.pi * z)), 0.1)


def test_plan_figure(plan):
    _, sol = plan
    fig = plot_plan(sol, n_modes_shown=4, title="plan")
    assert isinstance(fig, Figure)
    ax_u, ax_x, ax_c, ax_s = fig.axes  # input, modes, point value, slack (twin axis)
    np.testing.assert_allclose(ax_x.lines[0].get_ydata(), sol.x[0])
    assert len(ax_x.lines) == 4 + 1  # four modes and the zero line
    np.testing.assert_allclose(ax_c.lines[0].get_ydata(), sol.constraint_value)
    np.testing.assert_allclose(ax_s.lines[0].get_ydata(), sol.slack)
    bounds = sorted(line.get_ydata()[0] for line in ax_c.lines[1:])
    assert bounds == [-1.0, 2.0]
    fig.canvas.draw()  # renders headless


def test_plan_figure_refuses_an_infeasible_plan(plan):
    model, _ = plan
    x0 = np.zeros(15)
    x0[1] = 1.0
    sol = build_mmpc(model, 50, 100.0, 0.01, (-9, 9), None, None).solve(x0, 0.5)
    with pytest.raises(InfeasibleError):
        plot_plan(sol)


def test_history_figure():
    class History:  # the fields of workbench.loop.run.History that are drawn
        t = np.linspace(0.0, 1.0, 11)
        u = np.linspace(-9.0, 0.0, 10)
        l2_norm = np.exp(-t)
        constraint_value = np.sin(t)
        slack = np.zeros(10)

    fig = plot_history(History(), u_bounds=(-9, 9), x_bounds=(-1, 2), title="loop")
    assert isinstance(fig, Figure) and len(fig.axes) == 4
    np.testing.assert_allclose(fig.axes[1].lines[0].get_ydata(), History.l2_norm)
    np.testing.assert_allclose(fig.axes[2].lines[0].get_ydata(), History.constraint_value)
    fig.canvas.draw()
