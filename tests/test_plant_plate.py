"""The plate's Q1 plant against independent truth.

The truths are written out here: a Q1 assembly element by element (bilinear shape
functions on each rectangle, 2x2 Gauss, no Kronecker product), its generalized
eigenproblem by scipy's sparse shift-invert ``eigsh`` against the closed-form
eigenvalues, ``scipy.linalg.expm`` of the augmented matrix of the same semi-discrete
system, a sparse Crank–Nicolson solve of it, the exact heat balance under Neumann
conditions, the bar's own plant and the closed-form modal solution.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.linalg import expm

from workbench.modal import Rectangle
from workbench.modal.galerkin import zoh_factor
from workbench.modal.pde import ReactionDiffusion
from workbench.plant import FiniteElementPlant, PlateFiniteElementPlant, PlateRun

KAPPA, ETA, DT = 0.15, 1.6631, 0.016
BOUNDARY_PAIRS = [
    ("neumann", "neumann"),
    ("dirichlet", "dirichlet"),
    ("neumann", "dirichlet"),
]


# -- an independent assembly ----------------------------------------------------------
def q1_assembly(plate, n1, n2):
    """Sparse Q1 mass and stiffness on all nodes, element by element, and the free nodes."""
    h1, h2 = plate.length_1 / (n1 - 1), plate.length_2 / (n2 - 1)
    g = (1 + np.array([-1, 1]) / math.sqrt(3)) / 2  # 2-point Gauss on [0, 1], weights 1/2
    corners = [(0, 0), (0, 1), (1, 0), (1, 1)]  # local (da, db)
    Me, Ke = np.zeros((4, 4)), np.zeros((4, 4))
    for s in g:
        for t in g:
            N = np.array(
                [(1 - s if da == 0 else s) * (1 - t if db == 0 else t) for da, db in corners]
            )
            dN1 = (
                np.array(
                    [(-1 if da == 0 else 1) * (1 - t if db == 0 else t) for da, db in corners]
                )
                / h1
            )
            dN2 = (
                np.array(
                    [(1 - s if da == 0 else s) * (-1 if db == 0 else 1) for da, db in corners]
                )
                / h2
            )
            w = 0.25 * h1 * h2
            Me += w * np.outer(N, N)
            Ke += w * (np.outer(dN1, dN1) + np.outer(dN2, dN2))
    a, b = np.meshgrid(np.arange(n1 - 1), np.arange(n2 - 1), indexing="ij")
    nodes = np.stack([(a + da) * n2 + (b + db) for da, db in corners], axis=-1).reshape(-1, 4)
    rows = np.repeat(nodes, 4, axis=1).ravel()
    cols = np.tile(nodes, (1, 4)).ravel()
    shape = (n1 * n2, n1 * n2)
    M = sp.csr_matrix((np.tile(Me.ravel(), len(nodes)), (rows, cols)), shape=shape)
    K = sp.csr_matrix((np.tile(Ke.ravel(), len(nodes)), (rows, cols)), shape=shape)
    A, B = np.meshgrid(np.arange(n1), np.arange(n2), indexing="ij")
    keep = np.ones((n1, n2), dtype=bool)
    if plate.boundary_1 == "dirichlet":
        keep &= (A > 0) & (A < n1 - 1)
    if plate.boundary_2 == "dirichlet":
        keep &= (B > 0) & (B < n2 - 1)
    free = np.flatnonzero(keep.ravel())
    return M, K, free


def point_load(plate, n1, n2, q):
    """The Q1 basis at q: bilinear weights at the four corners of q's element."""
    r = [q[0] * (n1 - 1) / plate.length_1, q[1] * (n2 - 1) / plate.length_2]
    a, b = min(int(r[0]), n1 - 2), min(int(r[1]), n2 - 2)
    s, t = r[0] - a, r[1] - b
    load = np.zeros(n1 * n2)
    for da, db, w in [
        (0, 0, (1 - s) * (1 - t)),
        (0, 1, (1 - s) * t),
        (1, 0, s * (1 - t)),
        (1, 1, s * t),
    ]:
        load[(a + da) * n2 + b + db] = w
    return load


@pytest.mark.parametrize(("boundary_1", "boundary_2"), BOUNDARY_PAIRS)
def test_the_kronecker_matrices_are_the_q1_assembly(boundary_1, boundary_2):
    plate = Rectangle(1.0, 0.6, boundary_1, boundary_2)
    M, K, free = q1_assembly(plate, 9, 7)
    Mk, Kk, free_k = PlateFiniteElementPlant(plate, KAPPA, ETA, DT, (9, 7)).matrices()
    np.testing.assert_array_equal(free_k, free)
    np.testing.assert_allclose(Mk.toarray(), M[free][:, free].toarray(), atol=1e-16)
    np.testing.assert_allclose(Kk.toarray(), K[free][:, free].toarray(), atol=1e-13)


