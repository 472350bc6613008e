"""Figures of output feedback: observability, the estimate, spillover, full state against output.

These functions only consume results (arrays, a :class:`~workbench.loop.run.History`,
the dict of :func:`~workbench.loop.output_feedback.spillover_study`); they hold no model
code. Each returns a :class:`matplotlib.figure.Figure`.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure


def plot_gramians(positions, observability, controllability, sensors=(), title=None) -> Figure:
    """Smallest Gramian eigenvalue of the slow modes against the sensor / actuator position."""
    fig = Figure(figsize=(7, 3.2), layout="constrained")
    ax = fig.add_subplot()
    floor = 1e-16
    ax.semilogy(positions, np.maximum(observability, floor), label="observability, sensor at ζ")
    ax.semilogy(
        positions, np.maximum(controllability, floor), "--", label="controllability, actuator at ζ"
    )
    for s in sensors:
        ax.axvline(s, color="g", lw=0.8, ls=":")
    ax.set(
        xlabel="position ζ (dimensionless)",
        ylabel="λ_min of the Gramian (slow modes)",
        title=title or "Remark 1, both faces: one sensor or one actuator on a node of φ_1",
    )
    ax.legend(fontsize="small")
    return fig


def plot_estimate(hist, modes=(0, 1, 2), title=None) -> Figure:
    """The filter's estimate against the plant's true modal coordinates, and the error norm."""
    fig = Figure(figsize=(7, 4.6), layout="constrained")
    ax, ax2 = fig.subplots(2, 1, sharex=True)
    for k, n in enumerate(modes):
        ax.plot(hist.t, hist.modes[n], color=f"C{k}", label=f"$x_{{{n}}}$ (plant)")
        ax.plot(
            hist.t, hist.estimate[n], color=f"C{k}", ls="--", label=rf"$\hat x_{{{n}}}$ (filter)"
        )
    ax.set(ylabel="modal coordinate", title=title or "Estimate (dashed) against the true modes")
    ax.legend(ncol=3, fontsize="small")
    ax2.semilogy(hist.t, np.maximum(hist.estimation_error, 1e-16), color="k")
    ax2.set(xlabel="time t (dimensionless)", ylabel=r"$\|\hat x - P_n x\|$")
    return fig


def plot_spillover(result: dict, title=None) -> Figure:
    """Estimation error on the finite-element plant against the number of model modes."""
    fig = Figure(figsize=(6, 3.2), layout="constrained")
    ax = fig.add_subplot()
    n = result["mode_counts"]
    ax.loglog(n, result["rms_error"], "o-", label="first 5 modal coordinates (RMS)")
    ax.loglog(n, result["l2_rms_error"], "s--", label="whole profile, L2 (RMS)")
    ax.set(
        xlabel="modes n of the filter's model",
        ylabel="estimation error",
        title=title or "Observation spillover: more modes, less error",
    )
    ax.legend(fontsize="small")
    return fig


def plot_feedback_comparison(runs: dict, x_bounds, constraint_point: float, title=None) -> Figure:
    """x(ζ_c) on the true plant and the input, for several closed loops (name -> History)."""
    fig = Figure(figsize=(7, 4.6), layout="constrained")
    ax, ax2 = fig.subplots(2, 1, sharex=True)
    for k, (name, h) in enumerate(runs.items()):
        ax.plot(h.t, h.constraint_value, color=f"C{k}", label=name)
        ax2.step(h.t[:-1], h.u, where="post", color=f"C{k}", label=name)
    for k, b in enumerate(x_bounds):
        ax.axhline(b, color="r", ls="--", lw=1, label="bounds (29d)–(29e)" if k == 0 else None)
    ax.set(
        ylabel=f"x({constraint_point:g}, t), true plant",
        title=title or "Full state against output feedback",
    )
    ax.legend(fontsize="small")
    ax2.set(xlabel="time t (dimensionless)", ylabel="input u")
    ax2.legend(fontsize="small")
    return fig
