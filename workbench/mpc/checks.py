"""Input checks and failure hints of :class:`~workbench.mpc.problem.MMPCProblem`.

Each check raises a :class:`TypeError` (wrong kind of value) or :class:`ValueError`
(wrong value) that names the argument and says what is allowed.
"""

from __future__ import annotations

import numpy as np

from workbench.mpc.solution import INFEASIBLE_STATUSES


def state(mpc, x0) -> np.ndarray:
    """``x0`` as an (n,) float array of finite modal coordinates."""
    n = mpc.model.n_modes
    if type(x0) is np.ndarray and x0.dtype == np.float64 and x0.shape == (n,):
        if not np.isfinite(x0).all():  # the closed loop's case: only this is left to check
            raise ValueError("x0 must be finite")
        return x0
    if isinstance(x0, bool | np.bool_):
        raise TypeError(f"x0 must be {n} real modal coordinates, got {x0!r}")
    try:
        arr = np.asarray(x0, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"x0 must be {n} real modal coordinates, got {x0!r}") from None
    if arr.shape != (n,):
        raise ValueError(
            f"x0 must have shape ({n},), one coordinate per mode, got shape {arr.shape}"
        )
    if not np.isfinite(arr).all():
        raise ValueError("x0 must be finite")
    return arr


def positions(mpc, positions) -> tuple[np.ndarray, bytes]:
    """Positions as an (N,) array and its cache key; checked unless already cached.

    On the plate (a model whose PDE has a ``domain``): one point (2,), held over the
    horizon, or one point per step, (N, 2); an (N, 2) array is the key's source.
    """
    N = mpc.horizon
    if isinstance(positions, bool | np.bool_) or (
        isinstance(positions, np.ndarray) and positions.dtype == bool
    ):
        raise TypeError(f"positions must be real numbers in the domain, got {positions!r}")
    try:
        arr = np.asarray(positions, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"positions must be real numbers, got {positions!r}") from None
    if mpc.multi:
        return _inputs_positions(mpc, arr)
    if mpc.model.pde.domain is not None:
        return _points(mpc, arr)
    if arr.ndim == 0:
        arr = np.full(N, float(arr))
    if arr.shape != (N,):
        raise ValueError(
            f"positions must be a float or have length horizon = {N}, got shape {arr.shape}"
        )
    key = arr.tobytes()
    if key not in mpc._paths:
        arr = mpc.model.pde.check_position("positions", arr)
    return arr, key


def _inputs_positions(mpc, arr: np.ndarray) -> tuple[np.ndarray, bytes]:
    """:func:`positions` with m actuators: one position each, (m,), held over the horizon,
    or one per step, (N, m); on the plate points, (m, 2) or (N, m, 2)."""
    N, m = mpc.horizon, mpc.n_inputs
    d = mpc.model.pde.dimension if mpc.model.pde.domain is not None else None
    one, path = ((m,), (N, m)) if d is None else ((m, d), (N, m, d))
    if arr.ndim == 0 and m == 1 and d is None:
        arr = np.full(path, float(arr))
    if arr.shape == one:
        arr = np.broadcast_to(arr, path)
    if arr.shape != path:
        raise ValueError(
            f"positions must have shape {one} (one per actuator, n_inputs = {m}) or "
            f"{path} (one per step and actuator), got shape {arr.shape}"
        )
    arr = np.ascontiguousarray(arr, dtype=float)
    key = arr.tobytes()
    if key not in mpc._paths:
        flat = arr.reshape(N * m, d) if d is not None else arr.reshape(N * m)
        mpc.model.pde.check_position("positions", flat)
    return arr, key


