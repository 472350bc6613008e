r"""Figures 3–5 of the paper, the point-state constraint and the comparison of runs.

These functions only consume a :class:`~workbench.loop.run.History` (or the summary
of :func:`workbench.report.comparison`); they hold no model code. Each returns a
slide-sized :class:`matplotlib.figure.Figure` (16:9, text ≥ 14 pt at 1280 px; see
:mod:`workbench.plots.style`).

In the paper's study everything happens in the first half time unit of four: the arm
moves, the input acts and the state decays. So the time-axis figures show that interval,
:func:`active_interval`, large, and (Figs. 4, 5 and the constraint) the whole run in a
narrow panel beside it with the zoomed interval shaded. Fig. 3 has no such panel: after
the interval its state is nearly zero, a white strip; its title says how small.

Every axis says what its quantity is, "dimensionless" as the paper has it
(:mod:`workbench.plots.style`).

The arm is drawn as its DMOC trajectory: the committed nodes :math:`q_k` joined by
straight lines, the interpolant of DMOC's own discretization (the discrete velocity
:math:`v_k = (q_{k+1} - q_k)/h` is constant over a step). The plant holds the actuator
at :math:`q_k` over sample :math:`k`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from workbench.plots.style import (
    ARM,
    COST,
    INPUT,
    SLACK,
    STATE,
    TIME,
    ZETA,
    finish,
    number_format,
    slide_figure,
)

BOUND_STYLE = {"color": "tab:red", "ls": "--", "lw": 1.5}
#: The title of Fig. 3 (:func:`plot_profile`), before what it says of the zoom.
FIG3_TITLE = r"Fig. 3: state $x(\zeta, t)$ of the PDE"
ZOOM_STYLE = {"color": "0.85", "zorder": 0}


def active_interval(*hists, fraction: float = 0.02, margin: float = 1.25) -> float:
    r"""The end of the interval in which the runs do something, in time units.

    The last time at which, in any of ``hists``, :math:`|u|` exceeds ``fraction`` of its
    largest value, :math:`\|x\|_{L^2}` exceeds ``fraction`` of its largest value, the
    slack is positive, or the arm moves; times ``margin``, and never beyond the run.
    """
    if not hists:
        raise ValueError("active_interval needs at least one History")
    end, last_t = 0.0, 0.0
    for h in hists:
        t = np.asarray(h.t, dtype=float)
        last_t = max(last_t, float(t[-1]))
        u, norm = np.abs(np.asarray(h.u)), np.asarray(h.l2_norm)
        busy = np.zeros(t.size, dtype=bool)
        busy[:-1] |= u > fraction * (u.max() if u.size else 0.0)
        busy |= norm > fraction * norm.max()
        busy[:-1] |= np.asarray(h.slack) > 0
        q = np.asarray(h.position)
        busy[1:-1] |= np.diff(q) != 0
        idx = np.flatnonzero(busy)
        if idx.size:
            end = max(end, float(t[min(idx[-1] + 1, t.size - 1)]))
    end = _nice(margin * end) if end > 0 else last_t
    return min(end, last_t)


def _nice(x: float) -> float:
    """``x`` rounded up to 1, 1.5, 2, 2.5, 3, 4, 5, 6, 8 times a power of ten."""
    p = 10.0 ** math.floor(math.log10(x))
    for m in (1, 1.5, 2, 2.5, 3, 4, 5, 6, 8, 10):
        if m * p >= x * (1 - 1e-12):
            return m * p
    return 10 * p


def arm_path(hist) -> tuple[np.ndarray, np.ndarray]:
    """The arm's DMOC trajectory: its nodes at the sample times, joined by lines."""
    q = np.asarray(hist.position, dtype=float)
    return np.asarray(hist.t, dtype=float), np.append(q, q[-1])


def _zoom_axes(fig: Figure, rows: int = 1) -> list[tuple[Axes, Axes]]:
    """Pairs (zoomed axes, whole-run axes), ``rows`` of them, 4:1 in width."""
    grid = fig.add_gridspec(rows, 2, width_ratios=(4, 1))
    pairs = []
    for r in range(rows):
        pairs.append((fig.add_subplot(grid[r, 0]), fig.add_subplot(grid[r, 1])))
    return pairs


