"""The condensed data's structured products against the dense matrices they stand for.

The fast path's KKT check multiplies only the columns of :math:`c` and takes the slack's
columns from their known :math:`2\\sigma I` and :math:`\\mp I` blocks
(:meth:`~workbench.mmpc_condensed.CondensedData.products`). Here those products are
compared with plain dense products of the same :math:`H`, :math:`A` and :math:`T`, for
every shape of the constraint rows.
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

import workbench as wb
from workbench.mmpc_condensed import path_data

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