@pytest.mark.parametrize(("boundary_1", "boundary_2"), BOUNDARY_PAIRS)
def test_closed_form_eigenvalues_are_the_fe_limit_at_second_order(boundary_1, boundary_2):
    plate = Rectangle(1.0, 0.6, boundary_1, boundary_2)
    n_modes = 8
    exact = plate.eigenvalues(n_modes, KAPPA, ETA)
    errors = []
    for n1, n2 in [(9, 6), (17, 11), (33, 21), (65, 41)]:  # h halves
        M, K, free = q1_assembly(plate, n1, n2)
        Mf, Kf = M[free][:, free].tocsc(), K[free][:, free].tocsc()
        mu = np.sort(spla.eigsh(Kf, k=n_modes, M=Mf, sigma=-1.0, which="LM")[0])
        lam = ETA - KAPPA * mu
        if n1 <= 17:  # the plant's separable spectrum is the same pencil's
            plant = PlateFiniteElementPlant(plate, KAPPA, ETA, DT, (n1, n2))
            np.testing.assert_allclose(plant.eigenvalues(n_modes), lam, rtol=1e-10, atol=1e-10)
        assert (lam <= exact + 1e-12).all()  # from below (Rayleigh-Ritz)
        errors.append(np.abs(lam - exact))
    errors = np.array(errors)[:, 1:] if boundary_1 == boundary_2 == "neumann" else np.array(errors)
    orders = np.log2(errors[:-1] / errors[1:])
    print(
        f"{boundary_1}/{boundary_2}: observed orders {np.round(orders.min(axis=1), 3)}"
        f"-{np.round(orders.max(axis=1), 3)}, finest error {errors[-1].max():.2e}"
    )
    assert ((orders[-2:] > 1.8) & (orders[-2:] < 2.2)).all(), orders


# -- exact in time ------------------------------------------------------------------------
def augmented_truth(plate, n1, n2, x0, u, positions, dt=DT, kappa=KAPPA, eta=ETA):
    """expm of [[A, M^-1 ψ], [0, 0]] on the element-assembled free system, step by step."""
    M, K, free = q1_assembly(plate, n1, n2)
    Mf, Kf = M[free][:, free].toarray(), K[free][:, free].toarray()
    A = np.linalg.solve(Mf, eta * Mf - kappa * Kf)
    m = free.size
    x = x0[free]
    states = [x0]
    for ui, q in zip(u, positions, strict=True):
        aug = np.zeros((m + 1, m + 1))
        aug[:m, :m] = A
        aug[:m, m] = np.linalg.solve(Mf, point_load(plate, n1, n2, q)[free]) * ui
        x = (expm(dt * aug) @ np.append(x, 1.0))[:m]
        full = np.zeros(n1 * n2)
        full[free] = x
        states.append(full)
    return np.array(states)


def inputs(T):
    i = np.arange(T)
    u = 5.0 * np.cos(1.3 * i) + 2.0
    positions = np.column_stack([0.1 + 0.8 * i / T, 0.5 + 0.4 * np.sin(i)]) * [1.0, 0.6]
    return u, positions


def warm(z1, z2):
    return 1.0 + np.cos(np.pi * z1) * (0.6 - z2) + z1 * z2**2


@pytest.mark.parametrize(("boundary_1", "boundary_2"), BOUNDARY_PAIRS)
def test_the_plant_is_exact_in_time_against_expm_of_the_augmented_system(boundary_1, boundary_2):
    plate = Rectangle(1.0, 0.6, boundary_1, boundary_2)
    plant = PlateFiniteElementPlant(plate, KAPPA, ETA, DT, (8, 7))
    u, positions = inputs(6)
    run = plant.run(warm, u, positions)
    truth = augmented_truth(plate, 8, 7, run.states[0], u, positions)
    scale = np.abs(truth).max()
    err = np.abs(run.states - truth).max() / scale
    print(f"{boundary_1}/{boundary_2}: exact plant vs expm, relative {err:.1e}")
    assert err < 1e-12
    one = plant.step(run.states[2], u[2], positions[2])  # step agrees with run
    np.testing.assert_allclose(one, run.states[3], rtol=0, atol=1e-13 * scale)