def _whole_run(ax: Axes, t_end: float, zoom: float) -> None:
    """Label the whole-run panel and shade the interval the zoomed panel shows."""
    ax.axvspan(0.0, zoom, label="zoomed", **ZOOM_STYLE)
    ax.set_xlim(0.0, t_end)
    ax.set_xticks([0.0, t_end])
    ax.set_title("whole run")
    ax.set_xlabel("t (dimensionless)")


def _bounds(ax: Axes, bounds: Sequence[float], name: str, symbol: str, text: bool = True) -> None:
    """Dashed lines at the finite bounds: one legend entry, each line labelled by value."""
    finite = [(b, w) for b, w in zip(bounds, ("min", "max"), strict=True) if math.isfinite(b)]
    for k, (b, which) in enumerate(finite):
        ax.axhline(b, label=f"bounds {name}" if k == 0 else None, **BOUND_STYLE)
        if text:
            ax.annotate(
                f"${symbol}_{{\\mathrm{{{which}}}}} = {b:g}$",
                (0.01, b),
                xycoords=("axes fraction", "data"),
                xytext=(0, 4 if which == "max" else -4),
                textcoords="offset points",
                va="bottom" if which == "max" else "top",
                color=BOUND_STYLE["color"],
            )


def plot_profile(hist, zoom: float | None = None, title: str | None = None) -> Figure:
    r"""Fig. 3: the plant's profile :math:`x(\zeta, t)` with the arm's path :math:`q(t)`.

    The interval ``[0, zoom]`` (default :func:`active_interval`), Gouraud-shaded between
    the plant's nodes and samples. The colour scale is symmetric about 0. There is no
    whole-run panel: after the interval the state is small (its colour is white), and
    the title (``title`` too, if given) says how small, :math:`\max |x|` after ``zoom``
    as a share of the largest :math:`|x|`.
    """
    zoom = active_interval(hist) if zoom is None else float(zoom)
    fig = slide_figure()
    ax = fig.add_subplot()
    profile = np.asarray(hist.profile, dtype=float)
    t_all = np.asarray(hist.t, dtype=float)
    vmax = float(np.abs(profile).max()) or 1.0
    t, q = arm_path(hist)
    mesh = ax.pcolormesh(
        t_all, hist.z, profile.T, shading="gouraud", cmap="RdBu_r", vmin=-vmax, vmax=vmax
    )
    ax.plot(t, q, color="k", lw=2.5, label="arm $q(t)$ (DMOC)")
    ax.set_xlim(0.0, zoom)
    t_end = float(t_all[-1])
    later = profile[t_all > zoom]
    if zoom < t_end and later.size:
        rest = float(np.abs(later).max()) / vmax
        shown = f"t ≤ {zoom:g} of {t_end:g}, later $|x|$ ≤ {rest:.1%} of its peak"
    else:
        shown = "the whole run"
    ax.set(
        xlabel=TIME,
        ylabel=ZETA,
        title=f"{title or FIG3_TITLE}, {shown}",
    )
    ax.legend(loc="lower right")
    fig.colorbar(mesh, ax=ax, label=STATE)
    return finish(fig)


def plot_input(hist, u_bounds, zoom: float | None = None, title: str | None = None) -> Figure:
    """Fig. 4: the applied input u(t), held over each sample, with its bounds (29c).

    The title says whether the input reaches its bounds.
    """
    zoom = active_interval(hist) if zoom is None else float(zoom)
    fig = slide_figure()
    ((ax, ax_all),) = _zoom_axes(fig)
    umax = float(np.max(np.abs(hist.u))) if np.size(hist.u) else 0.0
    at_bound = any(math.isfinite(b) and abs(umax - abs(b)) <= 1e-6 * abs(b) for b in u_bounds)
    for a in (ax, ax_all):
        a.stairs(hist.u, hist.t, baseline=None, lw=2, label="input $u(t)$")
        _bounds(a, u_bounds, "(29c)", "u", text=a is ax)
    ax.set_xlim(0.0, zoom)
    reach = "reaches its bound" if at_bound else f"inside its bounds: max $|u|$ = {umax:.3g}"
    ax.set(xlabel=TIME, ylabel=INPUT, title=title or f"Fig. 4: input $u(t)$, {reach}")
    ax.legend(loc="best")
    _whole_run(ax_all, float(hist.t[-1]), zoom)
    return finish(fig)


