r"""The plate's open-loop spillover study (issue 25), like the bar's ``open_loop_study``.

What must hold, against independent truths:

* the grid: the Q1 plant's first modal coordinates approach the modal model's, which
  are exact for them in open loop (decoupled modes, exact zero-order hold), at the
  order 2 of bilinear elements (the measurement of ``tests/test_modal_plate_model.py``,
  now over the whole run and held by the study object);
* the modes: the model's :math:`L^2` distance to the finest plant falls as modes are
  added, as about :math:`n^{-1/2}` (a point source in 2-D: the Weyl count of the
  spectrum), and stays far above the finest grid's own error;
* the study's exact-projection formula for the L2 error: one entry recomputed from the
  plant's bilinear field and the model's profile by a tensor Gauss rule per element.
"""

from __future__ import annotations

import numpy as np
import pytest

import workbench as wb
from workbench.modal import Rectangle
from workbench.plant.plate import PlateFiniteElementPlant
from workbench.plant.plate_convergence import (
    PlateConvergenceStudy,
    plate_open_loop_study,
    plate_sweep_inputs,
)

KAPPA, ETA, DT = 0.15, 1.6631, 0.016
PLATE = Rectangle(1.0, 0.6)
PDE = wb.ReactionDiffusion(KAPPA, ETA, domain=PLATE)


@pytest.fixture(scope="module")
def study() -> PlateConvergenceStudy:
    s = plate_open_loop_study(PDE)
    print("\n" + s.table())
    return s


def test_the_modal_coordinates_converge_at_order_two_with_the_grid(study):
    # observed: 2.006, 2.009, 2.012 between the grids 11x7 ... 81x49; fit 2.01
    rates = study.node_modal_rates
    assert ((rates > 1.8) & (rates < 2.3)).all(), rates
    assert 1.9 < study.node_modal_rate < 2.1
    assert study.node_modal_error[-1] < 1e-3 * study.scale


def test_the_model_error_falls_as_modes_are_added(study):
    # observed 1.83, 1.59, 0.93, 0.64, 0.44 for n = 5 ... 80 (max ||x|| = 10.6): n^-0.55
    e = study.mode_l2_error
    assert (np.diff(e) < 0).all(), e
    assert e[-1] < 0.3 * e[0]
    assert -0.8 < study.mode_rate < -0.3
    # spillover, not the reference's grid error, is what is measured
    assert e[-1] > 100 * study.node_modal_error[-1]
    assert study.mode_point_error[-1] < study.mode_point_error[0]


def test_one_entry_recomputed_from_the_runs():
    """The study's L2 error of the 10-mode model at the last sample, recomputed from the
    plant's nodal field and the model's profile on a tensor Gauss rule per element."""
    grid = (21, 13)
    s = plate_open_loop_study(PDE, steps=30, mode_counts=(10,), grids=(grid,), n_compare=4)
    u, q = plate_sweep_inputs(PLATE, 30, DT)
    np.testing.assert_array_equal(s.u, u)
    np.testing.assert_array_equal(s.positions, q)

    def f(z1, z2):
        return np.sin(np.pi * z1) * (1.0 + z2 / 0.6)

    plant = PlateFiniteElementPlant(PLATE, KAPPA, ETA, DT, grid)
    field = plant.run(f, u, q).states
    model = wb.modal_model(PDE, 10, DT)
    X = model.simulate(model.project(f), u, q)
    g, w = np.polynomial.legendre.leggauss(6)
    errs = []
    for i in range(31):
        total = 0.0
        for a in range(grid[0] - 1):
            for b in range(grid[1] - 1):
                h1, h2 = 1.0 / (grid[0] - 1), 0.6 / (grid[1] - 1)
                z1 = a * h1 + 0.5 * h1 * (g + 1)
                z2 = b * h2 + 0.5 * h2 * (g + 1)
                pts = np.array([(x, y) for x in z1 for y in z2])
                d = plant.profile(field[i], pts) - model.profile(X[:, i], pts)
                total += 0.25 * h1 * h2 * np.sum(np.outer(w, w).ravel() * d**2)
        errs.append(np.sqrt(total))
    assert s.mode_l2_error[0] == pytest.approx(max(errs), rel=1e-8)


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match="pde"):
        plate_open_loop_study(wb.ReactionDiffusion(KAPPA, ETA))
    with pytest.raises(ValueError, match="constraint_point"):
        plate_open_loop_study(PDE, steps=5, grids=((11, 7),), constraint_point=(1.5, 0.2))