def inputs(mpc, u) -> np.ndarray:
    """``u_prev`` with m actuators: m finite numbers (a number is held for each)."""
    m = mpc.n_inputs
    if isinstance(u, bool | np.bool_):
        raise TypeError(f"u_prev must be {m} real numbers, got {u!r}")
    try:
        arr = np.asarray(u, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"u_prev must be {m} real numbers, got {u!r}") from None
    if arr.ndim == 0:
        arr = np.full(m, float(arr))
    if arr.shape != (m,):
        raise ValueError(f"u_prev must have shape ({m},), one per input, got {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"u_prev must be finite, got {u!r}")
    return arr


def _points(mpc, arr: np.ndarray) -> tuple[np.ndarray, bytes]:
    """:func:`positions` on a domain whose positions are points of shape (d,)."""
    N, d = mpc.horizon, mpc.model.pde.dimension
    if arr.shape == (d,):
        arr = np.tile(arr, (N, 1))
    if arr.shape != (N, d):
        raise ValueError(
            f"positions must be one point of shape ({d},) or one point per step of the "
            f"horizon, shape ({N}, {d}), got shape {arr.shape}"
        )
    arr = np.ascontiguousarray(arr)
    key = arr.tobytes()
    if key not in mpc._paths:
        arr = mpc.model.pde.check_position("positions", arr)
    return arr, key


def plan_violation(mpc, x0, q, u_prev: float, u, x, slack, s: float) -> float:
    r"""Largest violation of the constraints of (26), (29a)–(29f) by a plan, relative to
    the size :math:`s` of the problem (:func:`~workbench.mpc.problem.state_size`).

    The equalities (:math:`x_0 = x(\iota)`, each step of the dynamics (29a)–(29b), (29f))
    are measured against :math:`\max(s, \|x\|_\infty)`; each bound (29c), (26),
    (29d)–(29e) against :math:`s + |\text{bound}|`. (Step by step: states simulated from
    the inputs alone would grow the rounding errors with the unstable modes, by
    :math:`10^9` over 200 steps at :math:`\eta = 6.5`.) Non-finite numbers give ``inf``.
    """
    model = mpc.model
    if not (np.isfinite(u).all() and np.isfinite(x).all() and np.isfinite(slack).all()):
        return np.inf
    size = max(s, float(np.abs(x).max()))
    if mpc.multi:
        return _plan_violation_inputs(mpc, x0, q, u_prev, u, x, slack, s, size)
    residual = x[:, 1:] - model.A[:, None] * x[:, :-1] - model.B(q) * u
    worst = max(float(np.abs(x[:, 0] - x0).max()), float(np.abs(residual).max()))
    if model.n_unstable:
        worst = max(worst, float(np.abs(x[model.slow, -1]).max()))
    worst /= size

    def over(values, bound):  # values above ``bound``, relative to s + |bound|
        if not np.isfinite(bound):  # an open side
            return 0.0
        return max(0.0, float(np.max(values - bound)) / (s + abs(bound)))

    if mpc.u_bounds is not None:
        u_min, u_max = mpc.u_bounds
        worst = max(worst, over(u, u_max), over(-u, -u_min))
    if mpc.du_max is not None:
        du = np.diff(u, prepend=u_prev, append=0.0)
        worst = max(worst, over(np.abs(du), mpc.du_max))
    if mpc.x_bounds is not None:
        x_min, x_max = mpc.x_bounds
        point = mpc._S @ x[:, 1:]
        eps = slack if mpc.soft else 0.0
        worst = max(worst, over(point - eps, x_max), over(-point - eps, -x_min))
    return worst


def _plan_violation_inputs(mpc, x0, q, u_prev, u, x, slack, s, size) -> float:
    """:func:`plan_violation` with m inputs: ``u`` (N, m), bounds and Δu per input."""
    model = mpc.model
    Bd = mpc._input_map(q)
    residual = x[:, 1:] - model.A[:, None] * x[:, :-1] - np.einsum("nij,ij->ni", Bd, u)
    worst = max(float(np.abs(x[:, 0] - x0).max()), float(np.abs(residual).max()))
    if model.n_unstable:
        worst = max(worst, float(np.abs(x[model.slow, -1]).max()))
    worst /= size

    def over(values, bound):  # per input j: values[:, j] above bound[j]
        bound = np.asarray(bound, dtype=float)
        finite = np.isfinite(bound)
        if not finite.any():
            return 0.0
        excess = (values[:, finite] - bound[finite]) / (s + np.abs(bound[finite]))
        return max(0.0, float(excess.max()))

    if mpc.u_bounds is not None:
        u_min, u_max = (np.asarray(v, dtype=float) for v in mpc.u_bounds)
        worst = max(worst, over(u, u_max), over(-u, -u_min))
    if mpc.du_max is not None:
        m = mpc.n_inputs
        du = np.diff(u, axis=0, prepend=np.reshape(u_prev, (1, m)), append=np.zeros((1, m)))
        worst = max(worst, over(np.abs(du), mpc.du_max))
    if mpc.x_bounds is not None:
        x_min, x_max = mpc.x_bounds
        point = (mpc._S @ x[:, 1:])[:, None]
        eps = slack[:, None] if mpc.soft else 0.0
        worst = max(worst, over(point - eps, [x_max]), over(-point - eps, [-x_min]))
    return worst


def hint(mpc, q: np.ndarray, status: str, note: str = "") -> str:
    """What to change when the solve failed, for :meth:`MMPCSolution.raise_for_status`."""
    if status not in INFEASIBLE_STATUSES:
        text = (
            "the solver stopped without a certified optimum; try solver='CLARABEL', a "
            "larger iteration limit in solver_opts, or rescale Q, R and slack_weight"
        )
        if note:
            text = f"{note}; {text}"
        return text + (f" (the solver raised {mpc._error})" if mpc._error else "")
    if mpc.multi:  # every actuator at every step
        d = mpc.model.pde.dimension if mpc.model.pde.domain is not None else None
        q = q.reshape(-1, d) if d is not None else q.reshape(-1)
    B_slow = np.abs(mpc.model.input_vector(q)[:, mpc.model.slow])  # |B_n(q_i)|, (N, n_s)
    blind = np.flatnonzero(B_slow.max(axis=0) < 1e-9 * max(B_slow.max(), 1.0))
    hard = "input bounds (29c)" + (" and Δu limit (26)" if mpc.du_max is not None else "")
    if mpc.x_bounds is not None and not mpc.soft:
        hard += " and hard point constraint (29d)-(29e)"
    text = (
        f"the terminal equality (29f) on the unstable modes and the {hard} cannot all "
        "hold: move the actuator off a node of an unstable mode, widen u_bounds, or "
        "lengthen the horizon"
    )
    if blind.size:
        text = (
            f"the actuator sits on a node of unstable mode(s) {blind.tolist()} at every "
            "step (B_n(q) = 0), so it cannot steer them to zero as (29f) demands; " + text
        )
    return text
