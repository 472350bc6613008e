"""The high-fidelity plants against independent truth.

The truths are written out here: the series solution of the PDE for x0 = sin(πζ) (closed
-form cosine coefficients, exact ZOH per mode), the closed-form P1 eigenvalues, a P1
assembly and scipy.linalg.expm of its augmented matrix, scipy.integrate.quad, and the
exact balance of the total heat ∫x dζ under Neumann conditions.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from matplotlib.figure import Figure
from scipy.integrate import quad
from scipy.linalg import expm

from workbench.modal.galerkin import modal_model
from workbench.modal.pde import ReactionDiffusion
from workbench.plant.convergence import open_loop_study, sweep_inputs
from workbench.plant.interface import PlantRun
from workbench.plant.plants import FiniteElementPlant, ModalPlant
from workbench.plots.galerkin import plot_convergence, plot_spectrum

KAPPA, ETA, DT = 0.15, 1.6631, 0.016
PAPER = ReactionDiffusion(KAPPA, ETA)


def sine(z):
    return np.sin(np.pi * z)


def sweep(T):
    i = np.arange(T)
    return 9.0 * np.sin(3 * np.pi * i / T), 0.1 + 0.8 * i / (T - 1)


def sine_coefficients(n_modes):
    """Orthonormal cosine coefficients of sin(πζ) on [0, 1]."""
    n = np.arange(n_modes)
    a = np.zeros(n_modes)
    a[0] = 2 / math.pi
    even = (n >= 2) & (n % 2 == 0)
    a[even] = 2 * math.sqrt(2) / (math.pi * (1 - n[even] ** 2.0))
    return a


def cosine_basis(z, n_modes):
    phi = math.sqrt(2) * np.cos(np.outer(z, np.arange(n_modes) * math.pi))
    phi[:, 0] = 1.0
    return phi


def series_solution(u, q, n_modes, kappa=KAPPA, eta=ETA, dt=DT):
    """Modal coordinates (n, T+1) of the exact solution, mode by mode (Neumann, l = 1)."""
    lam = eta - kappa * (np.arange(n_modes) * math.pi) ** 2
    a, g = np.exp(lam * dt), np.expm1(lam * dt) / lam
    X = np.empty((n_modes, u.size + 1))
    X[:, 0] = sine_coefficients(n_modes)
    for i in range(u.size):
        X[:, i + 1] = a * X[:, i] + g * cosine_basis([q[i]], n_modes)[0] * u[i]
    return X


def fine_rule(sub=4000, order=5, length=1.0):
    """Gauss–Legendre on ``sub`` equal panels: they contain the nodes of every grid used
    here (so the P1 kinks fall on panel edges) and resolve every series mode."""
    xi, wi = np.polynomial.legendre.leggauss(order)
    edges = np.linspace(0.0, length, sub + 1)
    a, b = edges[:-1, None], edges[1:, None]
    return (0.5 * (a + b) + 0.5 * (b - a) * xi).ravel(), (0.5 * (b - a) * wi).ravel()


def series_profile(z, coefficients, chunk=2000):
    """Σ c_n φ_n(z) for coefficients (n, T+1), shape (len(z), T+1), in chunks of points."""
    n = coefficients.shape[0]
    return np.concatenate(
        [cosine_basis(z[i : i + chunk], n) @ coefficients for i in range(0, z.size, chunk)]
    )


def max_l2_distance(nodes, states, profile, rule):
    """max over t of ||x_h − x||_L2 with the P1 state (T+1, N) and x given on the rule."""
    z, w = rule
    fe = np.stack([np.interp(z, nodes, s) for s in states], axis=1)
    return np.sqrt(w @ (fe - profile) ** 2).max()


def rate(x, err):
    return np.polyfit(np.log(x), np.log(err), 1)[0]


# -- the finite-element discretization ------------------------------------------------------
@pytest.mark.parametrize(
    ("boundary", "length"), [("neumann", 1.0), ("dirichlet", 1.0), ("neumann", 2.0)]
)
def test_fe_eigenvalues_are_the_p1_closed_form_and_converge_at_h_squared(boundary, length):
    pde = ReactionDiffusion(KAPPA, ETA, length, boundary)
    first = 0 if boundary == "neumann" else 1
    n = np.arange(first, first + 6)
    k = n * math.pi / length
    exact = ETA - KAPPA * k**2
    grids = np.array([21, 41, 81, 161])
    errors = []
    for N in grids:
        plant = FiniteElementPlant(pde, DT, int(N))
        lam_h = plant.eigenvalues(6)
        h = length / (N - 1)
        # P1, consistent mass, uniform grid: μ_h = 6 (1 − cos kh) / (h² (2 + cos kh)).
        closed = ETA - KAPPA * 6 * (1 - np.cos(k * h)) / (h**2 * (2 + np.cos(k * h)))
        np.testing.assert_allclose(lam_h, closed, rtol=1e-9, atol=1e-9)
        assert np.all(lam_h <= exact + 1e-9)  # Rayleigh–Ritz: from below
        errors.append(np.abs(lam_h - exact).max())
    order = rate(length / (grids - 1), errors)
    print(f"\nFE eigenvalue error ({boundary}, l={length}) ~ h^{order:.3f}: {np.array(errors)}")
    assert 1.95 < order < 2.05


def p1_by_elements(N, length):
    """P1 mass and stiffness assembled element by element (dense)."""
    h = length / (N - 1)
    M, K = np.zeros((N, N)), np.zeros((N, N))
    for e in range(N - 1):
        idx = np.ix_([e, e + 1], [e, e + 1])
        M[idx] += h / 6 * np.array([[2, 1], [1, 2]])
        K[idx] += np.array([[1, -1], [-1, 1]]) / h
    return M, K


@pytest.mark.parametrize("boundary", ["neumann", "dirichlet"])
@pytest.mark.parametrize(("integrator", "N"), [("eigh", 31), ("expm", 31), ("eigh", 201)])
def test_fe_step_is_the_exact_exponential_of_the_semi_discrete_system(boundary, integrator, N):
    """At 201 nodes "eigh" drops most modes (they decay below 1e-30 in one step)."""
    length = 1.3
    pde = ReactionDiffusion(KAPPA, ETA, length, boundary)
    plant = FiniteElementPlant(pde, DT, N, integrator=integrator)
    M, K = p1_by_elements(N, length)
    free = np.arange(N) if boundary == "neumann" else np.arange(1, N - 1)
    Mf, Kf = M[np.ix_(free, free)], K[np.ix_(free, free)]
    m = free.size
    aug = np.zeros((2 * m, 2 * m))
    aug[:m, :m] = np.linalg.solve(Mf, ETA * Mf - KAPPA * Kf)
    aug[:m, m:] = np.linalg.inv(Mf)
    F = expm(DT * aug)
    rng = np.random.default_rng(1)
    s = np.zeros(N)
    s[free] = rng.normal(size=m)
    for q, u in [(0.0, 1.0), (0.417, -3.0), (length, 2.0), (0.5 * length, 0.7)]:
        load = np.array([max(0.0, 1 - abs(q - zj) / (length / (N - 1))) for zj in plant.nodes])
        expected = np.zeros(N)
        expected[free] = F[:m, :m] @ s[free] + F[:m, m:] @ load[free] * u
        np.testing.assert_allclose(plant.step(s, u, q), expected, rtol=1e-10, atol=1e-12)


def test_total_heat_balance_is_exact_with_a_moving_actuator():
    r"""Neumann: d/dt ∫x = η ∫x + u, whatever the grid, modes or actuator path."""
    u, q = sweep(40)
    for plant in (
        FiniteElementPlant(PAPER, DT, 23),
        FiniteElementPlant(PAPER, DT, 23, integrator="expm"),
        ModalPlant(PAPER, DT, 7),
    ):
        run = plant.run(sine, u, q)
        if isinstance(plant, FiniteElementPlant):
            heat = np.trapezoid(run.states, plant.nodes, axis=1)  # exact for P1
        else:
            heat = run.states[:, 0]  # ∫x = √l x_0
        expected = [heat[0]]
        for ui in u:
            expected.append(math.exp(ETA * DT) * expected[-1] + math.expm1(ETA * DT) / ETA * ui)
        np.testing.assert_allclose(heat, expected, rtol=1e-11)


def test_fe_initial_state_is_the_l2_projection():
    plant = FiniteElementPlant(PAPER, DT, 21)
    s = plant.initial_state(sine)
    h = 1 / 20
    for j in (0, 3, 10, 20):  # (x_h − f, ψ_j) = 0

        def hat(z, j=j):
            return max(0.0, 1 - abs(z - j * h) / h)

        res, _ = quad(
            lambda z, hat=hat: (np.interp(z, plant.nodes, s) - sine(z)) * hat(z),
            max(0, (j - 1) * h),
            min(1, (j + 1) * h),
            points=[j * h],
            epsabs=1e-15,
        )
        assert abs(res) < 1e-14
    errs = []
    for N in (21, 41, 81):
        p = FiniteElementPlant(PAPER, DT, N)
        errs.append(np.abs(p.initial_state(sine) - sine(p.nodes)).max())
    assert 1.9 < math.log2(errs[0] / errs[1]) < 2.1 and 1.9 < math.log2(errs[1] / errs[2]) < 2.1
    dirichlet = FiniteElementPlant(ReactionDiffusion(KAPPA, ETA, boundary="dirichlet"), DT, 21)
    s = dirichlet.initial_state(lambda z: 1.0 + z)
    assert s[0] == 0.0 and s[-1] == 0.0


@pytest.mark.parametrize("boundary", ["neumann", "dirichlet"])
def test_fe_readouts_are_exact_for_the_piecewise_linear_state(boundary):
    N, length = 11, 1.7
    pde = ReactionDiffusion(KAPPA, ETA, length, boundary)
    plant = FiniteElementPlant(pde, DT, N)
    rng = np.random.default_rng(2)
    s = rng.normal(size=N)
    if boundary == "dirichlet":
        s[[0, -1]] = 0.0

    def x(z):
        return np.interp(z, plant.nodes, s)

    # modal coordinates, including modes far beyond what 11 nodes resolve
    n_modes = 40
    coords = plant.modal_coordinates(s, n_modes)
    model = modal_model(pde, n_modes, DT)
    for k in (0, 1, 7, 25, 39):
        expected, _ = quad(
            lambda z, k=k: x(z) * model.basis(z)[0, k],
            0,
            length,
            points=plant.nodes[1:-1],
            limit=400,
            epsabs=1e-14,
        )
        assert coords[k] == pytest.approx(expected, abs=1e-12)
    norm2, _ = quad(lambda z: x(z) ** 2, 0, length, points=plant.nodes[1:-1], epsabs=1e-14)
    assert plant.l2_norm(s) == pytest.approx(math.sqrt(norm2), rel=1e-12)
    z = np.linspace(0, length, 37)
    np.testing.assert_allclose(plant.profile(s, z), x(z), atol=1e-14)
    assert plant.point_value(s, 0.41) == pytest.approx(float(x(0.41)), abs=1e-14)
    stacked = np.stack([s, 2 * s, -s])
    assert plant.modal_coordinates(stacked, 5).shape == (5, 3)
    np.testing.assert_allclose(plant.l2_norm(stacked), [1, 2, 1] * np.array(plant.l2_norm(s)))
    np.testing.assert_allclose(plant.point_value(stacked, 0.41), np.array([1, 2, -1]) * x(0.41))


def test_modal_plant_is_the_many_mode_series():
    plant = ModalPlant(PAPER, DT, 60)
    u, q = sweep(30)
    run = plant.run(sine, u, q)
    np.testing.assert_allclose(run.states.T, series_solution(u, q, 60), atol=1e-12, rtol=1e-12)
    s = run.states[-1]
    norm2, _ = quad(lambda z: plant.profile(s, [z])[0] ** 2, 0, 1, limit=400)
    assert plant.l2_norm(s) == pytest.approx(math.sqrt(norm2), rel=1e-9)
    np.testing.assert_allclose(plant.modal_coordinates(s, 15), s[:15])
    assert plant.point_value(s, 0.41) == pytest.approx(cosine_basis([0.41], 60)[0] @ s)


# -- the open-loop experiment of the issue ----------------------------------------------------
def test_open_loop_modal_models_and_fe_plant_agree_and_converge():
    T = 150
    u, q = sweep(T)
    np.testing.assert_allclose(np.stack(sweep_inputs(T, DT)), np.stack([u, q]), atol=1e-15)
    R = 2000  # the series truth; its own tail at 2000 modes is ~4e-5 in L2
    truth = series_solution(u, q, R)
    scale = np.linalg.norm(truth, axis=0).max()

    # Modal models: their coordinates are exact; the error is the neglected tail.
    modes = np.array([5, 10, 15, 30, 60, 120, 200])
    tails = np.array([np.linalg.norm(truth[N:], axis=0).max() for N in modes])
    m15 = modal_model(PAPER, 15, DT)
    x15 = m15.simulate(m15.project(sine), u, q)
    np.testing.assert_allclose(x15, truth[:15], atol=1e-12 * scale)
    p200 = ModalPlant(PAPER, DT, 200).run(sine, u, q)
    np.testing.assert_allclose(p200.states.T, truth[:200], atol=1e-12 * scale)
    assert np.all(np.diff(tails) < 0)
    mode_order = rate(modes[2:], tails[2:])
    assert -1.65 < mode_order < -1.4

    # FE plants: modal coordinates (what the controller sees) and the L2 profile error.
    grids = np.array([51, 101, 201, 401])
    rule = fine_rule()
    exact_profile = series_profile(rule[0], truth)
    modal_err, l2_err, runs = [], [], {}
    for N in grids:
        plant = FiniteElementPlant(PAPER, DT, int(N))
        run = plant.run(sine, u, q)
        runs[int(N)] = run
        modal_err.append(np.linalg.norm(run.modal_coordinates(15) - truth[:15], axis=0).max())
        l2_err.append(max_l2_distance(plant.nodes, run.states, exact_profile, rule))
    modal_err, l2_err = np.array(modal_err), np.array(l2_err)
    h = 1.0 / (grids - 1)
    modal_order, l2_order = rate(h, modal_err), rate(h, l2_err)

    # The three agree: 15 modes vs FE ≈ the 15-mode tail; 200 modes vs FE by the triangle
    # inequality through the truth.
    nodes401, states401 = np.linspace(0, 1, 401), runs[401].states
    d15 = max_l2_distance(nodes401, states401, series_profile(rule[0], x15), rule)
    d200 = max_l2_distance(nodes401, states401, series_profile(rule[0], p200.states.T), rule)

    lines = [
        f"open loop: T = {T}, dt = {DT}, u = 9 sin(3 pi i/T), q: 0.1 -> 0.9, "
        f"max||x|| = {scale:.4g}",
        f"{'modes':>6} {'L2 tail':>10} {'relative':>9}",
        *[f"{N:>6d} {e:>10.3e} {e / scale:>9.2e}" for N, e in zip(modes, tails, strict=True)],
        f"  order in N: {mode_order:.3f}",
        f"{'nodes':>6} {'15 coords':>10} {'L2':>10}",
        *[
            f"{N:>6d} {a:>10.3e} {b:>10.3e}"
            for N, a, b in zip(grids, modal_err, l2_err, strict=True)
        ],
        f"  order in h: coords {modal_order:.3f}, L2 {l2_order:.3f}",
        f"||x_15 - x_FE401|| = {d15:.3e}, ||x_200 - x_FE401|| = {d200:.3e}",
    ]
    print("\n" + "\n".join(lines))

    assert np.all(np.diff(modal_err) < 0) and np.all(np.diff(l2_err) < 0)
    assert 1.9 < modal_order < 2.1
    # The profile has a kink under the actuator; off the nodes P1 resolves it to h^{3/2}.
    assert 1.35 < l2_order < 1.65
    assert d15 == pytest.approx(tails[2], rel=0.05)
    assert d200 <= tails[-1] + l2_err[-1] + 1e-4
    assert d15 < 1e-3 * scale


def test_open_loop_study_and_its_figures():
    study = open_loop_study(
        PAPER,
        steps=60,
        mode_counts=(5, 10, 20, 40),
        node_counts=(51, 101, 201),
        reference_modes=400,
    )
    assert np.all(np.diff(study.mode_tail) < 0) and np.all(np.diff(study.node_modal_error) < 0)
    np.testing.assert_allclose(study.mode_l2_error, study.mode_tail, rtol=0.1)
    assert 1.8 < study.node_modal_rate < 2.2
    assert -1.8 < study.mode_rate < -1.3
    table = study.table()
    print("\n" + table)
    assert "observed order in N" in table and "observed order in h" in table
    assert len(table.splitlines()) == 2 + 4 + 1 + 1 + 2 + 3 + 1
    fig = plot_convergence(study)
    assert isinstance(fig, Figure) and len(fig.axes) == 4
    model = modal_model(PAPER, 15, DT)
    fig = plot_spectrum(model)
    assert isinstance(fig, Figure)
    red = [line for line in fig.axes[0].get_lines() if line.get_color() == "tab:red"]
    assert len(red[0].get_xdata()) == model.n_unstable == 2


# -- interface ----------------------------------------------------------------------------------
@pytest.mark.parametrize("make", [lambda: FiniteElementPlant(PAPER), lambda: ModalPlant(PAPER)])
def test_plant_interface(make):
    plant = make()
    assert plant.dt == 0.016 and plant.pde is PAPER
    s0 = plant.initial_state(sine)
    assert s0.shape == (plant.dim,)
    s0_copy = s0.copy()
    s1 = plant.step(s0, 1.5, 0.3)
    np.testing.assert_array_equal(s0, s0_copy)  # step does not modify its argument
    assert s1.shape == s0.shape
    u = np.linspace(-1, 1, 12)
    run = plant.run(sine, u, 0.3)
    np.testing.assert_allclose(run.states[1], plant.step(s0, u[0], 0.3))
    np.testing.assert_allclose(run.t, np.arange(13) * 0.016)
    assert run.positions.shape == (12,) and run.u.shape == (12,)
    assert run.states.shape == (13, plant.dim)
    np.testing.assert_allclose(run.states, plant.run(sine, u, np.full(12, 0.3)).states)
    assert run.modal_coordinates(15).shape == (15, 13)
    assert run.profile(np.linspace(0, 1, 9)).shape == (9, 13)
    assert run.point_values(0.41).shape == (13,) and run.l2_norms().shape == (13,)
    assert isinstance(plant.point_value(s1, 0.41), float)
    assert isinstance(plant.l2_norm(s1), float)
    assert isinstance(run, PlantRun)
    with pytest.raises(dataclasses.FrozenInstanceError):
        run.t = None
    with pytest.raises(ValueError):
        run.states[0, 0] = 1.0


def test_dirichlet_plant_keeps_zero_end_values_and_ignores_an_actuator_at_the_wall():
    pde = ReactionDiffusion(KAPPA, ETA, boundary="dirichlet")
    plant = FiniteElementPlant(pde, DT, 41)
    run = plant.run(sine, np.full(10, 5.0), np.linspace(0.0, 1.0, 10))
    assert np.all(run.states[:, [0, -1]] == 0.0)
    s = plant.initial_state(sine)
    np.testing.assert_allclose(plant.step(s, 5.0, 0.0), plant.step(s, 0.0, 0.5), atol=1e-14)


# -- validation ---------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("make", "name"),
    [
        (lambda: FiniteElementPlant(PAPER, dt=0.0), "dt"),
        (lambda: FiniteElementPlant(PAPER, dt=-1.0), "dt"),
        (lambda: FiniteElementPlant(PAPER, n_nodes=4), "n_nodes"),
        (lambda: FiniteElementPlant(PAPER, n_nodes=5000), "n_nodes"),
        (lambda: FiniteElementPlant(PAPER, n_nodes=100.0), "n_nodes"),
        (lambda: FiniteElementPlant(PAPER, integrator="euler"), "integrator"),
        (lambda: FiniteElementPlant("pde"), "pde"),
        (lambda: ModalPlant(PAPER, n_modes=0), "n_modes"),
        (lambda: ModalPlant(PAPER, dt=0.0), "dt"),
        (lambda: ModalPlant(None), "pde"),
    ],
)
def test_bad_plant_arguments_raise_value_errors_naming_them(make, name):
    with pytest.raises(ValueError, match=name):
        make()


@pytest.mark.parametrize(
    "make", [lambda: FiniteElementPlant(PAPER, n_nodes=21), lambda: ModalPlant(PAPER, n_modes=20)]
)
def test_bad_call_arguments_raise_value_errors_naming_them(make):
    plant = make()
    s = plant.initial_state(sine)
    for q in (-0.1, 1.1, float("nan")):
        with pytest.raises(ValueError, match="q"):
            plant.step(s, 1.0, q)
    with pytest.raises(ValueError, match="u"):
        plant.step(s, float("inf"), 0.5)
    with pytest.raises(ValueError, match="s must"):
        plant.step(s[:-1], 1.0, 0.5)
    with pytest.raises(ValueError, match="positions"):
        plant.run(sine, np.zeros(5), np.full(4, 0.5))
    with pytest.raises(ValueError, match="positions"):
        plant.run(sine, np.zeros(5), 1.5)
    with pytest.raises(ValueError, match="u must"):
        plant.run(sine, [], 0.5)
    with pytest.raises(ValueError, match="zeta"):
        plant.point_value(s, 2.0)
    with pytest.raises(ValueError, match="n_modes"):
        plant.modal_coordinates(s, 0)
    with pytest.raises(ValueError, match="f must be a callable"):
        plant.initial_state(np.zeros(3))
    with pytest.raises(ValueError, match=r"^z must"):
        plant.profile(s, [-1.0])


def test_modal_plant_cannot_report_modes_it_does_not_have():
    plant = ModalPlant(PAPER, n_modes=20)
    with pytest.raises(ValueError, match="n_modes"):
        plant.modal_coordinates(np.zeros(20), 21)


_PLANT = FiniteElementPlant(PAPER, DT, 11)


@settings(max_examples=60, deadline=None)
@given(
    q=st.floats(allow_nan=True, allow_infinity=True),
    n_nodes=st.integers(-5, 30) | st.integers(2002, 10**9),
)
def test_validation_property(q, n_nodes):
    """A position is accepted iff it is in [0, l]; a grid iff it has 5 to 2001 nodes."""
    s = np.ones(11)
    if math.isfinite(q) and 0.0 <= q <= 1.0:
        assert np.all(np.isfinite(_PLANT.step(s, 1.0, q)))
    else:
        with pytest.raises(ValueError, match="q"):
            _PLANT.step(s, 1.0, q)
    if 5 <= n_nodes <= 2001:
        assert FiniteElementPlant(PAPER, DT, n_nodes).dim == n_nodes
    else:
        with pytest.raises(ValueError, match="n_nodes"):
            FiniteElementPlant(PAPER, DT, n_nodes)
