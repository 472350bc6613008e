"""The condensed data's structured products against the dense matrices they stand for.

The fast path's KKT check multiplies only the columns of :math:`c` and takes the slack's
columns from their known :math:`2\\sigma I` and :math:`\\mp I` blocks
(:meth:`~workbench.mpc.condensed.CondensedData.products`). Here those products are
compared with plain dense products of the same :math:`H`, :math:`A` and :math:`T`, for
every shape of the constraint rows.
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

import workbench as wb
from workbench.mpc import condensing as condensed
from workbench.mpc.condensed import path_data
from workbench.mpc.condensing import riccati

N = 12
SHAPES = {
    "soft, both sides": {"x_bounds": (-1.0, 2.0)},
    "soft, upper side": {"x_bounds": (-np.inf, 2.0)},
    "soft, lower side": {"x_bounds": (-1.0, np.inf)},
    "hard": {"x_bounds": (-1.0, 2.0), "slack_weight": np.inf},
    "with Δu rows": {"x_bounds": (-1.0, 2.0), "du_max": 3.0, "du_weight": 0.1},
    "no point constraint": {"x_bounds": None},
}


@pytest.mark.parametrize("shape", SHAPES)
def test_structured_products_equal_the_dense_ones(shape):
    kw = dict(SHAPES[shape])
    x_bounds = kw.pop("x_bounds")
    model = wb.modal_model(wb.ReactionDiffusion(kappa=0.15, eta=1.1), n_modes=6, dt=0.016)
    point = None if x_bounds is None else 0.41
    mpc = wb.build_mmpc(
        model, N, 100.0, 0.01, (-9.0, 9.0), x_bounds, point,
        formulation="condensed", solver="DAQP", **kw,
    )  # fmt: skip
    data = path_data(mpc, np.linspace(0.2, 0.6, N))
    rng = np.random.default_rng(7)
    z = rng.standard_normal(data.nz)
    lam_rows = rng.standard_normal(len(data.A))
    T0 = np.hstack([data.pred.T, np.zeros((N, data.nz - N))])

    Hz, Az, Tc = data.products(z)
    dense = (data.H @ z, data.A @ z, T0 @ z)
    for got, want in zip((Hz, Az, Tc), dense, strict=True):
        assert got.shape == want.shape
        assert_allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())
    want = lam_rows @ data.A
    assert_allclose(
        data.transposed_product(lam_rows), want, rtol=1e-12, atol=1e-12 * np.abs(want).max()
    )
    # the slack's blocks are what the products assume: 2σI, and ∓I beside the point rows
    if data.soft:
        sigma = mpc.slack_quadratic_weight
        assert_allclose(data.H[N:, N:], 2.0 * sigma * np.eye(N))
        assert not data.H[:N, N:].any()


def _problem_data(n=7, N=30, seed=1):
    rng = np.random.default_rng(seed)
    a = np.exp(-np.linspace(-0.02, 2.0, n))  # one unstable mode first, like the bar's
    return rng, a, rng.standard_normal((n, N)), rng.standard_normal(n)


def test_riccati_matches_the_textbook_recursion_and_stays_symmetric():
    rng, a, Bd, _ = _problem_data()
    n, N = Bd.shape
    Qw, R, PN = rng.random(n) + 0.1, 0.01, rng.random(n)
    K, r, P0 = riccati(a, Bd, Qw, R, PN)
    # the module docstring's formulas with dense matrices
    A, P = np.diag(a), np.diag(PN)
    for i in range(N - 1, -1, -1):
        B = Bd[:, [i]]
        r_i = R + (B.T @ P @ B).item()
        K_i = -(B.T @ P @ A).ravel() / r_i
        assert_allclose(r[i], r_i, rtol=1e-13)
        assert_allclose(K[i], K_i, rtol=1e-12, atol=1e-14 * np.abs(K_i).max())
        P = np.diag(Qw) + A.T @ P @ A - r_i * np.outer(K_i, K_i)
    assert_allclose(P0, P, rtol=1e-12, atol=1e-14 * np.abs(P).max())
    assert np.array_equal(P0, P0.T)


@pytest.mark.parametrize("map_bytes", [None, 0])  # the state map kept, or not
def test_prediction_matrices_match_a_step_by_step_simulation(monkeypatch, map_bytes):
    if map_bytes is not None:
        monkeypatch.setattr(condensed, "STATE_MAP_BYTES", map_bytes)
    rng, a, Bd, S = _problem_data()
    n, N = Bd.shape
    pred = condensed.prediction(a, Bd, 1, 100.0, 0.01, np.ones(n), rng.random(n), S)
    assert (pred.states is None) == (map_bytes == 0)
    x0, c = rng.standard_normal(n), rng.standard_normal(N)
    x, u = np.empty((n, N + 1)), np.empty(N)
    x[:, 0] = x0
    for i in range(N):  # u_i = K_i x_i + c_i, x_{i+1} = Ã x_i + B_i u_i
        u[i] = pred.K[i] @ x[:, i] + c[i]
        x[:, i + 1] = a * x[:, i] + Bd[:, i] * u[i]
    scale = np.abs(x).max()
    assert_allclose(pred.Ux @ x0 + pred.T @ c, u, rtol=1e-12, atol=1e-12 * np.abs(u).max())
    assert_allclose(pred.Fx @ x0 + pred.H @ c, S @ x[:, 1:], rtol=1e-12, atol=1e-12 * scale)
    assert_allclose(pred.Ex @ x0 + pred.E @ c, x[:1, N], rtol=1e-12, atol=1e-12 * scale)
    assert_allclose(pred.predict(x0, c), x, rtol=1e-12, atol=1e-12 * scale)