@pytest.mark.parametrize(("boundary_1", "boundary_2"), BOUNDARY_PAIRS)
def test_crank_nicolson_converges_at_second_order_to_the_exact_plant(boundary_1, boundary_2):
    """A direct sparse solve (splu) of the same system, with 4, 8, 16, 32 substeps."""
    plate = Rectangle(1.0, 0.6, boundary_1, boundary_2)
    n1, n2 = 11, 9
    plant = PlateFiniteElementPlant(plate, KAPPA, ETA, DT, (n1, n2))
    u, positions = inputs(5)
    run = plant.run(warm, u, positions)
    M, K, free = q1_assembly(plate, n1, n2)
    Mf, Kf = M[free][:, free].tocsc(), K[free][:, free].tocsc()
    S = ETA * Mf - KAPPA * Kf
    errors = []
    for sub in (4, 8, 16, 32):
        tau = DT / sub
        lhs = spla.splu((Mf - 0.5 * tau * S).tocsc())
        rhs = (Mf + 0.5 * tau * S).tocsr()
        x = run.states[0][free]
        for ui, q in zip(u, positions, strict=True):
            f = tau * ui * point_load(plate, n1, n2, q)[free]
            for _ in range(sub):
                x = lhs.solve(rhs @ x + f)
        errors.append(np.abs(x - run.states[-1][free]).max())
    orders = np.log2(np.array(errors[:-1]) / errors[1:])
    print(f"{boundary_1}/{boundary_2}: CN errors {np.array(errors)} orders {orders}")
    assert ((orders > 1.8) & (orders < 2.2)).all(), orders
    assert errors[-1] < 1e-4 * np.abs(run.states[-1]).max()


def test_neumann_heat_balance_is_exact():
    """With eta = 0 and Neumann sides, d/dt ∫x = u exactly (the constant is in the Q1 space)."""
    plate = Rectangle(1.0, 0.6)
    plant = PlateFiniteElementPlant(plate, KAPPA, 0.0, DT, (13, 9))
    u, positions = inputs(20)
    run = plant.run(warm, u, positions)
    M, _, _ = q1_assembly(plate, 13, 9)
    heat = M @ np.ones(13 * 9) @ run.states.T
    expect = heat[0] + DT * np.concatenate([[0.0], np.cumsum(u)])
    np.testing.assert_allclose(heat, expect, rtol=0, atol=1e-12 * np.abs(expect).max())


# -- ties to the bar and to the closed-form modes -----------------------------------------
@pytest.mark.parametrize("boundary_1", ["neumann", "dirichlet"])
def test_a_profile_uniform_in_zeta_2_evolves_as_the_bars(boundary_1):
    """No input, x0 = f(zeta_1): every column of the plate is the bar's P1 plant."""
    plate = Rectangle(1.0, 0.6, boundary_1, "neumann")
    plant = PlateFiniteElementPlant(plate, KAPPA, ETA, DT, (21, 7))
    bar = FiniteElementPlant(ReactionDiffusion(KAPPA, ETA, 1.0, boundary_1), DT, 21)

    def f(z):
        return np.sin(np.pi * z) + 0.3 * np.cos(2 * np.pi * z)

    zeros = np.zeros(12)
    plate_run = plant.run(lambda z1, z2: f(z1) + 0 * z2, zeros, [0.5, 0.3])
    bar_run = bar.run(f, zeros, 0.5)
    fields = plate_run.fields()
    for b in range(7):
        np.testing.assert_allclose(fields[:, :, b], bar_run.states, rtol=0, atol=1e-13)


@pytest.mark.parametrize(("boundary_1", "boundary_2"), BOUNDARY_PAIRS)
def test_modal_coordinates_converge_at_second_order_to_the_closed_form(boundary_1, boundary_2):
    plate = Rectangle(1.0, 0.6, boundary_1, boundary_2)
    n_modes, T = 6, 25
    u, _ = inputs(T)
    # on nodes of every grid (h = 0.1 / 2^r), so the point load sits alike on each grid
    positions = np.array([[0.3, 0.2], [0.7, 0.4], [0.2, 0.5]])[np.arange(T) % 3]
    lam = plate.eigenvalues(n_modes, KAPPA, ETA)
    B = plate.input_vector(n_modes, positions)
    y = np.zeros(n_modes)
    for i in range(T):
        y = np.exp(lam * DT) * y + zoh_factor(lam, DT) * B[i] * u[i]
    errors = []
    for n1, n2 in [(11, 7), (21, 13), (41, 25), (81, 49)]:
        plant = PlateFiniteElementPlant(plate, KAPPA, ETA, DT, (n1, n2))
        run = plant.run(lambda z1, z2: 0.0, u, positions)
        assert isinstance(run, PlateRun) and run.modal_coordinates(n_modes).shape == (6, T + 1)
        errors.append(np.abs(run.modal_coordinates(n_modes)[:, -1] - y).max())
    orders = np.log2(np.array(errors[:-1]) / errors[1:])
    print(f"{boundary_1}/{boundary_2}: modal errors {np.array(errors)} orders {orders}")
    assert ((orders > 1.8) & (orders < 2.2)).all(), orders


