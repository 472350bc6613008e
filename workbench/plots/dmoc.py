"""Figures for the DMOC part (paper §II-A, Fig. 2). They only consume results.

:func:`plot_transfer` draws a :class:`~workbench.dmoc.TransferSolution`;
:func:`plot_energy` draws energy histories computed by :func:`workbench.dmoc.integrate`
and :func:`workbench.reference.arm.euler`. Both use the object-oriented matplotlib API
and return a :class:`matplotlib.figure.Figure` without touching pyplot's state.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from workbench.plots.style import SLIDE_SIZE, finish


def _figure_and_axes(fig: Figure | None, axes: Sequence[Axes] | None, n: int, size):
    if axes is not None:
        axes = list(axes)
        if len(axes) != n:
            raise ValueError(f"axes must hold {n} Axes, got {len(axes)}")
        return axes[0].figure, axes
    if fig is None:
        fig = Figure(figsize=size, layout="constrained")
    return fig, list(fig.subplots(n, 1, sharex=True, squeeze=False)[:, 0])


def plot_transfer(
    sol,
    fig: Figure | None = None,
    axes: Sequence[Axes] | None = None,
    reference: Mapping[str, np.ndarray] | None = None,
    label: str = "DMOC",
    title: str | None = None,
) -> Figure:
    r"""Position, velocity and control of a DMOC transfer against time (Fig. 2).

    Parameters
    ----------
    sol : TransferSolution
        The transfer to draw. Positions are drawn at the nodes :math:`t_k`; each
        discrete velocity :math:`v_k` as a step over :math:`[t_k, t_{k+1}]` (it is the
        mean velocity there), with the imposed boundary velocities as open circles;
        each control :math:`u_{k+\alpha}` at its quadrature time :math:`t_k + \alpha h`.
    fig : Figure, optional
        Figure to draw three stacked axes into; a new one by default.
    axes : sequence of three Axes, optional
        Axes to draw into instead (position, velocity, control).
    reference : mapping, optional
        A continuous solution to overlay, with arrays under the keys ``"t"`` and any of
        ``"q"``, ``"v"``, ``"u"`` (e.g. from
        :class:`workbench.reference.arm.MinimumEnergyTransfer`).
    label : str
        Legend label of the DMOC curves.
    title : str, optional
        Figure title.

    Returns
    -------
    Figure
    """
    fig, (ax_q, ax_v, ax_u) = _figure_and_axes(fig, axes, 3, SLIDE_SIZE)
    ax_q.plot(sol.t, sol.q, "o-", ms=4, label=f"{label} nodes $q_k$")
    ax_v.stairs(sol.v, sol.t, baseline=None, label=f"{label} $v_k$ over each step")
    ax_v.plot(
        [sol.t[0], sol.t[-1]],
        [sol.v_start, sol.v_end],
        "o",
        mfc="none",
        color="C0",
        label="boundary velocities",
    )
    ax_u.plot(sol.t_control, sol.u, "o-", ms=4, label=f"{label} " + r"$u_{k+\alpha}$")
    if reference is not None:
        t = np.asarray(reference["t"])
        for ax, key in ((ax_q, "q"), (ax_v, "v"), (ax_u, "u")):
            if key in reference:
                ax.plot(t, reference[key], "k--", lw=1, label="continuous optimum")
    # The arm's position is on the bar, dimensionless like ζ and t, and so is its
    # velocity; its force is in the unit of its M, C, K (the Scenario's documented units).
    ax_q.set_ylabel("position q\n(dimensionless)")
    ax_v.set_ylabel("velocity v\n(dimensionless)")
    ax_u.set_ylabel("force u\n(the arm's unit)")
    ax_u.set_xlabel("time t (dimensionless)")
    for ax in (ax_q, ax_v, ax_u):
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best")
    if title is not None:
        fig.suptitle(title)
    return finish(fig)


def plot_energy(
    t: np.ndarray,
    energies: Mapping[str, np.ndarray],
    ax: Axes | None = None,
    fig: Figure | None = None,
    title: str | None = "Energy error of the free flow",
) -> Figure:
    r"""Relative energy error :math:`|E_k - E_0| / E_0` of several integrators.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Times.
    energies : mapping of str to ndarray of shape (n,)
        Energy histories by label, e.g. ``{"variational, α = ½": E_vi,
        "explicit Euler": E_euler}``.
    ax : Axes, optional
        Axes to draw into; otherwise a new axes in ``fig`` (or a new figure).
    title : str, optional

    Returns
    -------
    Figure
        One axes with a logarithmic error axis. Errors below 1e-16 are drawn at
        1e-16 (round-off).
    """
    if ax is None:
        if fig is None:
            fig = Figure(figsize=SLIDE_SIZE, layout="constrained")
        ax = fig.add_subplot()
    t = np.asarray(t, dtype=float)
    for name, E in energies.items():
        E = np.asarray(E, dtype=float)
        if E.shape != t.shape:
            raise ValueError(f"energies[{name!r}] must have shape {t.shape}, got {E.shape}")
        err = np.abs(E - E[0]) / abs(E[0])
        ax.semilogy(t, np.maximum(err, 1e-16), label=name)
    ax.set_xlabel("time t (dimensionless)")
    ax.set_ylabel(r"relative energy error $|E_k - E_0| / E_0$ (dimensionless)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="best")
    if title is not None:
        ax.set_title(title)
    return finish(ax.figure)
