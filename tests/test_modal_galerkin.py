"""The modal model of §II-B, §II-C against closed forms, quadrature and matrix exponentials.

Every expected value is computed here, independently of the code under test: the
eigenvalue formula, finite differences, scipy.integrate.quad, the closed-form cosine
series of sin(πζ) and scipy.linalg.expm of the augmented ZOH matrix.
"""

from __future__ import annotations

import math

import cvxpy as cp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad
from scipy.linalg import expm

import workbench as wb
from workbench.modal.dynamics import dynamics_constraints
from workbench.modal.galerkin import ModalModel, modal_model, zoh_factor
from workbench.modal.pde import ReactionDiffusion

KAPPA, ETA, DT = 0.15, 1.6631, 0.016
CASES = [("neumann", 1.0), ("dirichlet", 1.0), ("neumann", 2.5), ("dirichlet", 0.7)]


def analytic_eigenvalues(kappa, eta, length, boundary, n_modes):
    first = 0 if boundary == "neumann" else 1
    n = np.arange(first, first + n_modes)
    return eta - kappa * (n * math.pi / length) ** 2


def phi(boundary, length, n, z):
    """The orthonormal eigenfunction, written out here."""
    if boundary == "dirichlet":
        return math.sqrt(2 / length) * np.sin(n * math.pi * z / length)
    if n == 0:
        return np.full_like(np.asarray(z, dtype=float), 1 / math.sqrt(length))
    return math.sqrt(2 / length) * np.cos(n * math.pi * z / length)


# -- eigenpairs ---------------------------------------------------------------------------
@pytest.mark.parametrize(("boundary", "length"), CASES)
def test_eigenvalues_match_the_formula(boundary, length):
    pde = ReactionDiffusion(0.3, 2.0, length=length, boundary=boundary)
    model = modal_model(pde, 12, DT)
    expected = analytic_eigenvalues(0.3, 2.0, length, boundary, 12)
    np.testing.assert_allclose(model.eigenvalues, expected, rtol=1e-14, atol=1e-13)
    assert np.all(np.diff(model.eigenvalues) < 0)


@pytest.mark.parametrize(("boundary", "length"), CASES)
def test_eigenfunctions_solve_the_eigenproblem(boundary, length):
    """κφ'' + ηφ = λφ by central differences, and the boundary conditions hold."""
    kappa, eta = 0.3, 2.0
    model = modal_model(ReactionDiffusion(kappa, eta, length, boundary), 8, DT)
    d = 1e-4 * length
    z = np.linspace(d, length - d, 57)
    second = (model.basis(z + d) - 2 * model.basis(z) + model.basis(z - d)) / d**2
    residual = kappa * second + eta * model.basis(z) - model.basis(z) * model.eigenvalues
    assert np.abs(residual).max() < 1e-4 * np.abs(model.eigenvalues).max()
    ends = np.array([0.0, length])
    if boundary == "dirichlet":
        np.testing.assert_allclose(model.basis(ends), 0.0, atol=1e-14)
    else:
        inward = np.array([d, -d])  # second-order one-sided differences at both ends
        slope = (
            -3 * model.basis(ends)
            + 4 * model.basis(ends + inward)
            - model.basis(ends + 2 * inward)
        ) / (2 * d)
        assert np.abs(slope).max() < 1e-6 * (8 * math.pi / length)


def test_paper_parameters_have_exactly_two_unstable_modes():
    model = modal_model(ReactionDiffusion(KAPPA, ETA), 15, DT)
    assert model.n_unstable == 2
    lam = model.eigenvalues
    assert lam[0] == pytest.approx(1.6631, abs=1e-12)
    assert lam[1] == pytest.approx(0.183, abs=5e-4)
    assert lam[1] == pytest.approx(1.6631 - 0.15 * math.pi**2, rel=1e-13)
    assert lam[2] == pytest.approx(-4.26, abs=5e-3)
    assert model.slow == slice(0, 2) and model.fast == slice(2, 15)
    assert np.all(lam[model.slow] > 0) and np.all(lam[model.fast] < 0)