def plot_arm(hist, positions, zoom: float | None = None, title: str | None = None) -> Figure:
    """Fig. 5: the arm's DMOC trajectory q(t) between the prespecified positions.

    Grey lines: the prespecified positions :math:`p_i`. Green dotted lines: the
    decisions (30) that send the arm to another position.
    """
    zoom = active_interval(hist) if zoom is None else float(zoom)
    fig = slide_figure()
    ((ax, ax_all),) = _zoom_axes(fig)
    t, q = arm_path(hist)
    moves = [d for d in hist.decisions if d.moves]
    for a in (ax, ax_all):
        for k, p in enumerate(positions):
            a.axhline(
                p, color="0.6", lw=1, label="prespecified positions $p_i$" if k == 0 else None
            )
        a.plot(t, q, lw=2.5, color="C0", label="arm $q(t)$: DMOC nodes $q_k$ joined")
        for k, d in enumerate(moves):
            a.axvline(d.time, color="tab:green", ls=":", lw=2)
            a.plot(
                d.time,
                d.current,
                "v",
                color="tab:green",
                ms=14,
                clip_on=False,
                zorder=5,
                label="decision (30) to move" if k == 0 else None,
            )
    ax.set_xlim(0.0, zoom)
    path = (
        " → ".join([f"{moves[0].current:g}"] + [f"{d.choice:g}" for d in moves]) if moves else ""
    )
    ax.set(
        xlabel=TIME,
        ylabel=ARM,
        ylim=(0.0, 1.0),
        title=title or ("Fig. 5: arm position " + (path if path else "(the arm stays)")),
    )
    ax.legend(loc="best")
    _whole_run(ax_all, float(hist.t[-1]), zoom)
    ax_all.set_ylim(0.0, 1.0)
    ax_all.set_yticklabels([])
    return finish(fig)


def plot_constraint(
    hist,
    x_bounds,
    constraint_point: float,
    binding=None,
    binding_label: str = "a run where it binds",
    label: str = "switching policy",
    zoom: float | None = None,
    title: str | None = None,
) -> Figure:
    r"""The plant's :math:`x(\zeta_c, t)` with the bounds (29d)–(29e), and the MPC slack.

    One row per run: ``hist`` (labelled ``label``) and, if given, ``binding``, a run in
    which the constraint binds (its slack is active), e.g. the actuator fixed at 0.1 in
    the paper's study. Each row shows ``[0, zoom]`` with the slack of each plan's first
    constrained step on the right axis, and the whole run beside it. A run whose slack
    is zero all along has no slack axis; its title says that the slack is zero.
    """
    runs = [(label, hist)] + ([(binding_label, binding)] if binding is not None else [])
    if zoom is None:
        zoom = active_interval(hist)
        for _, h in runs:  # and wherever a slack is active
            idx = np.flatnonzero(np.asarray(h.slack) > 0)
            if idx.size:
                zoom = max(zoom, min(_nice(1.25 * float(h.t[idx[-1] + 1])), float(h.t[-1])))
    zoom = float(zoom)
    fig = slide_figure()
    pairs = _zoom_axes(fig, rows=len(runs))
    low, high = x_bounds
    span = high - low if math.isfinite(high - low) else 1.0
    for (name, h), (ax, ax_all) in zip(runs, pairs, strict=True):
        xc = np.asarray(h.constraint_value)
        i = int(np.argmin(xc))
        y_low = min(low, float(xc.min())) - 0.15 * span
        y_high = max(high, float(xc.max())) + 0.6 * span  # room for the legend
        for a in (ax, ax_all):
            a.plot(h.t, xc, lw=2, color="C0", label=rf"$x(\zeta_c, t)$, min {xc[i]:.3g}")
            _bounds(a, x_bounds, "(29d)–(29e)", "x", text=a is ax)
            a.set_ylim(y_low, y_high)
        ax.plot(h.t[i], xc[i], "o", color="C0", ms=8, label=f"lowest, at t = {h.t[i]:.3g}")
        smax = float(np.max(h.slack)) if np.size(h.slack) else 0.0
        s_lines, s_labels = [], []
        if smax > 0:
            ax_s = ax.twinx()
            ax_s.stairs(h.slack, h.t, baseline=0.0, color="C1", lw=2, label=r"slack $\epsilon$")
            ax_s.set_ylim(0.0, 1.3 * smax)
            ax_s.set_ylabel(SLACK, color="C1")
            s_lines, s_labels = ax_s.get_legend_handles_labels()
            active = f"slack active, max {smax:.3g}"
        else:  # no axis for a quantity that is zero all along: the title says so
            active = r"slack $\epsilon$ = 0 throughout (not drawn)"
        ax.set_xlim(0.0, zoom)
        ax.set(ylabel=r"$x(\zeta_c, t)$ (dimensionless)", title=f"{name}: {active}")
        lines, labels = ax.get_legend_handles_labels()
        ax.legend(lines + s_lines, labels + s_labels, loc="upper right", ncols=2)
        _whole_run(ax_all, float(h.t[-1]), zoom)
        ax_all.set_yticklabels([])
    pairs[-1][0].set_xlabel(TIME)
    fig.suptitle(
        title
        or rf"Point-state constraint at $\zeta_c = {constraint_point:g}$, "
        f"${low:g} \\leq x(\\zeta_c, t) \\leq {high:g}$"
    )
    return finish(fig)


