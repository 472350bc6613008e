r"""Figures of the modal MPC: one plan over its horizon, and a closed-loop run.

These functions only consume an :class:`~workbench.mpc.MMPCSolution` or a
:class:`~workbench.loop.run.History`; they hold no model code. Each returns a
:class:`matplotlib.figure.Figure` (object-oriented matplotlib, no pyplot state), so they
work headless and in notebooks alike.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

BOUND_STYLE = {"color": "r", "ls": "--", "lw": 1}


def _bounds(ax: Axes, bounds: Sequence[float] | None, label: str) -> None:
    """Dashed lines at the finite bounds, labeled once."""
    if bounds is None:
        return
    finite = [b for b in bounds if math.isfinite(b)]
    for k, b in enumerate(finite):
        ax.axhline(b, label=label if k == 0 else None, **BOUND_STYLE)


def plot_plan(sol, n_modes_shown: int = 6, title: str | None = None) -> Figure:
    r"""An MMPC plan: predicted input, modal states, and the point value with its bounds.

    Parameters
    ----------
    sol : MMPCSolution
        A solved plan (``sol.ok``); infeasible plans have no prediction to draw.
    n_modes_shown : int
        How many of the first modal coordinates :math:`x_n(\iota+i|\iota)` to draw.
    title : str, optional
        Figure title.

    Top: :math:`u(\iota+i|\iota)` held over each step, bounds (29c) dashed. Middle: the
    first modal coordinates; the unstable ones reach 0 at the end of the horizon
    (29f). Bottom: the predicted :math:`x(\zeta_c) = S x_i` with the bounds of
    (29d)–(29e) and, on the right axis, the slacks :math:`\epsilon_i`, :math:`i \ge 1`.
    """
    sol.raise_for_status()
    t = sol.t
    fig = Figure(figsize=(7.5, 7), layout="constrained")
    ax_u, ax_x, ax_c = fig.subplots(3, 1, sharex=True)

    ax_u.stairs(sol.u, t, baseline=None, label="u(ι+i|ι)")
    _bounds(ax_u, sol.u_bounds, "bounds (29c)")
    ax_u.set(ylabel="input u", title=title or "MMPC plan over the horizon (all dimensionless)")
    ax_u.legend(loc="best", fontsize="small")

    for n in range(min(n_modes_shown, sol.x.shape[0])):
        ax_x.plot(t, sol.x[n], label=f"$x_{{{n}}}$")
    ax_x.axhline(0.0, color="0.6", lw=0.8)
    ax_x.set(ylabel="modal states")
    ax_x.legend(loc="best", fontsize="small", ncols=3)

    if sol.constraint_value is not None:
        ax_c.plot(t, sol.constraint_value, ".-", ms=3, label=r"$S x_i = x(\zeta_c)$")
    _bounds(ax_c, sol.x_bounds, "bounds (29d)-(29e)")
    ax_c.set(xlabel="prediction time t (dimensionless)", ylabel=r"$x(\zeta_c)$")
    lines = ax_c.get_legend_handles_labels()
    slack = ([], [])
    if np.max(sol.slack, initial=0.0) > 0:
        ax_s = ax_c.twinx()
        ax_s.plot(t[1:], sol.slack, color="C1", lw=1, label=r"slack $\epsilon_i$")
        ax_s.set_ylabel("slack ε", color="C1")
        slack = ax_s.get_legend_handles_labels()
    else:  # no axis for a slack that is zero all along: the title says so
        ax_c.set_title(r"slack $\epsilon_i$ = 0 over the whole horizon", fontsize="small")
    ax_c.legend(lines[0] + slack[0], lines[1] + slack[1], loc="best", fontsize="small")
    return fig


def plot_history(
    hist,
    u_bounds: Sequence[float] | None = None,
    x_bounds: Sequence[float] | None = None,
    title: str | None = None,
) -> Figure:
    r"""A closed-loop run: input, :math:`\|x\|`, the point value and the slack.

    Parameters
    ----------
    hist : History
        From :func:`workbench.loop.run.simulate_fixed` (or the policy's loop).
    u_bounds, x_bounds : (float, float), optional
        The input bounds (29c) and the point-state bounds (29d)–(29e), drawn dashed.
    title : str, optional
        Figure title.

    Panels, against time: the applied input (held over each sample); the plant's
    :math:`\|x(\cdot, t)\|_{L^2}` on a log axis, so that an exponential decay is a
    straight line; the plant's :math:`x(\zeta_c, t)`; the slack of the first
    constrained step of each plan.
    """
    fig = Figure(figsize=(7.5, 8), layout="constrained")
    ax_u, ax_n, ax_c, ax_s = fig.subplots(4, 1, sharex=True)

    ax_u.stairs(hist.u, hist.t, baseline=None, label="u(t)")
    _bounds(ax_u, u_bounds, "bounds (29c)")
    ax_u.set(ylabel="input u", title=title or "Closed loop with the modal MPC (all dimensionless)")
    ax_u.legend(loc="best", fontsize="small")

    norm = np.asarray(hist.l2_norm, dtype=float)
    ax_n.semilogy(hist.t, np.where(norm > 0, norm, np.nan), label="‖x(·, t)‖")
    ax_n.set(ylabel=r"$\|x\|_{L^2}$")
    ax_n.legend(loc="best", fontsize="small")

    ax_c.plot(hist.t, hist.constraint_value, label=r"$x(\zeta_c, t)$")
    _bounds(ax_c, x_bounds, "bounds (29d)-(29e)")
    ax_c.set(ylabel=r"$x(\zeta_c)$")
    ax_c.legend(loc="best", fontsize="small")

    ax_s.stairs(hist.slack, hist.t, baseline=0.0, color="C1", label="slack ε (first step)")
    ax_s.set(xlabel="time t (dimensionless)", ylabel="slack ε")
    ax_s.legend(loc="best", fontsize="small")
    if not np.max(hist.slack, initial=0.0) > 0:  # zero all along: one tick, and say so
        ax_s.set_ylim(-1.0, 1.0)
        ax_s.set_yticks([0.0])
        ax_s.set_title("slack ε = 0 throughout", fontsize="small")
    return fig
