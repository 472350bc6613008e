"""The readable modal dynamics constraints (29a)-(29b), the MPC's prediction model."""

from __future__ import annotations

import cvxpy as cp
import numpy as np

from workbench.modal.galerkin import ModalModel


def dynamics_constraints(
    model: ModalModel, x: cp.Variable, u: cp.Variable, B: cp.Parameter
) -> list[cp.Constraint]:
    r"""The reduced dynamics (29a)–(29b) as CVXPY constraints.

    .. math::

        x_{i+1} = \tilde{A} x_i + \tilde{B}(q_i)\, u_i, \qquad i = 0, \dots, N-1,

    with :math:`\tilde{A} = \operatorname{diag}(e^{\lambda_n h})` constant and the per-step
    input vectors :math:`\tilde{B}(q_i)` held in the parameter ``B`` of shape (n, N), so
    that the actuator may move inside the horizon without recompiling. The product of a
    parameter and a variable keeps the problem DPP.

    Parameters
    ----------
    model : ModalModel
    x : cp.Variable, shape (n, N + 1)
    u : cp.Variable, shape (N,)
    B : cp.Parameter, shape (n, N)
    """
    n, N = model.n_modes, u.shape[0]
    if x.shape != (n, N + 1) or B.shape != (n, N):
        raise ValueError(
            f"expected x of shape {(n, N + 1)} and B of shape {(n, N)}, "
            f"got {x.shape} and {B.shape}"
        )
    A = np.diag(model.A)
    return [x[:, 1:] == A @ x[:, :-1] + cp.multiply(B, cp.reshape(u, (1, N), order="C"))]
