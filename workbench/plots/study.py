"""Figures 3–5 of the paper and the constraint history, drawn from a closed-loop History.

These functions only consume a :class:`~workbench.closed_loop.History`; they hold no
model code. Each returns a :class:`matplotlib.figure.Figure`.
"""

from __future__ import annotations

from matplotlib.figure import Figure


def plot_profile(hist, title: str = "Fig. 3: state of the parabolic PDE") -> Figure:
    """Fig. 3: the plant's profile x(ζ, t) over time and space, with the actuator path."""
    fig = Figure(figsize=(7, 4), layout="constrained")
    ax = fig.add_subplot()
    mesh = ax.pcolormesh(hist.t, hist.z, hist.profile.T, shading="auto", cmap="RdBu_r")
    vmax = float(abs(hist.profile).max()) or 1.0
    mesh.set_clim(-vmax, vmax)
    ax.step(hist.t[:-1], hist.position, where="post", color="k", lw=1.5, label="actuator q(t)")
    fig.colorbar(mesh, ax=ax, label="x(ζ, t)")
    ax.set(xlabel="t", ylabel="ζ", title=title)
    ax.legend(loc="upper right")
    return fig


def plot_input(hist, u_bounds, title: str = "Fig. 4: constrained input") -> Figure:
    """Fig. 4: the applied input u(t) with its bounds (29c)."""
    fig = Figure(figsize=(7, 3), layout="constrained")
    ax = fig.add_subplot()
    ax.step(hist.t[:-1], hist.u, where="post", label="u(t)")
    for b in u_bounds:
        ax.axhline(b, color="r", ls="--", lw=1)
    ax.set(xlabel="t", ylabel="u", title=title)
    ax.legend()
    return fig


def plot_arm(hist, positions, title: str = "Fig. 5: arm position") -> Figure:
    """Fig. 5: the arm's position q(t), with the prespecified positions."""
    fig = Figure(figsize=(7, 3), layout="constrained")
    ax = fig.add_subplot()
    for p in positions:
        ax.axhline(p, color="0.85", lw=1)
    ax.step(hist.t[:-1], hist.position, where="post", label="q(t)")
    for d in hist.decisions:
        if d.moves:
            ax.axvline(d.time, color="g", ls=":", lw=1)
    ax.set(xlabel="t", ylabel="q", ylim=(0, 1.0), title=title)
    ax.legend()
    return fig


def plot_constraint(hist, x_bounds, constraint_point: float, title: str | None = None) -> Figure:
    """The plant's state at ζ_c with the bounds of (29d)–(29e), and the MPC slack."""
    fig = Figure(figsize=(7, 4), layout="constrained")
    ax, ax2 = fig.subplots(2, 1, sharex=True)
    ax.plot(hist.t, hist.constraint_value, label=f"x({constraint_point:g}, t)")
    for b in x_bounds:
        ax.axhline(b, color="r", ls="--", lw=1)
    ax.set(ylabel="x(ζ_c)", title=title or f"Point-state constraint at ζ_c = {constraint_point:g}")
    ax.legend()
    ax2.step(hist.t[:-1], hist.slack, where="post", color="C1")
    ax2.set(xlabel="t", ylabel="slack ε")
    return fig


def plot_comparison(summary: dict) -> Figure:
    """Closed-loop cost of the switching policy and of every fixed position."""
    names = list(summary["runs"])
    costs = [summary["runs"][n]["cost"] for n in names]
    fig = Figure(figsize=(7, 3), layout="constrained")
    ax = fig.add_subplot()
    ax.bar(names, costs, color=["C2"] + ["C0"] * (len(names) - 1))
    ax.set(ylabel="closed-loop cost", title="Switching versus fixed actuator")
    ax.tick_params(axis="x", rotation=30)
    return fig
