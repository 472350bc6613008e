r"""The readable MMPC problem (26), (28), (29a)–(29f): states as variables, as printed.

This is the formulation students read, and the truth every faster path is tested
against: each line of the problem is one line of :func:`sparse_mmpc`.
The problem is stated once, in :func:`sparse_mmpc`.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import NamedTuple

import cvxpy as cp
import numpy as np

from workbench.modal.dynamics import dynamics_constraints
from workbench.modal.galerkin import ModalModel

#: Largest number of entries of one block of per-step input vectors, see :func:`blocks`.
B_BLOCK_ENTRIES = 750


def terminal_weights(model: ModalModel) -> np.ndarray:
    r"""Diagonal of the exact terminal cost of the stable modes, per unit of Q, shape (n,).

    With :math:`u = 0` from step :math:`N` on, a stable mode evolves as
    :math:`x_{n,N+k} = a_n^k x_{n,N}` with :math:`a_n = e^{\lambda_n h}`, so the tail of
    the stage cost :math:`\|x_i\|^2` from :math:`i = N` on is

    .. math::

        \sum_{k=0}^{\infty} a_n^{2k} x_{n,N}^2 = \frac{x_{n,N}^2}{1 - a_n^2},

    the diagonal solution :math:`P_f = A^T P_f A + I` of the discrete Lyapunov equation.
    The tail starts at :math:`i = N` because the stage sum (28) stops at :math:`N - 1`.
    The slow modes get 0: they are zero at :math:`N` by (29f) and stay there.
    """
    w = np.zeros(model.n_modes)
    a = model.A[model.fast]
    w[model.fast] = 1.0 / (1.0 - a * a)
    return w


def blocks(horizon: int, n_modes: int) -> list[slice]:
    """Step ranges of the blocks of per-step input vectors (one block for N·n ≤ 750).

    CVXPY's first DPP compile of an elementwise parameter × variable product grows with
    the square of the parameter's size; blocks of at most 750 entries keep it linear in N.
    """
    size = max(1, B_BLOCK_ENTRIES // n_modes)
    return [slice(k, min(k + size, horizon)) for k in range(0, horizon, size)]


def input_bounds(p: dict, u, columns: Mapping | None = None) -> list[cp.Constraint]:
    """(29c) hard input bounds on the expression u, each side where ``p`` holds it.

    With m inputs ``u`` is (N, m) and ``columns`` maps ``"u_min"``, ``"u_max"`` to the
    inputs whose side is finite (the parameter holds those inputs' bounds).
    """
    out = []
    for name in ("u_min", "u_max"):
        if name not in p:
            continue
        v = u if columns is None else u[:, columns[name]]
        out.append(p[name] <= v if name == "u_min" else v <= p[name])  # (29c)
    return out


def rate_limit(p: dict, du) -> list[cp.Constraint]:
    """The optional Δu limit of (26) on the expression Δu (per input: (N + 1, m))."""
    return [cp.abs(du) <= p["du_max"]] if "du_max" in p else []  # (26): |Δu_i| <= Δu_max


def input_constraints(p: dict, u, du, columns: Mapping | None = None) -> list[cp.Constraint]:
    """(29c) hard input bounds and the optional Δu limit of (26) on the expressions u, Δu."""
    return input_bounds(p, u, columns) + rate_limit(p, du)


class PointConstraints(NamedTuple):
    """(29d)-(29e) on some point values, and what they add to the objective."""

    rows: list[cp.Constraint]
    penalty: cp.Expression
    epsilon: cp.Variable | None
    #: the rows by equation: ``"29d"`` (the upper bound), ``"29e"`` (the lower bound)
    tags: dict[str, list[cp.Constraint]]


def point_constraints(p: Mapping[str, cp.Parameter], horizon: int, Sx) -> PointConstraints:
    """(29d)-(29e) on the point values ``Sx`` and the slack penalty (26).

    Soft (a slack ``epsilon`` of ``horizon`` entries) when ``p`` holds ``slack_weight``;
    each side only when ``p`` holds its bound ``x_max`` or ``x_min``.
    """
    if "slack_weight" in p:
        eps = cp.Variable(horizon, nonneg=True, name="epsilon")
        rho, sigma = p["slack_weight"], p["slack_quadratic_weight"]
        penalty = rho * cp.sum(eps) + sigma * cp.sum_squares(eps)  # (26), made exact
    else:
        eps, penalty = None, cp.Constant(0.0)
    slack = 0.0 if eps is None else eps
    tags = {"29d": [], "29e": []}
    if "x_max" in p:
        tags["29d"].append(Sx <= p["x_max"] + slack)  # (29d)
    if "x_min" in p:
        tags["29e"].append(-Sx <= -p["x_min"] + slack)  # (29e)
    return PointConstraints(tags["29d"] + tags["29e"], penalty, eps, tags)


class SparseMMPC(NamedTuple):
    """What :func:`sparse_mmpc` returns: the problem and its named parts."""

    problem: cp.Problem
    #: ``x``, ``u``, ``du`` and, with a soft point constraint, ``epsilon``
    variables: dict[str, cp.Variable]
    #: the parameters given, and the blocks ``B`` (or ``B_0``, ``B_1``, ...) of B̃(q_i)
    parameters: dict[str, cp.Parameter]
    B_blocks: list[cp.Parameter]
    #: the steps of the horizon each block of ``B_blocks`` covers
    block_slices: list[slice]
    #: (29d)-(29e), for their multipliers
    point_constraints: list[cp.Constraint]
    #: every constraint of ``problem`` once, grouped by the paper's equation number:
    #: ``"initial"`` (x_0 = x(ι)), ``"29a-29b"``, ``"25"`` (Δu), ``"29c"``, ``"26"``
    #: (the Δu limit), ``"29d"``, ``"29e"``, ``"29f"``; :func:`workbench.show` prints them
    constraints: dict[str, list[cp.Constraint]]


def sparse_mmpc(
    model: ModalModel,
    horizon: int,
    parameters: Mapping[str, cp.Parameter],
    cost_modes: str = "all",
    n_inputs: int = 1,
    columns: Mapping | None = None,
) -> SparseMMPC:
    r"""The sparse modal MPC problem (26), (28), (29a)–(29f), as the paper prints it.

    With modal states :math:`x_i \in \mathbb{R}^n` (slow :math:`x_s` first, fast
    :math:`x_f`), inputs :math:`u_i`, slacks :math:`\epsilon_i` and the actuator at
    :math:`q_i` during step :math:`i`:

    .. math::

        \begin{aligned}
        \min_{x,\,u,\,\epsilon}\quad
          & \sum_{i=0}^{N-1} \Big[ Q \sum_{n \in \mathcal{I}} x_{n,i}^2 + R\, u_i^2 \Big]
            + Q\, x_N^T P_f\, x_N
            + P \sum_{i=0}^{N} \Delta u_i^2
            + \sum_{i=1}^{N} \big(\rho\, \epsilon_i + \sigma \epsilon_i^2\big)
            && \text{(25), (26), (28)} \\
        \text{s.t.}\quad
          & x_0 = x(\iota) && \\
          & x_{s,i+1} = \tilde{A}_s x_{s,i} + \tilde{B}_s(q_i)\, u_i,
            \quad i = 0, \dots, N-1 && \text{(29a)} \\
          & x_{f,i+1} = \tilde{A}_f x_{f,i} + \tilde{B}_f(q_i)\, u_i,
            \quad i = 0, \dots, N-1 && \text{(29b)} \\
          & \Delta u_i = u_i - u_{i-1},\ u_{-1} = u_{prev},\ u_N = 0,
            \quad i = 0, \dots, N && \text{(25)} \\
          & u_{min} \le u_i \le u_{max}, \quad i = 0, \dots, N-1 && \text{(29c)} \\
          & |\Delta u_i| \le \Delta u_{max}, \quad i = 0, \dots, N && \text{(26)} \\
          & \tilde{S} x_i \le x^{max} + \epsilon_i,
            \quad i = 1, \dots, N && \text{(29d)} \\
          & -\tilde{S} x_i \le -x^{min} + \epsilon_i,
            \quad \epsilon_i \ge 0, \quad i = 1, \dots, N && \text{(29e)} \\
          & x_{us}(N) = x_{s,N} = 0 && \text{(29f)}
        \end{aligned}

    (29d)–(29e) print :math:`\tilde S_s x_s \le x^{max} - \tilde S_f x_f + \epsilon`; moving
    the fast part to the left gives :math:`\tilde S x_i` with :math:`\tilde S = (\tilde S_s,
    \tilde S_f)` the point functional at :math:`\zeta_c`.

    Here :math:`\tilde A = \operatorname{diag}(a_n)`, :math:`a_n = e^{\lambda_n h}`, and
    :math:`\tilde B(q)` are the exact ZOH model of :mod:`workbench.modal.galerkin`;
    :math:`S_n = \phi_n(\zeta_c)` is the point functional at the constraint point; by
    Parseval :math:`\sum_n x_{n,i}^2 = \|x(\cdot, t_i)\|_{L^2}^2`. With
    ``cost_modes="all"`` the set :math:`\mathcal{I}` is every mode and
    :math:`P_f = \operatorname{diag}(1/(1 - a_n^2))` on :math:`x_f`
    (:func:`terminal_weights`); with ``"slow"`` it is the slow modes and :math:`P_f = 0`.

    Parameters
    ----------
    model : ModalModel
    horizon : int
        :math:`N`.
    parameters : mapping of str to cvxpy.Parameter
        ``x0``, ``Q``, ``R``, ``du_weight``, ``u_prev``; the bounds that apply among
        ``u_min``, ``u_max``, ``du_max``, ``x_min``, ``x_max``; ``S`` with a point
        constraint; ``slack_weight`` and ``slack_quadratic_weight`` to soften it. Not
        changed: the returned ``parameters`` add the blocks of :math:`\tilde B(q_i)`.
    cost_modes : {"all", "slow"}
    n_inputs : int
        :math:`m`, with ``columns``.
    columns : mapping, optional
        Given: the problem with :math:`m` inputs of :func:`sparse_mmpc_inputs` (also for
        :math:`m = 1`), and the inputs each of ``u_min``, ``u_max`` bounds.

    Returns
    -------
    SparseMMPC
    """
    if columns is not None:
        return sparse_mmpc_inputs(model, horizon, parameters, cost_modes, n_inputs, columns)
    N, p = horizon, dict(parameters)
    n, slow, fast = model.n_modes, model.slow, model.fast
    cost_rows = slice(0, n) if cost_modes == "all" else slow  # the set I
    x = cp.Variable((n, N + 1), name="x")  # x(ι+i|ι), i = 0..N
    u = cp.Variable(N, name="u")  # u(ι+i|ι), i = 0..N-1
    du = cp.Variable(N + 1, name="du")  # Δu(ι+i|ι), i = 0..N
    variables = {"x": x, "u": u, "du": du}
    block_slices = blocks(N, n)
    B_blocks = [
        cp.Parameter(
            (n, b.stop - b.start),
            name="B" if len(block_slices) == 1 else f"B_{k}",
            value=np.zeros((n, b.stop - b.start)),
        )
        for k, b in enumerate(block_slices)
    ]
    for Bk in B_blocks:
        p[Bk.name()] = Bk
    Q, R, P = p["Q"], p["R"], p["du_weight"]

    # (25), (26), (28): stage cost i = 0..N-1 on the modes I, exact tail Q x_N^T P_f x_N,
    # input weight, Δu weight P; the slack penalty is added with (29d)-(29e) below
    stage = cp.sum_squares(x[cost_rows, :N])
    if cost_modes == "all":
        w_f = np.sqrt(terminal_weights(model)[fast])
        stage = stage + cp.sum_squares(cp.multiply(w_f, x[fast, N]))
    objective = Q * stage + R * cp.sum_squares(u) + P * cp.sum_squares(du)

    c: dict[str, list[cp.Constraint]] = {}  # the constraints, by equation number
    c["initial"] = [x[:, 0] == p["x0"]]  # x_0 = x(ι), the measured modal state
    # (29a)-(29b): x_{i+1} = Ã x_i + B̃(q_i) u_i, slow and fast modes, i = 0..N-1
    c["29a-29b"] = [
        row
        for b, Bk in zip(block_slices, B_blocks, strict=True)
        for row in dynamics_constraints(model, x[:, b.start : b.stop + 1], u[b], Bk)
    ]
    # (25): Δu_i = u_i - u_{i-1}, with u_{-1} = u_prev and u_N = 0
    c["25"] = [du == cp.hstack([u, 0.0]) - cp.hstack([p["u_prev"], u])]
    # (29c) and (26): u_min <= u_i <= u_max, |Δu_i| <= Δu_max
    c["29c"], c["26"] = input_bounds(p, u), rate_limit(p, du)
    # (29d)-(29e): S x_i <= x_max + ε_i, -S x_i <= -x_min + ε_i, i = 1..N
    rows: list[cp.Constraint] = []
    if "S" in p:
        point = point_constraints(p, N, p["S"] @ x[:, 1:])
        rows = point.rows
        c.update(point.tags)
        objective = objective + point.penalty
        if point.epsilon is not None:
            variables["epsilon"] = point.epsilon
    # (29f): x_us(N) = 0, the unstable modes vanish at the end of the horizon
    c["29f"] = [x[slow, N] == 0] if model.n_unstable else []
    c = {tag: group for tag, group in c.items() if group}
    problem = cp.Problem(cp.Minimize(objective), [row for group in c.values() for row in group])
    return SparseMMPC(problem, variables, p, B_blocks, block_slices, rows, c)


def sparse_mmpc_inputs(
    model: ModalModel,
    horizon: int,
    parameters: Mapping[str, cp.Parameter],
    cost_modes: str,
    n_inputs: int,
    columns: Mapping,
) -> SparseMMPC:
    r"""The sparse modal MPC with :math:`m` actuators, each its own input.

    Actuator :math:`j` stands at :math:`q_i^j` during step :math:`i`; the inputs are
    :math:`u_i = (u_i^1, \dots, u_i^m) \in \mathbb{R}^m` and the input map is
    :math:`\tilde B(q_i) = (\tilde B(q_i^1), \dots, \tilde B(q_i^m)) \in
    \mathbb{R}^{n \times m}`. :math:`R, P \in \mathbb{R}^{m \times m}` are positive
    definite (a number :math:`r` stands for :math:`r I`); bounds and the Δu limit hold
    per input:

    .. math::

        \begin{aligned}
        \min_{x,\,u,\,\epsilon}\quad
          & \sum_{i=0}^{N-1} \Big[ Q \sum_{n \in \mathcal{I}} x_{n,i}^2 + u_i^T R\, u_i \Big]
            + Q\, x_N^T P_f\, x_N
            + \sum_{i=0}^{N} \Delta u_i^T P\, \Delta u_i
            + \sum_{i=1}^{N} \big(\rho\, \epsilon_i + \sigma \epsilon_i^2\big)
            && \text{(25), (26), (28)} \\
        \text{s.t.}\quad
          & x_0 = x(\iota) && \\
          & x_{i+1} = \tilde{A} x_i + \sum_{j=1}^{m} \tilde{B}(q_i^j)\, u_i^j
            = \tilde A x_i + \tilde B(q_i)\, u_i,
            \quad i = 0, \dots, N-1 && \text{(29a)–(29b)} \\
          & \Delta u_i = u_i - u_{i-1},\ u_{-1} = u_{prev} \in \mathbb{R}^m,\ u_N = 0,
            \quad i = 0, \dots, N && \text{(25)} \\
          & u_{min}^j \le u_i^j \le u_{max}^j, \quad i = 0, \dots, N-1,\ j = 1 \dots m
            && \text{(29c)} \\
          & |\Delta u_i^j| \le \Delta u_{max}^j, \quad i = 0, \dots, N,\ j = 1 \dots m
            && \text{(26)} \\
          & \tilde{S} x_i \le x^{max} + \epsilon_i,\quad
            -\tilde{S} x_i \le -x^{min} + \epsilon_i, \quad \epsilon_i \ge 0,
            \quad i = 1, \dots, N && \text{(29d)–(29e)} \\
          & x_{s,N} = 0 && \text{(29f)}
        \end{aligned}

    The slacks are those of one actuator: one per step. ``parameters`` hold ``R_factor``
    and ``du_weight_factor``, the factors :math:`L` with :math:`R = L L^T`
    (:math:`u_i^T R u_i = \|L^T u_i\|^2`, DPP); ``u_prev`` (m,), ``u_min``/``u_max`` the
    finite sides of the inputs ``columns["u_min"]``/``columns["u_max"]``, ``du_max`` (m,).
    The input blocks of :math:`\tilde B` are ``B{j}`` (or ``B{j}_{k}`` for long horizons).
    """
    N, p, m = horizon, dict(parameters), n_inputs
    n, slow, fast = model.n_modes, model.slow, model.fast
    cost_rows = slice(0, n) if cost_modes == "all" else slow  # the set I
    x = cp.Variable((n, N + 1), name="x")  # x(ι+i|ι), i = 0..N
    u = cp.Variable((N, m), name="u")  # u(ι+i|ι), row i, i = 0..N-1
    du = cp.Variable((N + 1, m), name="du")  # Δu(ι+i|ι), i = 0..N
    variables = {"x": x, "u": u, "du": du}
    block_slices = blocks(N, n)
    one = len(block_slices) == 1
    B_blocks = [  # input j, steps b: B_blocks[j * len(block_slices) + k]
        cp.Parameter(
            (n, b.stop - b.start), name=f"B{j}" if one else f"B{j}_{k}",
            value=np.zeros((n, b.stop - b.start)),
        )
        for j in range(m)
        for k, b in enumerate(block_slices)
    ]  # fmt: skip
    for Bk in B_blocks:
        p[Bk.name()] = Bk
    Q, L_R, L_P = p["Q"], p["R_factor"], p["du_weight_factor"]

    # (25), (26), (28): stage cost on the modes I, exact tail, u_i^T R u_i, Δu_i^T P Δu_i
    stage = cp.sum_squares(x[cost_rows, :N])
    if cost_modes == "all":
        w_f = np.sqrt(terminal_weights(model)[fast])
        stage = stage + cp.sum_squares(cp.multiply(w_f, x[fast, N]))
    objective = Q * stage + cp.sum_squares(u @ L_R) + cp.sum_squares(du @ L_P)

    c: dict[str, list[cp.Constraint]] = {}
    c["initial"] = [x[:, 0] == p["x0"]]  # x_0 = x(ι)
    # (29a)-(29b): x_{i+1} = Ã x_i + Σ_j B̃(q_i^j) u_i^j, i = 0..N-1
    A = np.diag(model.A)
    nb = len(block_slices)
    c["29a-29b"] = [
        x[:, b.start + 1 : b.stop + 1]
        == A @ x[:, b.start : b.stop]
        + sum(
            cp.multiply(
                B_blocks[j * nb + k], cp.reshape(u[b, j], (1, b.stop - b.start), order="C")
            )
            for j in range(m)
        )
        for k, b in enumerate(block_slices)
    ]
    # (25): Δu_i = u_i - u_{i-1}, with u_{-1} = u_prev and u_N = 0
    u_prev = cp.reshape(p["u_prev"], (1, m), order="C")
    c["25"] = [du == cp.vstack([u, np.zeros((1, m))]) - cp.vstack([u_prev, u])]
    # (29c) and (26), per input: u_min^j <= u_i^j <= u_max^j, |Δu_i^j| <= Δu_max^j
    c["29c"], c["26"] = input_bounds(p, u, columns), rate_limit(p, du)
    # (29d)-(29e): S x_i <= x_max + ε_i, -S x_i <= -x_min + ε_i, i = 1..N
    rows: list[cp.Constraint] = []
    if "S" in p:
        point = point_constraints(p, N, p["S"] @ x[:, 1:])
        rows = point.rows
        c.update(point.tags)
        objective = objective + point.penalty
        if point.epsilon is not None:
            variables["epsilon"] = point.epsilon
    # (29f): x_us(N) = 0
    c["29f"] = [x[slow, N] == 0] if model.n_unstable else []
    c = {tag: group for tag, group in c.items() if group}
    problem = cp.Problem(cp.Minimize(objective), [row for group in c.values() for row in group])
    return SparseMMPC(problem, variables, p, B_blocks, block_slices, rows, c)
