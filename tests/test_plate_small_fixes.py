"""Two small fixes on the plate (issue 25).

* ``modal_model`` warns (:class:`~workbench.modal.EigenspaceCutWarning`) when
  ``n_modes`` ends inside a repeated eigenvalue, with the tie tolerance of the
  rectangle's ordering (``TIE_TOLERANCE``): on a square ``n = 2`` keeps (0, 0), (0, 1)
  but not (1, 0); the text names n_modes, the eigenvalue and the nearest whole counts.
* the policy's reason for an infeasible candidate on the plate names a blind mode by
  its (j, k), also where it quotes the MPC's hint (which names it by model index).
"""

from __future__ import annotations

import re
import warnings

import numpy as np
import pytest

import workbench as wb
from workbench.modal import TIE_TOLERANCE, EigenspaceCutWarning, Rectangle
from workbench.policy.nodes import infeasible_reason

DT = 0.016


def model(plate, n, kappa=0.05, eta=1.0):
    return wb.modal_model(wb.ReactionDiffusion(kappa, eta, domain=plate), n, DT)


def test_a_square_cut_inside_the_pair_10_01_warns_with_the_counts_around_it():
    with pytest.warns(EigenspaceCutWarning) as rec:
        m = model(Rectangle(), 2)
    text = str(rec[0].message)
    lam = 1.0 - 0.05 * np.pi**2
    assert m.eigenvalues[1] == pytest.approx(lam)
    assert "n_modes = 2" in text and f"{lam:.6g}" in text
    assert "keeps (0, 1) but not (1, 0)" in text
    assert "n_modes = 1 (below) or 3 (above)" in text
    assert issubclass(EigenspaceCutWarning, UserWarning)
    assert rec[0].filename == __file__  # points at the caller


@pytest.mark.parametrize(
    ("plate", "cuts"),
    [
        (Rectangle(), {2: (1, 3), 5: (4, 6), 7: (6, 8), 10: (9, 11), 4: None}),
        (Rectangle(1.0, 1.0, "dirichlet", "dirichlet"), {2: (1, 3), 5: (4, 6)}),
        # (L1/L2)^2 = 9 is not exact in binary: (3, 0) and (0, 1) tie within TIE_TOLERANCE
        (Rectangle(1.0, 1.0 / 3.0), {4: (3, 5)}),
        (Rectangle(1.0, 0.6), {15: (14, 16), 39: (38, 40)}),
    ],
)
def test_eigenspace_cut_matches_the_ordering_ties(plate, cuts):
    ratio = (plate.length_1 / plate.length_2) ** 2
    jk = plate.mode_indices(60).astype(float)
    key = jk[:, 0] ** 2 + ratio * jk[:, 1] ** 2
    for n in range(1, 12 if plate.length_2 != 0.6 else 41):
        tied = abs(key[n] - key[n - 1]) <= TIE_TOLERANCE * key[n]
        assert (plate.eigenspace_cut(n) is not None) == tied, n
    for n, whole in cuts.items():  # the nearest counts that keep whole eigenspaces
        assert plate.eigenspace_cut(n) == whole, n


def test_whole_eigenspaces_and_the_bar_do_not_warn():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        model(Rectangle(), 3)
        model(Rectangle(1.0, 0.6), 30)  # the benchmark's plate study
        wb.modal_model(wb.ReactionDiffusion(0.05, 1.0), 2, DT)


class _Failed:
    status = "infeasible"
    hint = (
        "the actuator sits on a node of unstable mode(s) [1, 2] at every step "
        "(B_n(q) = 0), so it cannot steer them to zero as (29f) demands; ..."
    )


def test_the_plate_reason_names_the_mpcs_blind_modes_by_j_k():
    m = model(Rectangle(1.0, 0.6), 10, eta=1.6631)
    assert m.pde.wavenumbers(10)[1:3].tolist() == [[1, 0], [0, 1]]
    # off every nodal line: the reason is the MPC's status and hint, with (j, k) names
    reason = infeasible_reason(m, (0.2, 0.1), _Failed())
    assert "mode(s) (1, 0), (0, 1) at every step" in reason
    assert not re.search(r"\[\d", reason)
    # on the bar the hint's indices stay as they are
    bar = wb.modal_model(wb.ReactionDiffusion(0.15, 1.6631), 8, DT)
    assert "[1, 2]" in infeasible_reason(bar, 0.1, _Failed())
