"""Figures for the modal reduction (paper §II-B, §II-C) and the high-fidelity plant.

:func:`plot_spectrum` draws the eigenvalues of a :class:`~workbench.modal.galerkin.ModalModel`
with the unstable (slow) modes marked; :func:`plot_convergence` draws a
:class:`~workbench.plant.ConvergenceStudy`: the modal solution converging to the
finite-element plant. They only read results, use the object-oriented matplotlib API,
and return a :class:`matplotlib.figure.Figure` without touching pyplot's state.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.ticker import NullFormatter


def plot_spectrum(model, ax: Axes | None = None, title: str | None = None) -> Figure:
    r"""Eigenvalues :math:`\lambda_n = \eta - \kappa(n\pi/l)^2` against the mode index.

    The slow modes (:math:`\lambda_n \ge 0`, the :math:`x_s` of (23)) are drawn in red
    and labelled with their values; the stable fast modes in grey. The vertical axis is
    symmetric-logarithmic, linear within :math:`|\lambda| \le 1`, so that both the few
    unstable eigenvalues and the fast decay of the stable ones are visible.

    Parameters
    ----------
    model : ModalModel
        Reads ``eigenvalues``, ``n_unstable`` and ``pde``.
    ax : Axes, optional
        Axes to draw into; a new figure by default.
    title : str, optional
        Axes title; by default it names :math:`\kappa`, :math:`\eta` and the boundary.
    """
    if ax is None:
        fig = Figure(figsize=(6.5, 3.8), layout="constrained")
        ax = fig.add_subplot()
    else:
        fig = ax.figure
    lam = np.asarray(model.eigenvalues)
    n = model.pde.wavenumbers(lam.size)
    slow = np.arange(lam.size) < model.n_unstable
    ax.axhline(0.0, color="k", lw=0.8)
    ax.vlines(n, 0.0, lam, color="0.75", lw=1)
    ax.plot(n[~slow], lam[~slow], "o", color="0.45", label="stable (fast) modes $x_f$")
    ax.plot(n[slow], lam[slow], "o", color="tab:red", ms=8, label="unstable (slow) modes $x_s$")
    for ni, li in zip(n[slow], lam[slow], strict=True):
        ax.annotate(
            f"$\\lambda_{{{ni}}} = {li:.5g}$",
            (ni, li),
            textcoords="offset points",
            xytext=(8, 6),
            color="tab:red",
        )
    ax.set_yscale("symlog", linthresh=1.0)
    ax.set_ylim(top=max(3.0 * lam.max(), 3.0))  # room for the labels
    pde = model.pde
    ax.set(
        xlabel="mode index n",
        ylabel=r"$\lambda_n$ (1/time, dimensionless)",
        title=title
        or (
            f"Spectrum: κ = {pde.kappa:g}, η = {pde.eta:g}, {pde.boundary}, "
            f"{model.n_unstable} unstable of {lam.size}"
        ),
    )
    ax.legend(loc="lower left")
    return fig


def plot_convergence(
    study,
    times: Sequence[float] | None = None,
    fig: Figure | None = None,
) -> Figure:
    r"""The modal solution converging to the finite-element plant, in four panels.

    (a) Profiles :math:`x(\zeta, t)` of the finest finite-element plant (solid) and of
    the ``n_compare``-mode model (dashed) at a few times. (b) Their difference, the
    spillover the model cannot represent: a peak under the actuator (dotted lines).
    (c) The :math:`L^2` truncation error and the error at the constraint point
    :math:`\zeta_c` against the number of modes N, with the :math:`N^{-3/2}` slope of a
    point actuator. (d) The finite-element errors against the element size h: the first
    ``n_compare`` modal coordinates (:math:`h^2`) and the :math:`L^2` profile
    (:math:`h^{3/2}`, limited by the kink under the actuator).

    Parameters
    ----------
    study : ConvergenceStudy
        From :func:`workbench.plant.open_loop_study`.
    times : sequence of float, optional
        Times of the profiles in (a) and (b); by default four evenly spread ones.
    fig : Figure, optional
        Figure to draw into; a new one by default.
    """
    if fig is None:
        fig = Figure(figsize=(11, 7.5), layout="constrained")
    (ax_p, ax_d), (ax_n, ax_h) = fig.subplots(2, 2)
    t = np.asarray(study.t)
    if times is None:
        idx = np.linspace(0, t.size - 1, 4).round().astype(int)
    else:
        idx = np.array([int(np.argmin(np.abs(t - ti))) for ti in times])

    for k, i in enumerate(idx):
        color = f"C{k}"
        ax_p.plot(study.z, study.reference_profile[:, i], color=color, label=f"t = {t[i]:.2f}")
        ax_p.plot(study.z, study.model_profile[:, i], "--", color=color)
        diff = study.model_profile[:, i] - study.reference_profile[:, i]
        ax_d.plot(study.z, diff, color=color, label=f"t = {t[i]:.2f}")
        if i > 0:
            ax_d.axvline(study.positions[i - 1], color=color, lw=0.8, ls=":")
    ax_p.plot([], [], "k-", label="FE plant")
    ax_p.plot([], [], "k--", label=f"{study.n_compare}-mode model")
    for ax in (ax_p, ax_d):
        ax.axvline(study.constraint_point, color="k", lw=0.8, alpha=0.4)
    ax_p.set(xlabel="position ζ (dimensionless)", ylabel="x(ζ, t)", title="(a) open-loop profiles")
    ax_p.legend(fontsize="small")
    ax_d.set(
        xlabel="position ζ (dimensionless)",
        ylabel="model − plant",
        title=f"(b) {study.n_compare}-mode error (dotted: actuator; grey: " + r"$\zeta_c$)",
    )
    ax_d.legend(fontsize="small")

    N = np.asarray(study.mode_counts, dtype=float)
    ax_n.loglog(N, study.mode_l2_error, "o-", label="L2 vs FE plant")
    ax_n.loglog(
        N, study.mode_tail, "s--", mfc="none", label=f"L2 vs {study.reference_modes}-mode series"
    )
    ax_n.loglog(N, study.mode_point_error, "^-", label=r"$|x(\zeta_c)|$ vs FE plant")
    ax_n.loglog(N, study.mode_tail[0] * (N / N[0]) ** -1.5, "k:", label="$N^{-3/2}$")
    ax_n.axvline(study.n_compare, color="0.6", lw=0.8)
    # ticks at the mode counts computed, no crowded minor labels between them
    ax_n.set_xticks(N, [f"{n:g}" for n in N])
    ax_n.xaxis.set_minor_formatter(NullFormatter())
    ax_n.set(xlabel="modes N", ylabel="max over t of error", title="(c) modal truncation")
    ax_n.legend(fontsize="small")

    h = np.asarray(study.spacing)
    ax_h.loglog(h, study.node_modal_error, "o-", label=f"first {study.n_compare} modal coords")
    ax_h.loglog(h, study.node_l2_error, "s-", label="L2 profile")
    ax_h.loglog(h, study.node_modal_error[-1] * (h / h[-1]) ** 2, "k:", label="$h^2$")
    ax_h.loglog(h, study.node_l2_error[-1] * (h / h[-1]) ** 1.5, "k--", label="$h^{3/2}$")
    ax_h.set_xticks(h, [f"{v:.3g}" for v in h])
    ax_h.xaxis.set_minor_formatter(NullFormatter())
    ax_h.set(
        xlabel="element size h (dimensionless)", ylabel="max over t of error", title="(d) FE grid"
    )
    ax_h.legend(fontsize="small")
    return fig
