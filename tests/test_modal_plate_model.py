"""The plate's modal model is the bar's :class:`ModalModel` on a Rectangle domain (issue 25).

Against independent truth:

* the bar: on a thin strip the kept modes are the :math:`(j, 0)`, and an actuator
  uniform in :math:`\\zeta_2` (a box of width :math:`(w, L_2)`, or a point, which the
  modes :math:`(j, 0)` cannot tell from it) gives the bar's :math:`\\tilde A` and
  :math:`\\tilde B / \\sqrt{L_2}`;
* the exact discretization: ``scipy.linalg.expm`` of the augmented continuous system;
* the projection: closed-form coefficients, and ``scipy.integrate.dblquad``;
* the open loop: the Q1 plant :class:`~workbench.plant.plate.PlateFiniteElementPlant`,
  closer with more modes and with a finer grid, at the observed order 2.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.integrate as si
import scipy.linalg as sla

import workbench as wb
from workbench.modal import Rectangle
from workbench.plant.plate import PlateFiniteElementPlant

KAPPA, ETA, DT = 0.15, 1.6631, 0.016
L2_STRIP = 0.05  # (L1/L2)^2 = 400: the 20 largest eigenvalues are the modes (j, 0)


def plate_pde(plate=None):
    return wb.ReactionDiffusion(KAPPA, ETA, domain=plate or Rectangle(1.0, 0.6))


# -- the bar is the one-axis case --------------------------------------------------------
@pytest.mark.parametrize(("actuator", "width"), [("point", 0.0), ("box", 0.08)])
def test_a_strip_with_an_actuator_uniform_in_zeta2_is_the_bar(actuator, width):
    n = 15
    bar = wb.modal_model(wb.ReactionDiffusion(KAPPA, ETA), n, DT, actuator, width)
    strip = Rectangle(1.0, L2_STRIP)
    plate_width = 0.0 if actuator == "point" else (width, L2_STRIP)  # across the strip
    plate = wb.modal_model(plate_pde(strip), n, DT, actuator, plate_width)
    assert (plate.pde.wavenumbers(n)[:, 1] == 0).all()  # only the modes (j, 0)
    # equal to the last bits (the plate's formula orders its products differently)
    np.testing.assert_allclose(plate.eigenvalues, bar.eigenvalues, rtol=4e-16, atol=0)
    np.testing.assert_allclose(plate.A, bar.A, rtol=1e-15, atol=0)
    assert plate.n_unstable == bar.n_unstable == 2
    q1 = np.linspace(0.0, 1.0, 13)
    q = np.column_stack([q1, np.linspace(0.0, L2_STRIP, 13)])  # q2 does not matter
    np.testing.assert_allclose(plate.B(q), bar.B(q1) / np.sqrt(L2_STRIP), rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(plate.B(q[3]), bar.B(float(q1[3])) / np.sqrt(L2_STRIP), rtol=1e-13)
    # a profile uniform in zeta_2 has the bar's coordinates times sqrt(L2), and so has
    # the open loop from it
    x_bar = bar.project(lambda z: np.sin(np.pi * z))
    x_plate = plate.project(lambda z1, z2: np.sin(np.pi * z1) + 0.0 * z2)
    np.testing.assert_allclose(x_plate, np.sqrt(L2_STRIP) * x_bar, atol=1e-14)
    u = np.cos(np.arange(40) * 0.3)
    X_plate = plate.simulate(x_plate, u * L2_STRIP, q[np.arange(40) % 13])
    X_bar = bar.simulate(x_bar, u, q1[np.arange(40) % 13])
    np.testing.assert_allclose(X_plate, np.sqrt(L2_STRIP) * X_bar, rtol=1e-12, atol=1e-14)
    # and the same point values and profile
    S_plate = plate.point_functional((0.41, 0.02))
    np.testing.assert_allclose(S_plate * np.sqrt(L2_STRIP), bar.point_functional(0.41))
    pts = np.column_stack([q1, np.full(13, 0.03)])
    np.testing.assert_allclose(plate.profile(X_plate, pts), bar.profile(X_bar, q1), atol=1e-12)


def test_the_plate_modes_are_the_rectangle_modes():
    plate = Rectangle(1.0, 0.6)
    model = wb.modal_model(plate_pde(plate), 12, DT)
    jk = plate.mode_indices(12)
    lam = ETA - KAPPA * np.pi**2 * (jk[:, 0] ** 2 + (jk[:, 1] / 0.6) ** 2)
    np.testing.assert_allclose(model.eigenvalues, lam, rtol=1e-14)
    assert model.n_unstable == 2  # (0, 0) and (1, 0)
    p = np.array([[0.1, 0.2], [0.7, 0.55]])
    np.testing.assert_array_equal(model.basis(p), plate.eigenfunctions(12, p))
    np.testing.assert_array_equal(model.input_vector(p), plate.input_vector(12, p))
    assert model.point_functional((0.1, 0.2)).shape == (12,)
    assert model.point_functional(p).shape == (2, 12)


# -- the exact discretization ------------------------------------------------------------
@pytest.mark.parametrize(("actuator", "width"), [("point", 0.0), ("box", (0.2, 0.1))])
def test_the_discretization_is_expm_of_the_augmented_system(actuator, width):
    model = wb.modal_model(plate_pde(), 10, 0.05, actuator, width)
    q = (0.3, 0.45)
    n = model.n_modes
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = np.diag(model.eigenvalues)
    M[:n, n] = model.input_vector(q)
    E = sla.expm(M * model.dt)
    np.testing.assert_allclose(np.diag(model.A), E[:n, :n], rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(model.B(q), E[:n, n], rtol=1e-12, atol=1e-15)
    x = np.linspace(-1.0, 1.0, n)
    np.testing.assert_allclose(model.step(x, 2.0, q), E[:n, :n] @ x + 2.0 * E[:n, n], rtol=1e-12)


# -- the projection ----------------------------------------------------------------------
def test_projection_recovers_a_combination_of_modes_and_matches_dblquad():
    plate = Rectangle(1.0, 0.6, "neumann", "dirichlet")
    model = wb.modal_model(plate_pde(plate), 8, DT)
    coef = np.linspace(1.0, -0.5, 8)

    def combination(z1, z2):
        p = np.column_stack([np.ravel(z1 + 0 * z2), np.ravel(z2 + 0 * z1)])
        return (model.basis(p) @ coef).reshape(np.broadcast(z1, z2).shape)

    np.testing.assert_allclose(model.project(combination), coef, atol=1e-13)

    def f(z1, z2):
        return np.exp(z1 * z2) * np.cos(3.0 * z1) + z2

    x = model.project(f)
    for n in (0, 3, 7):
        (j, k) = plate.mode_indices(8)[n]
        want, _ = si.dblquad(
            lambda z2, z1, n=n: f(z1, z2) * model.basis(np.array([z1, z2]))[0, n],
            0.0, 1.0, 0.0, 0.6, epsabs=1e-13, epsrel=1e-13,
        )  # fmt: skip
        assert x[n] == pytest.approx(want, rel=1e-10, abs=1e-12), (j, k)


# -- the open loop against the Q1 plant (spillover) --------------------------------------
def test_open_loop_converges_to_the_q1_plant_with_modes_and_grid():
    r"""A moving point actuator on the plate, 60 steps from :math:`\sin(\pi\zeta_1)(1 + \zeta_2)`.

    * More modes: the :math:`L^2` distance of the modal profile to the plant's field
      (fine grid), computed exactly from the plant's projections, falls with n (as
      about :math:`n^{-1/2}`: a point source in 2-D, the Weyl count of the spectrum).
    * Finer grid: the low modes of the plant approach the modal model's, which are exact
      for them (the modes are decoupled and the discretization is exact), at order 2.
    """
    plate = Rectangle(1.0, 0.6)
    pde = plate_pde(plate)
    T = 60
    t = np.arange(T) * DT
    u = 3.0 * np.sin(4.0 * t)
    path = np.column_stack([0.2 + 0.5 * t / t[-1], 0.15 + 0.3 * t / t[-1]])

    def f(z1, z2):
        return np.sin(np.pi * z1) * (1.0 + z2)

    def final_modal(n):
        model = wb.modal_model(pde, n, DT)
        return model.simulate(model.project(f), u, path)[:, -1]

    grids = [(11, 7), (21, 13), (41, 25), (81, 49)]
    finals = {}
    for nodes in grids:
        plant = PlateFiniteElementPlant(plate, KAPPA, ETA, DT, nodes)
        finals[nodes] = (plant, plant.run(f, u, path).states[-1])
    plant, s = finals[grids[-1]]
    norm = plant.l2_norm(s)
    distances = []
    for n in (6, 20, 60):
        x = final_modal(n)
        P = plant.modal_coordinates(s, n)
        distances.append(np.sqrt(max(norm**2 - 2.0 * x @ P + x @ x, 0.0)) / norm)
    assert distances[0] > distances[1] > distances[2]
    assert distances[2] < 0.5 * distances[0]
    x6 = final_modal(6)
    errors = [np.abs(p.modal_coordinates(s, 6) - x6).max() for p, s in finals.values()]
    rates = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert ((rates > 1.8) & (rates < 2.3)).all(), rates
    assert errors[-1] < 1e-3 * np.abs(x6).max()


# -- bad input ---------------------------------------------------------------------------
def test_the_pde_refuses_a_bar_field_with_a_domain():
    with pytest.raises(ValueError, match="length"):
        wb.ReactionDiffusion(KAPPA, ETA, length=2.0, domain=Rectangle())
    with pytest.raises(ValueError, match="boundary"):
        wb.ReactionDiffusion(KAPPA, ETA, boundary="dirichlet", domain=Rectangle())
    with pytest.raises(ValueError, match="domain"):
        wb.ReactionDiffusion(KAPPA, ETA, domain=(1.0, 0.6))
    with pytest.raises(ValueError, match="domain"):
        wb.ReactionDiffusion(KAPPA, ETA, domain=Rectangle)  # the class, not a plate
    bar = wb.ReactionDiffusion(KAPPA, ETA)
    assert bar.domain is None and bar.dimension == 1 and plate_pde().dimension == 2
    assert repr(bar) == "ReactionDiffusion(kappa=0.15, eta=1.6631, length=1.0, boundary='neumann')"


def test_the_plate_model_refuses_bad_positions_and_widths():
    model = wb.modal_model(plate_pde(), 6, DT)
    with pytest.raises(ValueError, match="actuator_width"):
        wb.modal_model(plate_pde(), 6, DT, "box", (0.1, 0.7))  # wider than L2 = 0.6
    with pytest.raises(ValueError, match="actuator_width"):
        wb.modal_model(plate_pde(), 6, DT, "point", 0.1)
    with pytest.raises(ValueError, match="q"):
        model.step(np.zeros(6), 1.0, (1.2, 0.3))  # outside the plate
    with pytest.raises(ValueError, match="q"):
        model.step(np.zeros(6), 1.0, [[0.2, 0.3]])  # not one point
    with pytest.raises(ValueError, match="positions"):
        model.simulate(np.zeros(6), np.ones(3), np.full((4, 2), 0.3))
    with pytest.raises(ValueError, match="positions"):
        model.simulate(np.zeros(6), np.ones(3), np.full((3, 3), 0.3))
    with pytest.raises(ValueError, match="positions"):
        model.simulate(np.zeros(6), np.ones(3), [(0.2, 0.7)])
    with pytest.raises(ValueError, match="zeta"):
        model.point_functional(0.3)  # a bar's position on the plate
    with pytest.raises(ValueError, match="f"):
        model.project(1.0)