def plot_comparison(summary: dict, log: bool = True, title: str | None = None) -> Figure:
    r"""Does moving pay? Closed-loop costs, with their values, on a log or linear axis.

    With the fair comparison of :func:`workbench.report.comparison` (``summary["fair"]``)
    there is a pair of bars for every start position :math:`p`: the switching policy
    starting at :math:`p`, and the actuator fixed at :math:`p`. Without it, one bar per
    run of ``summary["runs"]``: the switching run from the scenario's start position
    (green) beside the actuator fixed at each position (blue). Every value is written in
    one format (:func:`~workbench.plots.style.number_format`).
    """
    fig = slide_figure()
    ax = fig.add_subplot()
    fair = summary.get("fair")
    if fair:
        k = np.arange(len(fair))
        sw = [row["switching_cost"] for row in fair]
        fx = [row["fixed_cost"] for row in fair]
        b1 = ax.bar(k - 0.2, sw, width=0.4, color="C2", label="switching policy, starts at p")
        b2 = ax.bar(k + 0.2, fx, width=0.4, color="C0", label="actuator fixed at p")
        ax.set_xticks(k, [f"{row['start']:g}" for row in fair])
        ax.set_xlabel("start position p (dimensionless, as ζ)")
        bars = (b1, b2)
        heights = sw + fx
        default_title = "Does moving pay? Each start position: switching against staying there"
    else:
        names = list(summary["runs"])
        costs = [summary["runs"][n]["cost"] for n in names]
        start = summary.get("scenario", {}).get("start_position")
        origin = f" from {start:g}" if start is not None else ""
        switching = [n == "switching" for n in names]
        bars = tuple(
            ax.bar(
                [n for n, s in zip(names, switching, strict=True) if s is kind],
                [c for c, s in zip(costs, switching, strict=True) if s is kind],
                color="C2" if kind else "C0",
                label=f"switching policy{origin}" if kind else "actuator fixed at p",
            )
            for kind in (True, False)
            if kind in switching
        )
        ax.set_xticks(range(len(names)), names)
        heights = costs
        default_title = (
            f"Closed-loop cost: the switching policy{origin} against the actuator fixed at "
            "each position"
        )
    fmt = number_format(heights)
    for b in bars:
        ax.bar_label(b, labels=[format(v, fmt) for v in b.datavalues], padding=3, fontsize=14)
    top = max(heights) if heights else 1.0
    if log:
        ax.set_yscale("log")
        bottom = min(h for h in heights if h > 0) if any(h > 0 for h in heights) else 1.0
        ax.set_ylim(bottom / 3, top * 4)
    else:
        ax.set_ylim(0.0, 1.25 * top)
    ax.set(ylabel=COST + (", log scale" if log else ""), title=title or default_title)
    ax.legend(loc="upper center", ncols=2)
    return finish(fig)
