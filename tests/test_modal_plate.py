"""The plate's eigenpairs and input vectors against independent truth.

The truths are written out here: the bar's own eigenfunctions (the plate's modes (j, 0)
are the bar's over sqrt(L2)), a tensor Gauss–Legendre rule for orthonormality and for
the patch integrals, the explicit cosines and sines, and the mode order by exact integer
keys where the aspect ratio is rational. The finite-element eigenproblem is in
``test_plant_plate.py``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from workbench.modal import NodalLine, ReactionDiffusion, Rectangle

KAPPA, ETA = 0.15, 1.6631
BOUNDARY_PAIRS = [
    ("neumann", "neumann"),
    ("dirichlet", "dirichlet"),
    ("neumann", "dirichlet"),
    ("dirichlet", "neumann"),
]


def gauss_rule(length, panels=12, order=10):
    xi, wi = np.polynomial.legendre.leggauss(order)
    edges = np.linspace(0.0, length, panels + 1)
    half, mid = 0.5 * np.diff(edges), 0.5 * (edges[:-1] + edges[1:])
    return (mid[:, None] + half[:, None] * xi).ravel(), (half[:, None] * wi).ravel()


def explicit_mode(n, z, length, boundary):
    """The bar's orthonormal eigenfunction written out (not the package's code)."""
    if boundary == "dirichlet":
        return math.sqrt(2 / length) * np.sin(n * math.pi * z / length)
    if n == 0:
        return np.full_like(z, 1 / math.sqrt(length))
    return math.sqrt(2 / length) * np.cos(n * math.pi * z / length)


# -- the bar as the plate's one-axis case ------------------------------------------------
@pytest.mark.parametrize("boundary_1", ["neumann", "dirichlet"])
def test_modes_j0_are_the_bars_modes_over_sqrt_l2(boundary_1):
    plate = Rectangle(1.3, 0.7, boundary_1, "neumann")
    bar = ReactionDiffusion(KAPPA, ETA, 1.3, boundary_1)
    n = 40
    jk = plate.mode_indices(n)
    on_axis = np.flatnonzero(jk[:, 1] == 0)
    j = jk[on_axis, 0]
    first = 1 if boundary_1 == "dirichlet" else 0
    assert on_axis.size >= 8 and (j == np.arange(first, first + j.size)).all()  # bar order
    rng = np.random.default_rng(0)
    points = np.column_stack([rng.uniform(0, 1.3, 50), rng.uniform(0, 0.7, 50)])
    points = np.vstack([points, [[0.0, 0.0], [1.3, 0.7], [0.65, 0.35]]])
    plate_values = plate.eigenfunctions(n, points)[:, on_axis]
    bar_values = bar.eigenfunctions(j.size, points[:, 0]) / math.sqrt(0.7)
    np.testing.assert_allclose(plate_values, bar_values, rtol=1e-14, atol=0)
    np.testing.assert_allclose(
        plate.eigenvalues(n, KAPPA, ETA)[on_axis], bar.eigenvalues(j.size), rtol=1e-14
    )


@pytest.mark.parametrize(("boundary_1", "boundary_2"), BOUNDARY_PAIRS)
def test_modes_are_products_of_the_explicit_sines_and_cosines(boundary_1, boundary_2):
    plate = Rectangle(0.8, 1.4, boundary_1, boundary_2)
    rng = np.random.default_rng(1)
    points = np.column_stack([rng.uniform(0, 0.8, 30), rng.uniform(0, 1.4, 30)])
    values = plate.eigenfunctions(25, points)
    for m, (j, k) in enumerate(plate.mode_indices(25)):
        truth = explicit_mode(j, points[:, 0], 0.8, boundary_1) * explicit_mode(
            k, points[:, 1], 1.4, boundary_2
        )
        np.testing.assert_allclose(values[:, m], truth, rtol=1e-12, atol=1e-14)
    lam = ETA - KAPPA * math.pi**2 * (plate.mode_indices(25) ** 2 / [0.64, 1.96]).sum(axis=1)
    np.testing.assert_allclose(plate.eigenvalues(25, KAPPA, ETA), lam, rtol=1e-13)
    assert plate.eigenfunctions(25, points[0]).shape == (1, 25)


# -- orthonormality and the order on a square ---------------------------------------------
@pytest.mark.parametrize(("boundary_1", "boundary_2"), BOUNDARY_PAIRS)
def test_the_basis_is_orthonormal_on_a_square_with_repeated_eigenvalues(boundary_1, boundary_2):
    plate = Rectangle(1.0, 1.0, boundary_1, boundary_2)
    n = 30
    lam = plate.eigenvalues(n, KAPPA, ETA)
    assert np.count_nonzero(np.diff(lam) == 0.0) >= 8  # exact repeats, several
    assert (np.diff(lam) <= 0).all()
    z, w = gauss_rule(1.0)
    Z1, Z2 = np.meshgrid(z, z, indexing="ij")
    W = np.outer(w, w).ravel()
    phi = plate.eigenfunctions(n, np.column_stack([Z1.ravel(), Z2.ravel()]))
    gram = phi.T @ (W[:, None] * phi)
    np.testing.assert_allclose(gram, np.eye(n), atol=1e-13)


def test_the_order_on_a_square_is_documented_and_deterministic():
    square = Rectangle()
    first = square.mode_indices(6).tolist()
    assert first == [[0, 0], [0, 1], [1, 0], [1, 1], [0, 2], [2, 0]]
    assert Rectangle().mode_indices(6).tolist() == first  # a second, equal object
    assert square.mode_indices(50)[:6].tolist() == first  # a prefix of a longer list
    dirichlet = Rectangle(boundary_1="dirichlet", boundary_2="dirichlet")
    assert dirichlet.mode_indices(3).tolist() == [[1, 1], [1, 2], [2, 1]]
    lam = square.eigenvalues(3, KAPPA, ETA)
    assert lam[1] == lam[2]  # the pair (0, 1), (1, 0): equal to the last bit


@pytest.mark.parametrize(
    ("length_2", "ratio"),
    [(1.0, (1, 1)), (0.5, (4, 1)), (2.0, (1, 4)), (1 / 3, (9, 1)), (2 / 3, (9, 4))],
)
@pytest.mark.parametrize(("boundary_1", "boundary_2"), BOUNDARY_PAIRS)
def test_the_order_is_that_of_exact_integer_keys(length_2, ratio, boundary_1, boundary_2):
    """(L1/L2)^2 = a/b: sort by the integer b j^2 + a k^2, then (j, k): exact ties."""
    a, b = ratio
    n = 60
    f1, f2 = int(boundary_1 == "dirichlet"), int(boundary_2 == "dirichlet")
    pairs = [(j, k) for j in range(f1, f1 + n) for k in range(f2, f2 + n)]
    truth = sorted(pairs, key=lambda p: (b * p[0] ** 2 + a * p[1] ** 2, p[0], p[1]))[:n]
    plate = Rectangle(1.0, length_2, boundary_1, boundary_2)
    assert [tuple(p) for p in plate.mode_indices(n).tolist()] == truth
    for n_short in (1, 7, 23):
        assert [tuple(p) for p in plate.mode_indices(n_short).tolist()] == truth[:n_short]


def test_eigenvalues_do_not_increase_and_their_order_ignores_kappa_and_eta():
    plate = Rectangle(1.7, 0.9, "dirichlet", "neumann")
    for kappa, eta in [(0.15, 1.66), (2.0, -3.0), (1e-3, 40.0)]:
        lam = plate.eigenvalues(40, kappa, eta)
        assert (np.diff(lam) <= 0).all()
        assert lam[0] == eta - kappa * math.pi**2 / 1.7**2


# -- nodal lines ----------------------------------------------------------------------
@pytest.mark.parametrize(("boundary_1", "boundary_2"), BOUNDARY_PAIRS)
def test_nodal_lines_are_the_zeros_of_each_factor(boundary_1, boundary_2):
    plate = Rectangle(1.2, 0.8, boundary_1, boundary_2)
    n = 20
    lines = plate.nodal_lines(n)
    assert len(lines) == n
    along = np.linspace(0.0, 1.0, 7)
    for m, ((j, k), mode_lines) in enumerate(zip(plate.mode_indices(n), lines, strict=True)):
        # interior zeros of cos(nπz/L): n; of sin(nπz/L): n - 1
        expect = (j if boundary_1 == "neumann" else j - 1) + (
            k if boundary_2 == "neumann" else k - 1
        )
        assert len(mode_lines) == expect
        for line in mode_lines:
            assert isinstance(line, NodalLine) and line.axis in (1, 2)
            length = (1.2, 0.8)[line.axis - 1]
            assert 0.0 < line.position < length
            other = (0.8, 1.2)[line.axis - 1] * along
            pts = np.column_stack(
                [np.full(7, line.position), other]
                if line.axis == 1
                else [other, np.full(7, line.position)]
            )
            assert (plate.eigenfunctions(n, pts)[:, m] == 0.0).all()  # exactly blind
            assert (plate.input_vector(n, pts)[:, m] == 0.0).all()
    # (1, 0) of the Neumann square vanishes on the line zeta_1 = L1/2 only
    assert Rectangle().nodal_lines(3)[2] == (NodalLine(1, 0.5),)


# -- the actuator's input vector -----------------------------------------------------------
def patch_quadrature(plate, n, q, widths, shape):
    """(φ_jk, b_q) by Gauss–Legendre on the clipped patch, b normalized there."""
    lo = np.maximum(0.0, np.asarray(q) - np.asarray(widths) / 2)
    hi = np.minimum(plate.lengths, np.asarray(q) + np.asarray(widths) / 2)
    xi, wi = np.polynomial.legendre.leggauss(40)
    z = [0.5 * (lo[i] + hi[i]) + 0.5 * (hi[i] - lo[i]) * xi for i in (0, 1)]
    w = [0.5 * (hi[i] - lo[i]) * wi for i in (0, 1)]
    Z1, Z2 = np.meshgrid(*z, indexing="ij")
    W = np.outer(*w)
    if shape == "box":
        b = np.ones_like(Z1)
    else:
        b = (
            np.cos(np.pi * (Z1 - q[0]) / widths[0]) ** 2
            * np.cos(np.pi * (Z2 - q[1]) / widths[1]) ** 2
        )
    values = np.empty(n)
    for m, (j, k) in enumerate(plate.mode_indices(n)):
        phi = explicit_mode(j, Z1, plate.length_1, plate.boundary_1) * explicit_mode(
            k, Z2, plate.length_2, plate.boundary_2
        )
        values[m] = np.sum(W * b * phi) / np.sum(W * b)
    return values


@pytest.mark.parametrize("shape", ["box", "bump"])
@pytest.mark.parametrize(("boundary_1", "boundary_2"), BOUNDARY_PAIRS[:3])
def test_a_patch_input_vector_is_the_integral_over_the_patch(shape, boundary_1, boundary_2):
    plate = Rectangle(1.0, 0.6, boundary_1, boundary_2)
    n = 15
    widths = (0.2, 0.1)
    centres = np.array([[0.33, 0.21], [0.05, 0.3], [0.97, 0.58], [0.0, 0.0]])  # clipped ones
    B = plate.input_vector(n, centres, shape, widths)
    assert B.shape == (4, n)
    for q, row in zip(centres, B, strict=True):
        np.testing.assert_allclose(row, patch_quadrature(plate, n, q, widths, shape), atol=1e-12)
    square = plate.input_vector(n, centres[0], shape, 0.1)  # one float: a square patch
    np.testing.assert_allclose(square, patch_quadrature(plate, n, centres[0], (0.1, 0.1), shape))


def test_a_narrow_patch_tends_to_the_point_actuator():
    plate = Rectangle(1.0, 0.6, "neumann", "dirichlet")
    q = [0.31, 0.17]
    point = plate.input_vector(10, q)
    errors = [np.abs(plate.input_vector(10, q, "box", w) - point).max() for w in (1e-2, 5e-3)]
    assert errors[1] < 1e-2 and 3.5 < errors[0] / errors[1] < 4.5  # O(w^2)
    np.testing.assert_array_equal(point, plate.eigenfunctions(10, q)[0])


def test_a_patch_as_wide_as_the_plate_is_its_mean():
    plate = Rectangle(1.0, 0.6)
    B = plate.input_vector(6, [0.5, 0.3], "box", (1.0, 0.6))
    np.testing.assert_allclose(B, [1 / math.sqrt(0.6), 0, 0, 0, 0, 0], atol=1e-15)


# -- bad input ------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"length_1": 0.0}, "length_1"),
        ({"length_2": -1.0}, "length_2"),
        ({"length_1": math.inf}, "length_1"),
        ({"boundary_1": "robin"}, "boundary_1"),
        ({"boundary_2": "Neumann"}, "boundary_2"),
    ],
)
def test_a_bad_rectangle_is_refused_naming_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        Rectangle(**kwargs)


def test_bad_positions_and_widths_are_refused_naming_the_field():
    plate = Rectangle(1.0, 0.5)
    for bad in ([1.1, 0.2], [0.5, 0.51], [-0.01, 0.1], [[0.1, 0.1], [0.2, 0.6]]):
        with pytest.raises(ValueError, match="q must lie in the plate"):
            plate.input_vector(4, bad)
        with pytest.raises(ValueError, match="points"):
            plate.eigenfunctions(4, bad)
    for bad in ([0.5], [0.1, 0.2, 0.3], [[[0.1, 0.2]]], [np.nan, 0.1]):
        with pytest.raises(ValueError, match="zeta"):
            plate.check_position("zeta", bad)
    with pytest.raises(ValueError, match="zeta"):
        plate.check_position("zeta", "0.5, 0.1")
    with pytest.raises(ValueError, match="width .*wider than the plate .*length_2"):
        plate.input_vector(4, [0.5, 0.25], "box", 0.6)
    with pytest.raises(ValueError, match="width .*wider than the plate .*length_1"):
        plate.input_vector(4, [0.5, 0.25], "bump", (1.2, 0.1))
    for bad in (0.0, -0.1, (0.1, 0.0)):
        with pytest.raises(ValueError, match="width"):
            plate.input_vector(4, [0.5, 0.25], "box", bad)
    with pytest.raises(ValueError, match="width must be 0 for a point"):
        plate.input_vector(4, [0.5, 0.25], "point", 0.1)
    with pytest.raises(ValueError, match="actuator"):
        plate.input_vector(4, [0.5, 0.25], "disc", 0.1)
    with pytest.raises(ValueError, match="n_modes"):
        plate.mode_indices(0)