def test_a_projected_mode_has_that_modal_coordinate():
    """The Q1 projection of the written-out mode (j, k) has coordinate 1 - O(h^2) on it.

    The other coordinates vanish to rounding: on a uniform grid the nodal samples of the
    cosines and sines are the eigenvectors of the 1-D P1 pencils, so they stay orthogonal.
    """
    plate = Rectangle(1.0, 0.6, "neumann", "dirichlet")
    n_modes = 12
    for m, (j, k) in enumerate(plate.mode_indices(n_modes)):

        def mode(z1, z2, j=j, k=k):
            cos = math.sqrt(2) * np.cos(j * np.pi * z1) if j else np.ones_like(z1)
            return cos * math.sqrt(2 / 0.6) * np.sin(k * np.pi * z2 / 0.6)

        plant = PlateFiniteElementPlant(plate, KAPPA, ETA, DT, (41, 25))
        x0 = plant.initial_state(mode)
        coords = plant.modal_coordinates(x0, n_modes)
        np.testing.assert_allclose(np.delete(coords, m), 0.0, atol=1e-12)
        assert abs(coords[m] - 1.0) < 0.1 * (j**2 + k**2) / 40**2
        assert abs(plant.l2_norm(x0) - 1.0) < 0.1 * (j**2 + k**2) / 40**2


def test_reading_a_state():
    plate = Rectangle(1.0, 0.6, "dirichlet", "neumann")
    plant = PlateFiniteElementPlant(plate, KAPPA, ETA, DT, (9, 7))
    u, positions = inputs(4)
    run = plant.run(warm, u, positions)
    nodes = np.column_stack([np.repeat(plant.nodes_1, 7), np.tile(plant.nodes_2, 9)])
    np.testing.assert_allclose(plant.profile(run.states[-1], nodes), run.states[-1], atol=1e-15)
    assert (run.fields()[:, [0, -1], :] == 0.0).all()  # the Dirichlet sides hold 0
    M, _, _ = q1_assembly(plate, 9, 7)
    norms = np.sqrt(np.einsum("ti,ij,tj->t", run.states, M.toarray(), run.states))
    np.testing.assert_allclose(run.l2_norms(), norms, rtol=1e-13)
    q = [0.37, 0.41]  # bilinear interpolation = the Q1 basis at q
    np.testing.assert_allclose(
        run.point_values(q), run.states @ point_load(plate, 9, 7, q), rtol=1e-13
    )
    assert isinstance(plant.point_value(run.states[1], q), float)


# -- bad input ----------------------------------------------------------------------------
def test_bad_input_is_refused_naming_the_field():
    plate = Rectangle(1.0, 0.6)
    with pytest.raises(ValueError, match="plate"):
        PlateFiniteElementPlant(ReactionDiffusion(KAPPA, ETA), KAPPA, ETA)
    for kwargs, field in [
        ({"kappa": 0.0}, "kappa"),
        ({"dt": -1.0}, "dt"),
        ({"n_nodes": 3}, "n_nodes"),
        ({"n_nodes": (9, 4000)}, "n_nodes"),
        ({"n_nodes": (9, 9, 9)}, "n_nodes"),
        ({"eta": 1e6}, "eta"),
    ]:
        args = {"kappa": KAPPA, "eta": ETA, "dt": DT, "n_nodes": 9} | kwargs
        with pytest.raises(ValueError, match=field):
            PlateFiniteElementPlant(plate, **args)
    plant = PlateFiniteElementPlant(plate, KAPPA, ETA, DT, 9)
    with pytest.raises(ValueError, match="positions must lie in the plate"):
        plant.run(warm, [1.0, 2.0], [[0.5, 0.3], [0.5, 0.7]])
    with pytest.raises(ValueError, match="positions"):
        plant.run(warm, [1.0, 2.0], [[0.5, 0.3]] * 3)
    with pytest.raises(ValueError, match="q must lie in the plate"):
        plant.step(np.zeros(81), 1.0, [1.5, 0.3])
    with pytest.raises(ValueError, match="s must have shape"):
        plant.step(np.zeros(80), 1.0, [0.5, 0.3])
    with pytest.raises(ValueError, match="u"):
        plant.run(warm, [], [0.5, 0.3])