@pytest.mark.parametrize(("boundary", "length"), CASES)
def test_basis_is_orthonormal_by_independent_quadrature(boundary, length):
    n_modes = 10
    model = modal_model(ReactionDiffusion(KAPPA, ETA, length, boundary), n_modes, DT)
    gram = np.empty((n_modes, n_modes))
    for i in range(n_modes):
        for j in range(i, n_modes):
            val, _ = quad(
                lambda z, i=i, j=j: model.basis(z)[0, i] * model.basis(z)[0, j],
                0.0,
                length,
                limit=200,
                epsabs=1e-13,
            )
            gram[i, j] = gram[j, i] = val
    np.testing.assert_allclose(gram, np.eye(n_modes), atol=1e-11)


def test_basis_values_are_the_written_out_functions():
    for boundary, length in CASES:
        model = modal_model(ReactionDiffusion(KAPPA, ETA, length, boundary), 6, DT)
        z = np.linspace(0, length, 13)
        first = 0 if boundary == "neumann" else 1
        expected = np.stack([phi(boundary, length, first + k, z) for k in range(6)], axis=1)
        np.testing.assert_allclose(model.basis(z), expected, atol=1e-14)


# -- projection and reconstruction ----------------------------------------------------------
def sine_cosine_coefficients(n_modes):
    r"""Cosine-series coefficients of sin(πζ) on [0, 1] in the orthonormal basis.

    a_0 = 2/π, a_1 = 0, a_n = √2 (1 + (−1)^n) / (π (1 − n²)) for n ≥ 2.
    """
    a = np.zeros(n_modes)
    a[0] = 2 / math.pi
    for n in range(2, n_modes):
        a[n] = math.sqrt(2) * (1 + (-1) ** n) / (math.pi * (1 - n * n))
    return a


def test_projection_and_reconstruction_of_sine_converge_at_n_to_the_minus_three_halves():
    counts = np.array([4, 8, 16, 32, 64, 128])
    errors, tails = [], []
    for N in counts:
        model = modal_model(ReactionDiffusion(KAPPA, ETA), int(N), DT)
        x = model.project(lambda z: np.sin(np.pi * z))
        np.testing.assert_allclose(x, sine_cosine_coefficients(N), atol=1e-13)
        err2, _ = quad(
            lambda z, x=x, model=model: (model.profile(x, [z])[0] - np.sin(np.pi * z)) ** 2,
            0.0,
            1.0,
            limit=1000,
            epsabs=1e-16,
        )
        errors.append(math.sqrt(err2))
        tails.append(math.sqrt(0.5 - np.sum(sine_cosine_coefficients(N) ** 2)))  # Parseval
    errors, tails = np.array(errors), np.array(tails)
    np.testing.assert_allclose(errors, tails, rtol=1e-4)
    assert np.all(np.diff(errors) < 0)
    local = np.diff(np.log(errors)) / np.diff(np.log(counts))
    print("\nL2 error of the N-mode cosine series of sin(pi z):")
    for N, e, r in zip(counts, errors, np.r_[np.nan, local], strict=True):
        print(f"  N = {N:4d}  error = {e:.3e}  local order = {r:.3f}")
    # sin has a nonzero slope at the ends, so its even extension has a kink: a_n ~ n^-2
    # and the L2 tail ~ N^-3/2 (the first doublings are pre-asymptotic).
    assert np.all(local < -1.4)
    assert -1.52 < local[-1] < -1.48


def test_project_accepts_a_constant_and_rejects_bad_profiles():
    model = modal_model(ReactionDiffusion(KAPPA, ETA), 5, DT)
    np.testing.assert_allclose(model.project(lambda z: 2.0), [2.0, 0, 0, 0, 0], atol=1e-14)
    with pytest.raises(ValueError, match="f"):
        model.project(np.ones(5))
    with pytest.raises(ValueError, match="f"):
        model.project(lambda z: np.ones(3))


def test_projection_is_accurate_for_many_modes():
    """High modes of a smooth profile: the quadrature resolves every φ_n."""
    model = modal_model(ReactionDiffusion(KAPPA, ETA), 1500, DT)
    x = model.project(lambda z: np.sin(np.pi * z))
    np.testing.assert_allclose(x, sine_cosine_coefficients(1500), atol=1e-13)


