r"""The notebooks' panels of the models: DMOC (01), the Galerkin model (02), the MMPC (03).

Built on :class:`workbench.panels.Panel`; see :mod:`workbench.panels` for how a panel
works and :func:`workbench.panels.mpc_panel` & co. for where notebooks import them from.
"""

from __future__ import annotations

import math
from functools import lru_cache

import ipywidgets as W
import matplotlib as mpl
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from workbench.core import paper
from workbench.core.errors import InfeasibleError
from workbench.dmoc.arm import Arm
from workbench.dmoc.build import build_dmoc
from workbench.modal.galerkin import modal_model
from workbench.modal.pde import ReactionDiffusion
from workbench.mpc.build import DEFAULT_SLACK_QUADRATIC_WEIGHT, build_mmpc
from workbench.panels.panel import (
    DPI,
    Panel,
    float_slider,
    int_slider,
    log_slider,
    range_slider,
    rgba_png,
)
from workbench.plant.convergence import open_loop_study
from workbench.plots import dmoc as dmoc_plots
from workbench.plots import galerkin as galerkin_plots
from workbench.reference.arm import min_energy_transfer
from workbench.scenario.definition import Scenario, paper_scenario


# -- 01: DMOC -----------------------------------------------------------------------------
@lru_cache(maxsize=16)
def _dmoc_problem(mass: float, damping: float, stiffness: float, steps: int, dt: float, alpha):
    """One compiled DMOC problem per structure; start and end are its DPP parameters."""
    arm = Arm(mass=mass, damping=damping, stiffness=stiffness)
    return build_dmoc(arm, start=0.0, end=1.0, steps=steps, dt=dt, alpha=alpha)


def dmoc_panel(
    arm: Arm | None = None,
    start: float = 0.1,
    end: float = 0.3,
    steps: int = 25,
    dt: float = paper.SAMPLE_TIME,
    alpha: float = 0.5,
) -> Panel:
    r"""The DMOC transfer (10) of the arm with the continuous optimum overlaid (Fig. 2).

    Controls: α, the arm's M, C, K, the start and end positions and :math:`N_d` (the
    time step h stays fixed, so :math:`T = N_d h`). A change of start or end re-uses the
    compiled problem (DPP parameters); the other controls rebuild it.

    Readout: :math:`J_{dmoc}`, the continuous minimum energy :math:`J^\star =
    \tfrac12 d^\top W_T^{-1} d` from the Gramian (:mod:`workbench.reference.arm`), their
    relative difference, :math:`\max|u|` and the solve time.
    """
    arm = arm if arm is not None else Arm.scaled(10.0)
    controls = {
        "alpha": float_slider("α", alpha, 0.0, 1.0, 0.05),
        "mass": log_slider("mass M", arm.mass, 0, 5),
        "damping": float_slider("damping C", arm.damping, 0.0, 200.0, 0.01),
        "stiffness": float_slider("stiffness K", arm.stiffness, 0.0, 2000.0, 1.0),
        "start": float_slider("start q(0)", start, 0.0, 1.0, 0.01),
        "end": float_slider("end q(T)", end, 0.0, 1.0, 0.01),
        "steps": int_slider("steps N_d", steps, 2, 200),
    }

    def compute(alpha, mass, damping, stiffness, start, end, steps):
        tr = _dmoc_problem(float(mass), float(damping), float(stiffness), int(steps), dt, alpha)
        sol = tr.solve(start=start, end=end)
        exact = min_energy_transfer(tr.arm, start, 0.0, end, 0.0, tr.duration)
        t = np.linspace(0.0, tr.duration, 201)
        x = exact.state(t)
        reference = {"t": t, "q": x[:, 0], "v": x[:, 1], "u": exact.control(t)}
        fig = dmoc_plots.plot_transfer(
            sol,
            reference=reference,
            title=f"DMOC {start:g} → {end:g}: $N_d$ = {steps}, h = {dt:g}, α = {alpha:g}",
        )
        rel = (sol.cost - exact.cost) / exact.cost if exact.cost > 0 else math.nan
        numbers = {
            "J_dmoc": sol.cost,
            "J_continuous": exact.cost,
            "relative difference": rel,
            "max |u|": float(np.max(np.abs(sol.u))),
            "T = N_d h": tr.duration,
            "solve time [ms]": 1e3 * sol.solve_time,
        }
        return numbers, [fig], sol

    return Panel("DMOC transfer (10), Fig. 2", controls, compute)


