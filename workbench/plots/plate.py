r"""Figures of a plate study (issue 25): heat maps with the arm's path, input, arm, constraint.

These functions only consume results: :class:`~workbench.loop.run.History` objects of
closed loops on the plate (``position`` (T, 2), ``z`` (Z, 2) on an
:math:`n_1 \times n_2` tensor grid with :math:`\zeta_1` slow, ``profile`` (T+1, Z)) and
plain numbers; they hold no model code. Each returns a slide-sized
:class:`matplotlib.figure.Figure` (:mod:`workbench.plots.style`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib import patches
from matplotlib.figure import Figure

from workbench.plots.style import INPUT, TIME, finish, number_format, slide_figure

ZETA_1 = r"$\zeta_1$ (dimensionless)"
ZETA_2 = r"$\zeta_2$ (dimensionless)"
PLATE_STATE = r"state $x(\zeta_c, t)$ (dimensionless)"
BOUND_STYLE = {"color": "tab:red", "ls": "--", "lw": 1.5}


def grid_shape(z: np.ndarray) -> tuple[int, int]:
    """``(n_1, n_2)`` of the tensor grid ``z`` (Z, 2), :math:`\\zeta_1` slow."""
    z = np.asarray(z, dtype=float)
    n2 = int(np.flatnonzero(z[:, 0] != z[0, 0])[0]) if np.any(z[:, 0] != z[0, 0]) else len(z)
    return len(z) // n2, n2


def snapshot_indices(hist, count: int = 4) -> list[int]:
    """``count`` sample indices spread over the first half of the run, the start first."""
    last = max(1, (len(hist.t) - 1) // 2)
    return sorted({int(round(v)) for v in np.linspace(0, last, count)})


def plot_plate_snapshots(
    hist,
    candidates: Sequence[tuple[float, float]] = (),
    constraint_point: tuple[float, float] | None = None,
    indices: Sequence[int] | None = None,
    title: str = "",
) -> Figure:
    r"""Heat maps of :math:`x(\zeta, t_i)` over the plate, the actuator's path drawn on them.

    One panel per sample index in ``indices`` (default :func:`snapshot_indices`), one
    colour scale for all; the path up to :math:`t_i` in black with the actuator's place
    at :math:`t_i` as a white dot, the candidates as crosses and the constraint point as a
    red square.
    """
    z = np.asarray(hist.z, dtype=float)
    n1, n2 = grid_shape(z)
    z1, z2 = z[::n2, 0], z[:n2, 1]
    idx = list(snapshot_indices(hist) if indices is None else indices)
    profile = np.asarray(hist.profile, dtype=float)
    # the initial state's range: the point load's sharp dip under the actuator saturates
    vmax = float(np.max(np.abs(profile[idx[0]]))) or float(np.max(np.abs(profile))) or 1.0
    q = np.asarray(hist.position, dtype=float).reshape(-1, 2)
    fig = slide_figure()
    cols = 2 if len(idx) > 1 else 1
    rows = -(-len(idx) // cols)
    grid = fig.subplots(rows, cols, sharex=True, sharey=True, squeeze=False)
    for ax in grid.flat[len(idx) :]:
        ax.set_visible(False)
    axes = list(grid.flat[: len(idx)])
    image = None
    for ax, i in zip(axes, idx, strict=True):
        field = profile[i].reshape(n1, n2).T
        image = ax.pcolormesh(
            z1, z2, field, cmap="RdBu_r", vmin=-vmax, vmax=vmax, shading="gouraud"
        )
        if len(candidates):
            c = np.asarray(candidates, dtype=float)
            ax.plot(c[:, 0], c[:, 1], "x", color="0.3", ms=8, mew=2, label="candidates")
        path = q[: max(1, min(i, len(q)))]
        ax.plot(path[:, 0], path[:, 1], "-", color="k", lw=2.5, label="arm's path")
        ax.plot(*path[-1], "o", color="w", mec="k", ms=10, label="actuator")
        if constraint_point is not None:
            ax.plot(*constraint_point, "s", color="tab:red", ms=9, label=r"$\zeta_c$")
        ax.set_aspect("equal")
        ax.set_xlim(z1[0], z1[-1])
        ax.set_ylim(z2[0], z2[-1])
        ax.set_title(f"t = {hist.t[i]:.2f}")
    for ax in grid[-1]:
        ax.set_xlabel(ZETA_1)
    for ax in grid[:, 0]:
        ax.set_ylabel(ZETA_2)
    fig.colorbar(image, ax=axes, label=r"$x(\zeta, t)$", location="right", extend="both")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside left center")
    fig.suptitle(title or "State over the plate, with the arm's path")
    return finish(fig)


def plot_plate_input(runs: dict) -> Figure:
    """The input :math:`u(t)` of each run in ``runs`` (label -> History)."""
    fig = slide_figure()
    ax = fig.subplots()
    for label, h in runs.items():
        ax.step(h.t[:-1], h.u, where="post", lw=2, label=label)
    ax.set_xlabel(TIME)
    ax.set_ylabel(INPUT)
    ax.set_title("Input")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right")
    return finish(fig)


def plot_plate_arm(hist, candidates: Sequence[tuple[float, float]] = ()) -> Figure:
    r"""The arm's two coordinates :math:`q_1(t)`, :math:`q_2(t)`, the candidates' as lines."""
    fig = slide_figure()
    axes = fig.subplots(2, 1, sharex=True)
    q = np.asarray(hist.position, dtype=float).reshape(-1, 2)
    c = np.asarray(candidates, dtype=float).reshape(-1, 2)
    for d, ax in enumerate(axes):
        for v in sorted(set(c[:, d].tolist())):
            ax.axhline(v, color="0.8", lw=1)
        ax.step(hist.t[:-1], q[:, d], where="post", lw=2.5, color=f"C{d}")
        ax.set_ylabel(rf"$q_{d + 1}$ (as $\zeta_{d + 1}$)")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel(TIME)
    axes[0].set_title("The arm's two coordinates (grey: the candidates')")
    return finish(fig)


def plot_plate_constraint(runs: dict, x_bounds: tuple[float, float]) -> Figure:
    r"""The point state :math:`x(\zeta_c, t)` of each run against the bounds (29d)-(29e)."""
    fig = slide_figure()
    ax = fig.subplots()
    for label, h in runs.items():
        ax.plot(h.t, h.constraint_value, lw=2, label=label)
    for b in x_bounds:
        ax.axhline(b, **BOUND_STYLE)
    ax.set_xlabel(TIME)
    ax.set_ylabel(PLATE_STATE)
    ax.set_title(r"Point-state constraint at $\zeta_c$ (red: the bounds)")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right")
    return finish(fig)


def plot_moving_pays(
    starts: Sequence[str], switching: Sequence[float], fixed: Sequence[float | None]
) -> Figure:
    """ "Does moving pay?": the closed-loop cost of the policy (30) and of a fixed actuator.

    One pair of bars per start position (labels ``starts``); ``None`` for a fixed
    actuator that is infeasible there (Remark 1), marked on the axis.
    """
    fig = slide_figure()
    ax = fig.subplots()
    x = np.arange(len(starts))
    ax.bar(x - 0.2, switching, 0.4, label="policy (30): moving")
    fixed_values = [np.nan if f is None else f for f in fixed]
    ax.bar(x + 0.2, fixed_values, 0.4, label="fixed at the start")
    fmt = number_format([*switching, *(f for f in fixed if f is not None)])
    top = max([*switching, *(f for f in fixed if f is not None)] or [1.0])
    for xi, f in zip(x, fixed, strict=True):
        if f is None:
            ax.text(xi + 0.2, 0.02 * top, "infeasible", rotation=90, ha="center", va="bottom")
    ax.set_xticks(x, list(starts), rotation=30, ha="right")
    ax.set_xlabel(r"start position $(\zeta_1, \zeta_2)$")
    ax.set_ylabel(r"closed-loop cost $J_{cl}$")
    ax.yaxis.set_major_formatter(lambda v, _: format(v, fmt))
    ax.set_title("Does moving pay? Closed-loop cost per start position")
    ax.legend(loc="upper left")
    ax.grid(axis="y", alpha=0.3)
    return finish(fig)


def plot_plate_spectrum(
    lengths: tuple[float, float],
    indices,
    eigenvalues,
    nodal_lines,
    candidates: Sequence[tuple[float, float]] = (),
    shown: int = 4,
    title: str = "",
) -> Figure:
    r"""The 2-D spectrum :math:`\lambda_{jk}` and the nodal lines of its first modes.

    Left: the eigenvalues of the modes in their order, each labelled :math:`(j, k)`,
    the unstable ones (:math:`\lambda \ge 0`) in red. Right: the plate
    :math:`[0, L_1] \times [0, L_2]` with the nodal lines of the first ``shown`` modes
    that have any (one colour per mode, solid for an unstable one) and the candidates
    as crosses. ``indices`` (n, 2), ``eigenvalues`` (n,) and ``nodal_lines`` (one tuple
    of ``(axis, position)`` per mode) are those of
    :class:`~workbench.modal.rectangle.Rectangle`.
    """
    jk = np.asarray(indices, dtype=int).reshape(-1, 2)
    lam = np.asarray(eigenvalues, dtype=float)
    fig = slide_figure()
    ax_s, ax_p = fig.subplots(1, 2, width_ratios=(1.0, 1.2))
    k = np.arange(len(lam))
    unstable = lam >= 0
    ax_s.bar(k[~unstable], lam[~unstable], color="tab:blue", label="stable")
    ax_s.bar(k[unstable], lam[unstable], color="tab:red", label=r"unstable ($\lambda \geq 0$)")
    ax_s.axhline(0.0, color="k", lw=1)
    ax_s.set_xticks(k, [f"({j},{m})" for j, m in jk], rotation=90)
    ax_s.set_xlabel("mode (j, k)")
    ax_s.set_ylabel(r"eigenvalue $\lambda_{jk}$ (1/time)")
    ax_s.set_title("The spectrum")
    ax_s.grid(axis="y", alpha=0.3)
    ax_s.legend(loc="lower left")
    length_1, length_2 = lengths
    ax_p.add_patch(patches.Rectangle((0, 0), length_1, length_2, fill=False, lw=2, color="k"))
    drawn = 0
    for n, lines in enumerate(nodal_lines):
        if not lines or drawn >= shown:
            continue
        style = {"color": f"C{drawn}", "lw": 3 if unstable[n] else 2}
        style["ls"] = "-" if unstable[n] else "--"
        label = f"({jk[n, 0]}, {jk[n, 1]})" + (" unstable" if unstable[n] else "")
        for axis, position in lines:
            if axis == 1:
                ax_p.plot([position, position], [0, length_2], **style, label=label)
            else:
                ax_p.plot([0, length_1], [position, position], **style, label=label)
            label = None
        drawn += 1
    if len(candidates):
        c = np.asarray(candidates, dtype=float)
        ax_p.plot(c[:, 0], c[:, 1], "x", color="0.2", ms=10, mew=2.5, label="candidates")
    ax_p.set_aspect("equal")
    ax_p.set_xlim(0, length_1)
    ax_p.set_ylim(0, length_2)
    ax_p.set_xlabel(ZETA_1)
    ax_p.set_ylabel(ZETA_2)
    ax_p.set_title("Nodal lines of the first modes")
    ax_p.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0))
    fig.suptitle(title or "The plate's spectrum and nodal lines")
    return finish(fig)


def plot_plate_decision(
    decision, lengths: tuple[float, float], nodal_lines=(), title: str = ""
) -> Figure:
    r"""One decision (30) over the plate: each candidate's score, the choice marked.

    Each feasible candidate is a disc coloured by its score
    :math:`J_{mmpc}(p_i) + w\,J_{dmoc}(p_j \to p_i)` (one colour scale, logarithmic),
    each infeasible one a red cross labelled "infeasible" (Remark 1); the arm's place
    :math:`p_j` is a white square, the choice :math:`p^*` a black ring. ``nodal_lines``
    (:class:`~workbench.modal.rectangle.NodalLine`\ s, e.g. of the unstable modes) are
    drawn grey.
    """
    from matplotlib.colors import LogNorm

    fig = slide_figure()
    ax = fig.subplots()
    length_1, length_2 = lengths
    label = "nodal lines"
    for axis, position in nodal_lines:
        xy = (
            ([position, position], [0, length_2]) if axis == 1 else ([0, length_1], [position] * 2)
        )
        ax.plot(*xy, color="0.6", lw=2, ls="--", label=label)
        label = None
    p = np.array([c.position for c in decision.candidates], dtype=float).reshape(-1, 2)
    score = np.array([c.score for c in decision.candidates], dtype=float)
    ok = np.isfinite(score)
    if ok.any():
        dots = ax.scatter(
            p[ok, 0],
            p[ok, 1],
            c=score[ok],
            s=500,
            cmap="viridis",
            norm=LogNorm(vmin=score[ok].min(), vmax=max(score[ok].max(), score[ok].min() * 1.01)),
            edgecolors="k",
            zorder=3,
        )
        fig.colorbar(dots, ax=ax, label="score (30)")
    if (~ok).any():
        ax.plot(p[~ok, 0], p[~ok, 1], "x", color="tab:red", ms=16, mew=3, label="infeasible")
    ax.plot(*decision.current, "s", color="w", mec="k", ms=12, mew=2, label="$p_j$ (the arm)")
    ax.plot(*decision.choice, "o", mfc="none", mec="k", ms=30, mew=3, label="$p^*$ (chosen)")
    ax.set_aspect("equal")
    ax.set_xlim(0, length_1)
    ax.set_ylim(0, length_2)
    ax.set_xlabel(ZETA_1)
    ax.set_ylabel(ZETA_2)
    ax.legend(loc="upper left", bbox_to_anchor=(1.25, 1.0), labelspacing=1.5)
    ax.set_title(title or f"Decision (30) at t = {decision.time:g}")
    return finish(fig)


def plot_gantry_transfer(sol, title: str = "") -> Figure:
    r"""A DMOC transfer of a gantry (two axes): its coordinates and forces against time.

    Left: :math:`q_1(t_k)` and :math:`q_2(t_k)` at the nodes. Right: each axis's force
    :math:`u_{k+\alpha}` at its quadrature time. ``sol`` is a
    :class:`~workbench.dmoc.TransferSolution` whose ``q`` has shape (N_d + 1, 2).
    """
    fig = slide_figure()
    ax_q, ax_u = fig.subplots(1, 2)
    q = np.asarray(sol.q, dtype=float).reshape(len(sol.t), -1)
    u = np.asarray(sol.u, dtype=float).reshape(len(sol.t_control), -1)
    for d in range(q.shape[1]):
        ax_q.plot(sol.t, q[:, d], "o-", ms=5, lw=2, color=f"C{d}", label=f"$q_{d + 1}$")
        ax_u.plot(sol.t_control, u[:, d], "o-", ms=5, lw=2, color=f"C{d}", label=f"$u_{d + 1}$")
    ax_q.set_xlabel(TIME)
    ax_q.set_ylabel(r"arm position $q_i$ (as $\zeta_i$)")
    ax_q.set_title("Coordinates")
    ax_u.set_xlabel(TIME)
    ax_u.set_ylabel("force (the arm's unit)")
    ax_u.set_title(r"Forces $u_{k+\alpha}$")
    for ax in (ax_q, ax_u):
        ax.grid(alpha=0.3)
        ax.legend(loc="best")
    fig.suptitle(title or f"The gantry's DMOC transfer, J_dmoc = {sol.cost:.4g}")
    return finish(fig)


__all__ = [
    "grid_shape",
    "plot_gantry_transfer",
    "plot_moving_pays",
    "plot_plate_decision",
    "plot_plate_spectrum",
    "plot_plate_arm",
    "plot_plate_constraint",
    "plot_plate_input",
    "plot_plate_snapshots",
    "snapshot_indices",
]