# -- actuator -------------------------------------------------------------------------------
def test_actuator_in_the_middle_cannot_reach_mode_one_remark_1():
    model = modal_model(ReactionDiffusion(KAPPA, ETA), 15, DT)
    B = model.input_vector(0.5)
    assert abs(B[1]) < 1e-15
    assert np.all(np.abs(B[1::2]) < 1e-14)  # every odd cosine vanishes at l/2
    assert B[0] == pytest.approx(1.0) and abs(B[2]) == pytest.approx(math.sqrt(2))
    assert abs(model.B(0.5)[1]) < 1e-15
    for q in (0.1, 0.3, 0.7, 0.9):  # the paper's other positions reach both slow modes
        assert np.all(np.abs(model.input_vector(q)[model.slow]) > 0.8)
    assert "Remark 1" in ModalModel.input_vector.__doc__
    dirichlet = modal_model(ReactionDiffusion(KAPPA, ETA, boundary="dirichlet"), 8, DT)
    assert np.all(np.abs(dirichlet.input_vector(0.5)[1::2]) < 1e-15)  # sin(2jπ/2) = 0


def test_point_input_vector_and_point_functional_are_phi_n():
    model = modal_model(ReactionDiffusion(KAPPA, ETA, 2.0), 9, DT)
    q = np.array([0.0, 0.37, 1.2, 2.0])
    expected = np.stack([phi("neumann", 2.0, n, q) for n in range(9)], axis=1)
    np.testing.assert_allclose(model.input_vector(q), expected, atol=1e-14)
    np.testing.assert_allclose(model.point_functional(0.82), model.basis([0.82])[0])
    assert model.point_functional(q).shape == (4, 9)
    assert model.B(q).shape == (9, 4)
    np.testing.assert_allclose(model.B(q), (expected * model.input_gain).T)


def footprint_by_quad(pde, n_modes, shape, width, q):
    l = pde.length
    lo, hi = max(0.0, q - width / 2), min(l, q + width / 2)

    def b(z):
        return 1.0 if shape == "box" else math.cos(math.pi * (z - q) / width) ** 2

    mass = quad(b, lo, hi, epsabs=1e-14)[0]
    first = 0 if pde.boundary == "neumann" else 1
    return np.array(
        [
            quad(
                lambda z, n=n: b(z) * float(phi(pde.boundary, l, n, z)),
                lo,
                hi,
                limit=400,
                epsabs=1e-14,
            )[0]
            / mass
            for n in range(first, first + n_modes)
        ]
    )


@pytest.mark.filterwarnings("ignore::scipy.integrate.IntegrationWarning")
@pytest.mark.parametrize("shape", ["box", "bump"])
@pytest.mark.parametrize(("boundary", "length"), CASES[:3])
def test_finite_width_actuators_match_quadrature(shape, boundary, length):
    pde = ReactionDiffusion(KAPPA, ETA, length, boundary)
    n_modes = 30
    # 2l/20 makes the bump's wavenumber 2π/w equal mode 20's: the resonant case.
    for width in (0.3 * length, 2 * length / 20, length):
        model = modal_model(pde, n_modes, DT, actuator=shape, actuator_width=width)
        for q in (0.0, 0.03 * length, 0.5 * length, 0.91 * length):
            expected = footprint_by_quad(pde, n_modes, shape, width, q)
            np.testing.assert_allclose(model.input_vector(q), expected, atol=1e-11)


@pytest.mark.parametrize("shape", ["box", "bump"])
def test_finite_width_actuators_tend_to_the_point_actuator(shape):
    pde = ReactionDiffusion(KAPPA, ETA)
    point = modal_model(pde, 15, DT).input_vector(0.37)
    widths = np.array([0.08, 0.04, 0.02, 0.01])
    errors = [
        np.abs(
            modal_model(pde, 15, DT, actuator=shape, actuator_width=w).input_vector(0.37) - point
        ).max()
        for w in widths
    ]
    assert np.all(np.diff(errors) < 0)
    rate = np.polyfit(np.log(widths), np.log(errors), 1)[0]
    assert 1.9 < rate < 2.1  # even footprint: the error is O(w²)


def test_box_footprint_is_the_analytic_integral_of_cos():
    model = modal_model(ReactionDiffusion(KAPPA, ETA), 10, DT, actuator="box", actuator_width=0.2)
    q, w = 0.4, 0.2
    n = np.arange(1, 10)
    k = n * math.pi
    expected = math.sqrt(2) * (np.sin(k * (q + w / 2)) - np.sin(k * (q - w / 2))) / (k * w)
    B = model.input_vector(q)
    assert B[0] == pytest.approx(1.0)
    np.testing.assert_allclose(B[1:], expected, atol=1e-14)