# -- 02: Galerkin ---------------------------------------------------------------------------
def galerkin_panel(
    kappa: float = paper.KAPPA,
    eta: float = paper.ETA,
    n_modes: int = 15,
    dt: float = paper.SAMPLE_TIME,
    steps: int = 150,
    node_counts: tuple[int, ...] = (51, 101, 201),
    reference_modes: int = 400,
) -> Panel:
    r"""The spectrum of the modal model and its open-loop agreement with the FE plant.

    Controls: κ, η and the number of modes n. The open-loop experiment is
    :func:`workbench.plant.open_loop_study` (a bounded input, the actuator sweeping the
    bar) with coarse finite-element grids and a ``reference_modes`` series, so that a
    redraw is quick.

    Readout: the number of unstable modes, the largest eigenvalue :math:`\lambda_0 =
    \eta`, the truncation error :math:`\max_t\|x_n - x_{ref}\|_{L^2}` of the n-mode
    model against the series, its error against the finest FE plant, and the error at
    :math:`\zeta_c`.
    """
    controls = {
        "kappa": float_slider("κ", kappa, 0.01, 0.5, 0.005, ".4"),
        "eta": float_slider("η", eta, -1.0, 5.0, 1e-4, ".5"),
        "n_modes": int_slider("n_modes", n_modes, 1, 60),
    }

    def compute(kappa, eta, n_modes):
        pde = ReactionDiffusion(kappa=kappa, eta=eta)
        model = modal_model(pde, n_modes, dt)
        counts = tuple(sorted({max(1, n_modes // 3), n_modes, min(reference_modes, 4 * n_modes)}))
        study = open_loop_study(
            pde,
            dt=dt,
            steps=steps,
            mode_counts=counts,
            node_counts=node_counts,
            n_compare=n_modes,
            reference_modes=reference_modes,
        )
        k = counts.index(n_modes)
        fig = Figure(figsize=(11, 10.5), layout="constrained")
        top, bottom = fig.subfigures(2, 1, height_ratios=[1, 2.2])
        galerkin_plots.plot_spectrum(model, ax=top.add_subplot())
        galerkin_plots.plot_convergence(study, fig=bottom)
        numbers = {
            "unstable modes": model.n_unstable,
            "largest λ": float(model.eigenvalues[0]),
            "first stable λ": (
                float(model.eigenvalues[model.n_unstable])
                if model.n_unstable < model.n_modes
                else math.nan
            ),
            "L2 error vs series": float(study.mode_tail[k]),
            "L2 error vs FE": float(study.mode_l2_error[k]),
            "|x(ζc)| error vs FE": float(study.mode_point_error[k]),
            "max ||x||": study.scale,
        }
        return numbers, [fig], study

    return Panel("Modal reduction (23) against the FE plant", controls, compute)


# -- 03: modal MPC --------------------------------------------------------------------------
class PlanFigure:
    r"""A figure of an MMPC plan that redraws in place (a plotting helper).

    Top: the planned input :math:`u(\iota+i|\iota)` held over each step, with its
    bounds (29c) dashed. Middle: the predicted point value :math:`x(\zeta_c)` at the
    steps :math:`i = 0 \dots N`, its bounds (29d)–(29e) dashed, and the slacks
    :math:`\epsilon_i`, :math:`i = 1 \dots N` (orange). Bottom: predicted profiles
    :math:`x(\zeta, t_i)` at five times of the horizon, each labelled with its time in
    the legend, the actuator dotted. Everything is dimensionless, as in the paper.

    The axes and lines are made once; :meth:`update` only changes their data. The
    figure is made at the panels' :data:`~workbench.panels.DPI` on its own Agg canvas,
    and :meth:`png` (what :func:`~workbench.panels.figure_png` calls for it) redraws by
    blitting: the lines and the top title are *animated* artists, drawn onto a cached
    image of everything else (axes, ticks, labels, legends: the text, which is most of a
    redraw's cost). The cache is redrawn in full when anything else changed: the axes'
    limits, the legend's labels, any change of another artist (matplotlib's ``stale``
    flag). The time axes span the horizon and the value axes end on ticks (matplotlib's
    ``round_numbers``), so that the limits, and with them the ticks, stay put while a
    weight or a bound slider moves the plan a little. ``fig.savefig`` still draws
    everything. It only reads an :class:`~workbench.mpc.MMPCSolution` and reconstructs
    profiles with :meth:`~workbench.modal.galerkin.ModalModel.profile`.
    """

    def __init__(self, figsize=(8, 5.6), dpi: float = DPI) -> None:
        self.fig = fig = Figure(figsize=figsize, dpi=dpi)
        FigureCanvasAgg(fig)  # the figure's own canvas: its renderer and text caches stay
        fig.subplots_adjust(left=0.09, right=0.76, top=0.93, bottom=0.09, hspace=0.75)
        self.ax_u, self.ax_x, self.ax_p = fig.subplots(3, 1)
        self._u = self.ax_u.stairs([0.0], [0.0, 1.0], baseline=None, label="planned u")
        self._u_bounds = [
            self.ax_u.axhline(0, color="r", ls="--", lw=1, label=label)
            for label in ("bounds (29c)", None)
        ]
        (self._value,) = self.ax_x.plot([], [], ".-", ms=3, label=r"$x(\zeta_c)$")
        self._x_bounds = [
            self.ax_x.axhline(0, color="r", ls="--", lw=1, label=label)
            for label in ("bounds (29d)–(29e)", None)
        ]
        (self._slack,) = self.ax_x.plot([], [], ".-", ms=3, color="C1", label="slack ε")
        self._profiles = self.ax_p.plot(np.zeros((2, 5)), np.zeros((2, 5)))
        self._actuator = self.ax_p.axvline(0, color="k", lw=0.8, ls=":", label="actuator q")
        self.ax_u.set(ylabel="input u")
        self.ax_x.set(
            ylabel=r"$x(\zeta_c)$, $\epsilon$",
            title=r"point-state constraint (29d)–(29e) at $\zeta_c$",
        )
        for ax in (self.ax_u, self.ax_x):
            ax.legend(loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize="small")
        self.ax_p.set(xlabel=r"position $\zeta$ on the bar", ylabel=r"$x(\zeta, t_i)$")
        self.ax_p.set_title("predicted profiles at five times of the horizon")
        self.ax_u.set_xlabel("prediction time t")
        self.ax_x.set_xlabel("prediction time t")
        fig.text(0.01, 0.005, "all quantities dimensionless", fontsize="small", color="0.4")
        #: what :meth:`png` draws onto the cached background, by axes, in this order
        self._dynamic = [
            (self.ax_u, [self._u, *self._u_bounds, self.ax_u.title]),
            (self.ax_x, [self._value, *self._x_bounds, self._slack]),
            (self.ax_p, [*self._profiles, self._actuator]),
        ]
        for _, artists in self._dynamic:
            for artist in artists:
                artist.set_animated(True)
        self._labels = None
        self._background = None
        self._limits = None
        fig.panel_png = self.png  # what figure_png calls for this figure
        #: how many :meth:`png` calls drew the whole figure, and how many blitted
        self.full_draws = self.blits = 0

    def update(self, sol, model, title: str | None = None) -> Figure:
        """Draw the plan ``sol`` of the MPC on ``model``; returns the figure."""
        t = sol.t
        self._u.set_data(sol.u, t)
        for line, b in zip(self._u_bounds, sol.u_bounds or (math.nan,) * 2, strict=True):
            line.set_ydata([b, b])
            line.set_visible(math.isfinite(b))
        # set_text, not set_title: that also moves the side titles, which are not animated
        self.ax_u.title.set_text(title or "MMPC plan over the horizon")
        cv = sol.constraint_value
        self._value.set_data(t, cv if cv is not None else np.full(t.size, np.nan))
        for line, b in zip(self._x_bounds, sol.x_bounds or (math.nan,) * 2, strict=True):
            line.set_ydata([b, b])
            line.set_visible(math.isfinite(b))
        self._slack.set_data(t[1:], sol.slack)
        z = np.linspace(0.0, model.pde.length, 101)
        idx = np.linspace(0, sol.positions.size, 5).round().astype(int)
        profiles = model.profile(sol.x[:, idx], z)
        labels = [f"t = {t[idx[k]]:.2g}" for k in range(len(self._profiles))]
        for line, label, k in zip(self._profiles, labels, range(len(labels)), strict=True):
            line.set_data(z, profiles[:, k])
            line.set_label(label)
        self._actuator.set_xdata([sol.positions[0]] * 2)
        if labels != self._labels:  # a new legend only when its labels change
            self.ax_p.legend(loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize="small")
            self._labels = labels
        x_limits = [(float(t[0]), float(t[-1]))] * 2 + [(0.0, float(model.pde.length))]
        for ax, (lo, hi) in zip((self.ax_u, self.ax_x, self.ax_p), x_limits, strict=True):
            if ax.get_xlim() != (lo, hi):
                ax.set_xlim(lo, hi)
            ax.relim()
            lo, hi = _round_limits(ax)
            if ax.get_ylim() != (lo, hi):
                ax.set_ylim(lo, hi)
        return self.fig

    def png(self) -> bytes:
        """The figure as PNG bytes at its own dpi, by blitting when the background holds."""
        canvas = self.fig.canvas
        limits = [(ax.get_xlim(), ax.get_ylim()) for ax, _ in self._dynamic]
        if self._background is None or self.fig.stale or limits != self._limits:
            canvas.draw()  # everything but the animated artists
            self._background = canvas.copy_from_bbox(self.fig.bbox)
            self._limits = limits
            self.full_draws += 1
        else:
            canvas.restore_region(self._background)
            self.blits += 1
        for ax, artists in self._dynamic:
            for artist in artists:
                ax.draw_artist(artist)
        return rgba_png(canvas.buffer_rgba())

    def invalidate(self) -> None:
        """Make the next :meth:`png` draw the whole figure."""
        self._background = None


def _round_limits(ax) -> tuple[float, float]:
    """The y limits that autoscaling with matplotlib's ``round_numbers`` gives ``ax``.

    Computed without setting them (which would mark the figure stale): the data limits
    widened by the axes' margin, then out to the nearest major ticks.
    """
    lo, hi = ax.dataLim.intervaly
    if not (np.isfinite(lo) and np.isfinite(hi)):
        lo, hi = 0.0, 1.0
    margin = ax.margins()[1] * (hi - lo)
    locator = ax.yaxis.get_major_locator()
    lo, hi = locator.nonsingular(lo - margin, hi + margin)
    with mpl.rc_context({"axes.autolimit_mode": "round_numbers"}):
        lo, hi = locator.view_limits(lo, hi)
    return float(lo), float(hi)


class _MPCCache:
    """Builds the model and the MPC only when their structure changes; else DPP updates."""

    def __init__(self, dt: float, build_options: dict) -> None:
        self.dt = dt
        self.build_options = build_options
        self.key = None
        self.mpc = None
        self.builds = 0

    def get(self, kappa, eta, n_modes, horizon, constraint_point, cost_modes, **values):
        key = (kappa, eta, n_modes, horizon, constraint_point, cost_modes)
        if key != self.key:
            model = modal_model(ReactionDiffusion(kappa=kappa, eta=eta), n_modes, self.dt)
            self.mpc = build_mmpc(
                model,
                horizon=horizon,
                constraint_point=constraint_point,
                cost_modes=cost_modes,
                **values,
                **self.build_options,
            )
            self.key = key
            self.builds += 1
        else:
            self.mpc.update(**values)
        return self.mpc


def _default_sigma() -> float:
    return float(DEFAULT_SLACK_QUADRATIC_WEIGHT)


def mpc_panel(scenario: Scenario | None = None, position: float | None = None, **options):
    r"""One MMPC solve (26), (28), (29a)–(29f) from the scenario's initial profile.

    Controls: κ, η, n_modes, the horizon N, Q, R, the input bounds, the state bounds at
    :math:`\zeta_c`, :math:`\zeta_c` itself, the slack weights (ρ of the linear, exact
    part and σ of the paper's quadratic part of the penalty), the actuator position
    (held over the horizon) and the cost on all modes or the slow ones only. Weights and
    bounds are DPP parameters of the built problem (:meth:`MMPCProblem.update`, no
    recompilation); κ, η, n_modes, N, :math:`\zeta_c` and the cost modes rebuild it.

    Readout: the optimal cost (25)+(26), :math:`\max|u|`, the largest slack, the status,
    the number of unstable modes and the solve time. ``options`` go to
    :func:`~workbench.mpc.build_mmpc` (e.g. ``formulation="condensed"``).
    """
    sc = scenario if scenario is not None else paper_scenario()
    position = sc.start_position if position is None else position
    cache = _MPCCache(sc.dt, {"du_weight": sc.du_weight, **options})
    drawing = PlanFigure()
    controls = {
        "kappa": float_slider("κ", sc.kappa, 0.05, 0.5, 0.005, ".4"),
        "eta": float_slider("η", sc.eta, 0.0, 4.0, 1e-4, ".5"),
        "n_modes": int_slider("n_modes", sc.n_modes, 2, 40),
        "horizon": int_slider("horizon N", sc.horizon, 5, 120),
        "Q": log_slider("Q", sc.Q, -1, 4),
        "R": log_slider("R", sc.R, -4, 1),
        "u_bounds": range_slider("u bounds", sc.u_bounds, -20.0, 20.0, 0.5),
        "x_bounds": range_slider("x(ζc) bounds", sc.x_bounds, -3.0, 4.0, 0.05),
        "constraint_point": float_slider("ζc", sc.constraint_point, 0.0, 1.0, 0.01),
        "slack_weight": log_slider("slack weight ρ", sc.slack_weight, -3, 8),
        "slack_quadratic_weight": log_slider("quadratic slack σ", _default_sigma(), -2, 8),
        "position": float_slider("actuator q", position, 0.0, 1.0, 0.01),
        "cost_modes": W.ToggleButtons(
            options=["all", "slow"], value=sc.cost_modes, description="cost on modes"
        ),
    }

    def compute(
        kappa,
        eta,
        n_modes,
        horizon,
        Q,
        R,
        u_bounds,
        x_bounds,
        constraint_point,
        slack_weight,
        slack_quadratic_weight,
        position,
        cost_modes,
    ):
        mpc = cache.get(
            kappa,
            eta,
            n_modes,
            horizon,
            constraint_point,
            cost_modes,
            Q=Q,
            R=R,
            u_bounds=tuple(u_bounds),
            x_bounds=tuple(x_bounds),
            slack_weight=slack_weight,
            slack_quadratic_weight=slack_quadratic_weight,
        )
        model = mpc.model
        x0 = model.project(sc.initial_condition)
        sol = mpc.solve(x0, position)
        if not sol.ok:
            raise InfeasibleError(
                f"the MMPC problem is {sol.status} at q = {position:g}",
                sol.status,
                sol.hint,
            )
        fig = drawing.update(
            sol,
            model,
            title=f"MMPC plan: q = {position:g}, N = {horizon}, {n_modes} modes "
            f"({model.n_unstable} unstable)",
        )
        numbers = {
            "cost": sol.cost,
            "max |u|": float(np.max(np.abs(sol.u))),
            "max slack": float(np.max(sol.slack)),
            "status": sol.status,
            "unstable modes": model.n_unstable,
            "first input": sol.first_input,
            "solve time [ms]": 1e3 * sol.solve_time,
            "builds": cache.builds,
        }
        return numbers, [fig], sol

    panel = Panel("Modal MPC (26), (28), (29)", controls, compute)
    panel.cache = cache
    return panel