# -- exact ZOH discretization -----------------------------------------------------------------
def zoh_by_expm(lam, b, dt):
    """A_d, B_d from the exponential of [[λ, b], [0, 0]] h."""
    F = expm(np.array([[lam, b], [0.0, 0.0]]) * dt)
    return F[0, 0], F[0, 1]


@pytest.mark.parametrize(
    ("eta", "boundary"),
    [(ETA, "neumann"), (0.0, "neumann"), (KAPPA * math.pi**2, "neumann"), (3.0, "dirichlet")],
)
def test_zoh_matches_the_augmented_matrix_exponential(eta, boundary):
    model = modal_model(ReactionDiffusion(KAPPA, eta, boundary=boundary), 6, DT)
    q = 0.27
    B = model.input_vector(q)
    for lam, b, a_d, b_d in zip(model.eigenvalues, B, model.A, model.B(q), strict=True):
        a_ref, b_ref = zoh_by_expm(lam, b, DT)
        assert a_d == pytest.approx(a_ref, rel=1e-13, abs=1e-15)
        assert b_d == pytest.approx(b_ref, rel=1e-12, abs=1e-15)


def test_zero_eigenvalue_uses_the_exact_limit():
    model = modal_model(ReactionDiffusion(KAPPA, 0.0), 4, DT)
    assert model.eigenvalues[0] == 0.0  # η = 0, Neumann: λ_0 = 0 exactly
    assert model.input_gain[0] == DT
    assert model.A[0] == 1.0
    assert model.n_unstable == 1  # a non-decaying mode belongs to the slow subsystem
    assert zoh_factor(np.array([0.0, 1e-300, -1e-9]), 0.5)[0] == 0.5
    small = zoh_factor(np.array([1e-9]), 0.5)[0]
    assert small == pytest.approx(0.5 + 1e-9 * 0.5**2 / 2, rel=1e-15)  # h + λh²/2


def test_simulate_and_step_follow_the_recursion():
    model = modal_model(ReactionDiffusion(KAPPA, ETA), 7, DT)
    rng = np.random.default_rng(0)
    u = rng.uniform(-9, 9, 20)
    q = np.linspace(0.1, 0.9, 20)
    x0 = rng.normal(size=7)
    X = model.simulate(x0, u, q)
    x = x0.copy()
    for i in range(20):
        a_d = np.exp(model.eigenvalues * DT)
        b_d = np.expm1(model.eigenvalues * DT) / model.eigenvalues * model.basis([q[i]])[0]
        x = a_d * x + b_d * u[i]
        np.testing.assert_allclose(X[:, i + 1], x, rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(model.step(X[:, i], u[i], q[i]), X[:, i + 1], rtol=1e-14)
    np.testing.assert_allclose(model.simulate(x0, u, 0.4), model.simulate(x0, u, np.full(20, 0.4)))


def test_dynamics_constraints_reproduce_the_simulation():
    model = modal_model(ReactionDiffusion(KAPPA, ETA), 5, DT)
    N = 8
    q = np.linspace(0.1, 0.6, N)
    u_val = np.sin(np.arange(N))
    x0 = model.project(lambda z: np.sin(np.pi * z))
    x, u = cp.Variable((5, N + 1)), cp.Variable(N)
    B = cp.Parameter((5, N))
    B.value = model.B(q)
    cons = dynamics_constraints(model, x, u, B) + [x[:, 0] == x0, u == u_val]
    prob = cp.Problem(cp.Minimize(0), cons)
    assert prob.is_dpp()
    prob.solve()
    np.testing.assert_allclose(x.value, model.simulate(x0, u_val, q), atol=1e-7)
    with pytest.raises(ValueError, match="shape"):
        dynamics_constraints(model, cp.Variable((5, N)), u, B)


def test_cached_arrays_are_read_only():
    model = modal_model(ReactionDiffusion(KAPPA, ETA), 5, DT)
    for arr in (model.eigenvalues, model.A, model.input_gain):
        with pytest.raises(ValueError):
            arr[0] = 0.0


# -- validation -----------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"kappa": 0.0, "eta": 1.0}, "kappa"),
        ({"kappa": -0.1, "eta": 1.0}, "kappa"),
        ({"kappa": float("nan"), "eta": 1.0}, "kappa"),
        ({"kappa": 0.1, "eta": float("inf")}, "eta"),
        ({"kappa": 0.1, "eta": 1.0, "length": 0.0}, "length"),
        ({"kappa": 0.1, "eta": 1.0, "boundary": "robin"}, "boundary"),
        ({"kappa": 0.1, "eta": 1.0, "boundary": None}, "boundary"),
    ],
)
def test_bad_pde_arguments_raise_value_errors_naming_them(kwargs, name):
    with pytest.raises(ValueError, match=name):
        ReactionDiffusion(**kwargs)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"n_modes": 0}, "n_modes"),
        ({"n_modes": 2.5}, "n_modes"),
        ({"n_modes": True}, "n_modes"),
        ({"dt": 0.0}, "dt"),
        ({"dt": -0.016}, "dt"),
        ({"actuator": "gauss"}, "actuator"),
        ({"actuator": "box"}, "actuator_width"),
        ({"actuator": "box", "actuator_width": 1.5}, "actuator_width"),
        ({"actuator": "point", "actuator_width": 0.1}, "actuator_width"),
    ],
)
def test_bad_model_arguments_raise_value_errors_naming_them(kwargs, name):
    args = {"n_modes": 15, "dt": DT} | kwargs
    with pytest.raises(ValueError, match=name):
        modal_model(ReactionDiffusion(KAPPA, ETA), **args)


def test_pde_must_be_a_reaction_diffusion():
    with pytest.raises(ValueError, match="pde"):
        modal_model("pde", 15, DT)
    with pytest.raises(ValueError, match="pde"):
        ModalModel(None, 15, DT)


@pytest.mark.parametrize("q", [-0.01, 1.01, float("nan"), [0.2, 1.3]])
def test_positions_outside_the_domain_are_rejected(q):
    model = modal_model(ReactionDiffusion(KAPPA, ETA), 5, DT)
    with pytest.raises(ValueError, match="position"):
        model.input_vector(q)
    with pytest.raises(ValueError, match="position"):
        model.B(q)
    with pytest.raises(ValueError, match="zeta"):
        model.point_functional(q)
    with pytest.raises(ValueError, match=r"^z must"):
        model.basis(q)


def test_simulate_rejects_mismatched_shapes():
    model = modal_model(ReactionDiffusion(KAPPA, ETA), 5, DT)
    with pytest.raises(ValueError, match="x0"):
        model.simulate(np.zeros(4), np.zeros(3), 0.5)
    with pytest.raises(ValueError, match="positions"):
        model.simulate(np.zeros(5), np.zeros(3), [0.5, 0.5])
    with pytest.raises(ValueError, match="x must have"):
        model.profile(np.zeros(4), [0.5])


@settings(max_examples=60, deadline=None)
@given(
    kappa=st.floats(allow_nan=True, allow_infinity=True),
    eta=st.floats(-50, 50),
    length=st.floats(0.1, 10),
    q=st.floats(allow_nan=True, allow_infinity=True),
)
def test_validation_property(kappa, eta, length, q):
    """Invalid κ always raises naming kappa; a position is accepted iff it is in [0, l]."""
    if not (math.isfinite(kappa) and kappa > 0):
        with pytest.raises(ValueError, match="kappa"):
            ReactionDiffusion(kappa, eta, length)
        return
    model = modal_model(ReactionDiffusion(kappa, eta, length), 3, DT)
    if math.isfinite(q) and 0.0 <= q <= length:
        B = model.input_vector(q)
        assert B.shape == (3,) and np.all(np.isfinite(B))
    else:
        with pytest.raises(ValueError, match="position"):
            model.input_vector(q)


def test_an_actuator_on_a_node_is_exactly_blind():
    """cos(π/2) is 6e-17 in floating point; the basis snaps it to 0 so (29f) fails
    structurally at ζ = 0.5, not within a solver tolerance."""
    m = wb.modal_model(wb.ReactionDiffusion(0.15, 1.6631), 15, 0.016)
    B = m.input_vector(0.5)
    assert B[1] == 0.0 and B[3] == 0.0 and B[0] == 1.0
    assert np.all(B[::2] != 0.0)


def test_an_overflowing_growth_rate_is_refused():
    with pytest.raises(ValueError, match="overflow"):
        wb.modal_model(wb.ReactionDiffusion(0.15, 1e5), 15, 0.016)
