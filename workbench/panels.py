r"""Interactive ipywidgets panels for the notebooks: sliders → workbench → redraw.

Each panel function builds a :class:`Panel`: a column of controls, a readout of the
numbers that matter (the optimal cost, the largest input, …) and the figures. Moving a
control re-solves through the public workbench API and redraws; sliders fire when they
are released (``continuous_update=False``), and the expensive closed-loop panels wait
for their *Run* button. This module holds **no model code**: every number comes from
:mod:`workbench.dmoc`, :mod:`workbench.galerkin`, :mod:`workbench.plant`,
:mod:`workbench.mmpc`, :mod:`workbench.policy` or :mod:`workbench.report`, and every
figure from :mod:`workbench.plots` (plus two small plotting helpers here:
:class:`PlanFigure`, which redraws an MMPC plan in place for the 150 ms slider target,
and :func:`plot_decision`).

Every panel computes and draws its default result when it is built. Displayed in a
notebook it shows as the live widget, and carries the default figure as a static
``image/png`` too, so that an executed notebook shows the figures where no widget
manager runs (GitHub, nbviewer, an HTML export without widget state).

==========================  ===============================================  ===========
panel                        controls                                          re-solve
==========================  ===============================================  ===========
:func:`dmoc_panel`           α, M, C, K, start, end, N_d                       DMOC (10)
:func:`galerkin_panel`       κ, η, n_modes                                     open loop
:func:`mpc_panel`            κ, η, n_modes, N, Q, R, u and x bounds, ζ_c,      MMPC (26)
                             slack weights ρ, σ, actuator position, cost modes
:func:`decision_panel`       w, arm mass, α, start position, Q                 policy (30)
:func:`closed_loop_panel`    w, arm mass, κ, η, steps (*Run* button)           closed loop
:func:`study_panel`          κ, η, w, Q, R, n_modes, steps (*Run* button)      paper study
==========================  ===============================================  ===========

Programmatic use (what the tests do)::

    panel = mpc_panel()
    panel.numbers["cost"]                    # the default optimal cost
    panel.controls["eta"].value = 2.0        # re-solves, as a slider release would
    panel.set(R=0.1, horizon=30)             # several values, one re-solve
    panel.run()                              # what the Run button does
"""

from __future__ import annotations

import base64
import dataclasses
import html
import io
import math
import time
from collections.abc import Callable, Mapping
from contextlib import contextmanager
from functools import lru_cache

import ipywidgets as W
import numpy as np
from matplotlib.figure import Figure

from .dmoc import Arm, build_dmoc
from .errors import InfeasibleError, SolveError
from .galerkin import ReactionDiffusion, modal_model
from .plots import dmoc as dmoc_plots
from .plots import galerkin as galerkin_plots
from .plots import study as study_plots
from .reference.arm import min_energy_transfer
from .scenario import Scenario, paper_scenario

#: Resolution of the panels' PNG figures (dots per inch). Lower is faster to redraw.
DPI = 72

_SLIDER = {"continuous_update": False, "style": {"description_width": "9em"}}
_LAYOUT = W.Layout(width="28em")


# -- the panel --------------------------------------------------------------------------
class Panel:
    """Controls, a readout and figures, kept in step by one compute function.

    Parameters
    ----------
    title : str
        Heading shown above the controls.
    controls : mapping of str to ipywidgets.ValueWidget
        The inputs, by the keyword name ``compute`` takes.
    compute : callable
        ``compute(**values) -> (numbers, figures, result)``: ``numbers`` is a dict of the
        reported values (floats or short strings), ``figures`` a list of matplotlib
        Figures, ``result`` whatever the panel's user may want to inspect.
    button : str, optional
        If given, the panel re-computes only when this button is pressed (or
        :meth:`run` is called), not on every control change.

    Attributes
    ----------
    controls : dict
        The control widgets by name.
    numbers : dict
        The numbers of the last successful compute.
    result : object
        The last result returned by ``compute``.
    figures : list of Figure
        The last figures.
    error : str or None
        The message of the last failed compute (the readout shows it), else None.
    updates : int
        Number of computes so far (the default one included).
    elapsed : float
        Wall time of the last compute plus redraw, in seconds.
    widget : ipywidgets.VBox
        The whole panel, for embedding in a larger layout.
    alt : str or None
        Alt text of the static figure; by default the title and the readout's numbers.
    """

    def __init__(
        self,
        title: str,
        controls: Mapping[str, W.ValueWidget],
        compute: Callable,
        button: str | None = None,
    ) -> None:
        self.title = title
        self.alt: str | None = None
        self.controls = dict(controls)
        self._compute = compute
        self.numbers: dict = {}
        self.result = None
        self.figures: list[Figure] = []
        self.error: str | None = None
        self.updates = 0
        self.elapsed = math.nan
        self._png: list[bytes] = []
        self._hold = False
        self.readout = W.HTML(layout=W.Layout(min_width="20em"))
        self.images = W.VBox()
        self.button = None
        self._button_text = button
        items = list(self.controls.values())
        if button is not None:
            self.button = W.Button(description=button, button_style="primary", icon="play")
            self.button.on_click(lambda _: self.run())
            items.append(self.button)
        else:
            for control in self.controls.values():
                control.observe(self._changed, names="value")
        header = W.HTML(f"<b>{html.escape(title)}</b>")
        self.widget = W.VBox(
            [header, W.HBox([W.VBox(items), self.readout]), self.images],
            layout=W.Layout(border="1px solid #ddd", padding="6px"),
        )
        self.widget.add_class("workbench-panel")
        self.run()

    # -- computing ------------------------------------------------------------------------
    @property
    def values(self) -> dict:
        """The current control values by name."""
        return {name: c.value for name, c in self.controls.items()}

    def _changed(self, change) -> None:
        if not self._hold:
            self.run()

    @contextmanager
    def hold(self):
        """Change several controls with one compute at the end."""
        self._hold = True
        try:
            yield self
        finally:
            self._hold = False
        self.run()

    def set(self, **values) -> Panel:
        """Set controls by name and compute once. Returns the panel."""
        unknown = sorted(set(values) - set(self.controls))
        if unknown:
            raise ValueError(f"unknown control(s) {unknown}; this panel has {list(self.controls)}")
        with self.hold():
            for name, value in values.items():
                self.controls[name].value = value
        return self

    def run(self):
        """Compute with the current values and redraw; returns the result.

        A bad combination of values (a :class:`ValueError`, an infeasible or failed
        solve) does not raise: the readout shows the message and :attr:`error` holds it,
        and the figures stay as they were.
        """
        t0 = time.perf_counter()
        if self.button is not None:
            self.button.disabled = True
            self.button.description = "running…"
        try:
            numbers, figures, result = self._compute(**self.values)
        except (ValueError, SolveError, InfeasibleError) as exc:
            self.error = f"{type(exc).__name__}: {exc}"
            self.readout.value = (
                f"<span style='color:#b00'>{html.escape(self.error)}</span>"
                "<br><i>(figures show the last valid result)</i>"
            )
        else:
            self.error = None
            self.numbers, self.figures, self.result = dict(numbers), list(figures), result
            self._png = [figure_png(f) for f in self.figures]
            self._draw()
        finally:
            if self.button is not None:
                self.button.disabled = False
                self.button.description = self._button_text
        self.updates += 1
        self.elapsed = time.perf_counter() - t0
        return self.result

    def _draw(self) -> None:
        self.readout.value = readout_html(self.numbers)
        old = list(self.images.children)
        if len(old) == len(self._png):
            for img, png in zip(old, self._png, strict=True):
                img.value = png
        else:
            self.images.children = [W.Image(value=png, format="png") for png in self._png]

    # -- display ---------------------------------------------------------------------------
    def _repr_mimebundle_(self, include=None, exclude=None):
        bundle = self.widget._repr_mimebundle_(include=include, exclude=exclude) or {}
        bundle = dict(bundle)
        text = ", ".join(f"{k} = {_fmt(v)}" for k, v in self.numbers.items())
        bundle["text/plain"] = f"{self.title}: {text}"
        if self._png:
            bundle["image/png"] = base64.b64encode(stack_png(self._png)).decode("ascii")
            alt = self.alt or f"{self.title}, figures of the default result: {text}"
            return bundle, {"image/png": {"alt": alt}}
        return bundle

    def __repr__(self) -> str:
        return f"<Panel {self.title!r}: {len(self.controls)} controls, {self.updates} updates>"


# -- rendering helpers ------------------------------------------------------------------
class AltImage:
    """A figure shown as a PNG with alt text, for screen readers and text-only exports.

    Displayed in a notebook it is an ``<img alt=...>`` (``text/html``), with the same PNG
    as ``image/png`` (its metadata carries the alt text too) and the alt text as
    ``text/plain``. Build it with :func:`image`.
    """

    def __init__(self, png: bytes, alt: str) -> None:
        if not isinstance(alt, str) or not alt.strip():
            raise ValueError("alt must be a non-empty description of the figure")
        self.png, self.alt = png, alt.strip()

    def _repr_mimebundle_(self, include=None, exclude=None):
        data = base64.b64encode(self.png).decode("ascii")
        tag = (
            f'<img src="data:image/png;base64,{data}" alt="{html.escape(self.alt)}" '
            'style="max-width: 100%; height: auto;">'
        )
        bundle = {"image/png": data, "text/html": tag, "text/plain": self.alt}
        return bundle, {"image/png": {"alt": self.alt}}


def image(fig: Figure, alt: str, dpi: int = 100) -> AltImage:
    """``fig`` as a PNG with the alt text ``alt`` (a sentence saying what it shows)."""
    return AltImage(figure_png(fig, dpi=dpi), alt)


def figure_png(fig: Figure, dpi: int = DPI) -> bytes:
    """The figure as PNG bytes."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()


def stack_png(images: list[bytes]) -> bytes:
    """Several PNG images stacked vertically into one (the static fallback of a panel)."""
    if len(images) == 1:
        return images[0]
    import matplotlib.image as mpimg

    arrays = [mpimg.imread(io.BytesIO(b), format="png") for b in images]
    width = max(a.shape[1] for a in arrays)
    padded = []
    for a in arrays:
        rgba = a if a.shape[2] == 4 else np.dstack([a, np.ones(a.shape[:2])])
        pad = np.ones((rgba.shape[0], width - rgba.shape[1], 4))
        padded.append(np.hstack([rgba, pad]))
    buf = io.BytesIO()
    mpimg.imsave(buf, np.vstack(padded), format="png")
    return buf.getvalue()


def _fmt(v) -> str:
    if isinstance(v, float | np.floating):
        return f"{v:.6g}"
    return str(v)


def readout_html(numbers: Mapping) -> str:
    """The numbers of a panel as a small HTML table."""
    rows = "".join(
        f"<tr><td style='padding-right:1em'>{html.escape(str(k))}</td>"
        f"<td style='font-family:monospace' class='wb-{html.escape(_slug(k))}'>"
        f"{html.escape(_fmt(v))}</td></tr>"
        for k, v in numbers.items()
    )
    return f"<table class='wb-readout'>{rows}</table>"


def _slug(name) -> str:
    return "".join(ch if ch.isalnum() else "-" for ch in str(name))


def problem_summary(problem) -> str:
    """Size of a CVXPY problem: scalar variables, constraints and parameters, one per line."""
    m = problem.size_metrics
    params = problem.parameters()
    lines = [
        f"variables     {len(problem.variables()):4d}  ({m.num_scalar_variables} scalars)",
        f"constraints   {len(problem.constraints):4d}  ({m.num_scalar_eq_constr} scalar "
        f"equalities, {m.num_scalar_leq_constr} scalar inequalities)",
        f"parameters    {len(params):4d}  ({sum(int(np.prod(p.shape)) for p in params)} "
        f"scalars: {', '.join(p.name() for p in params)})",
        f"is DPP        {problem.is_dpp()}",
    ]
    return "\n".join(lines)


def _float(description: str, value: float, lo: float, hi: float, step: float, fmt=".3g"):
    return W.FloatSlider(
        value=value,
        min=lo,
        max=hi,
        step=step,
        description=description,
        readout_format=fmt,
        layout=_LAYOUT,
        **_SLIDER,
    )


def _log(description: str, value: float, lo: int, hi: int, step: float = 0.1):
    return W.FloatLogSlider(
        value=value,
        base=10,
        min=lo,
        max=hi,
        step=step,
        description=description,
        readout_format=".3g",
        layout=_LAYOUT,
        **_SLIDER,
    )


def _int(description: str, value: int, lo: int, hi: int, step: int = 1):
    return W.IntSlider(
        value=value, min=lo, max=hi, step=step, description=description, layout=_LAYOUT, **_SLIDER
    )


def _range(description: str, value: tuple[float, float], lo: float, hi: float, step: float):
    return W.FloatRangeSlider(
        value=tuple(value),
        min=lo,
        max=hi,
        step=step,
        description=description,
        readout_format=".3g",
        layout=_LAYOUT,
        **_SLIDER,
    )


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
    dt: float = 0.016,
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
        "alpha": _float("α", alpha, 0.0, 1.0, 0.05),
        "mass": _log("mass M", arm.mass, 0, 5),
        "damping": _float("damping C", arm.damping, 0.0, 200.0, 0.01),
        "stiffness": _float("stiffness K", arm.stiffness, 0.0, 2000.0, 1.0),
        "start": _float("start q(0)", start, 0.0, 1.0, 0.01),
        "end": _float("end q(T)", end, 0.0, 1.0, 0.01),
        "steps": _int("steps N_d", steps, 2, 200),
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
    kappa: float = 0.15,
    eta: float = 1.6631,
    n_modes: int = 15,
    dt: float = 0.016,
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
    from .plant import open_loop_study

    controls = {
        "kappa": _float("κ", kappa, 0.01, 0.5, 0.005, ".4g"),
        "eta": _float("η", eta, -1.0, 5.0, 0.01, ".4g"),
        "n_modes": _int("n_modes", n_modes, 1, 60),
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
    :math:`x(\zeta, t_i)` at five times of the horizon, the actuator dotted.

    The axes and lines are made once; :meth:`update` only changes their data, so a
    slider redraw costs the rendering alone (no new axes and ticks). It only reads an
    :class:`~workbench.mmpc.MMPCSolution` and reconstructs profiles with
    :meth:`~workbench.galerkin.ModalModel.profile`.
    """

    def __init__(self, figsize=(8, 5.6)) -> None:
        self.fig = fig = Figure(figsize=figsize)
        fig.subplots_adjust(left=0.09, right=0.98, top=0.93, bottom=0.08, hspace=0.6)
        self.ax_u, self.ax_x, self.ax_p = fig.subplots(3, 1)
        self._u = self.ax_u.stairs([0.0], [0.0, 1.0], baseline=None)
        self._u_bounds = [self.ax_u.axhline(0, color="r", ls="--", lw=1) for _ in range(2)]
        (self._value,) = self.ax_x.plot([], [], ".-", ms=3, label=r"$x(\zeta_c)$")
        self._x_bounds = [self.ax_x.axhline(0, color="r", ls="--", lw=1) for _ in range(2)]
        (self._slack,) = self.ax_x.plot([], [], ".-", ms=3, color="C1", label="slack ε")
        self._profiles = self.ax_p.plot(np.zeros((2, 5)), np.zeros((2, 5)))
        self._actuator = self.ax_p.axvline(0, color="k", lw=0.8, ls=":")
        self.ax_u.set(ylabel="input u")
        self.ax_x.set(
            xlabel="time t",
            ylabel=r"$x(\zeta_c)$, $\epsilon$",
            title=r"point-state constraint (29d)–(29e): $x(\zeta_c)$ blue, slack orange",
        )
        self.ax_p.set(xlabel="ζ", ylabel="x(ζ, t)")

    def update(self, sol, model, title: str | None = None) -> Figure:
        """Draw the plan ``sol`` of the MPC on ``model``; returns the figure."""
        t = sol.t
        self._u.set_data(sol.u, t)
        for line, b in zip(self._u_bounds, sol.u_bounds or (math.nan,) * 2, strict=True):
            line.set_ydata([b, b])
            line.set_visible(math.isfinite(b))
        self.ax_u.set_title(title or "MMPC plan over the horizon")
        cv = sol.constraint_value
        self._value.set_data(t, cv if cv is not None else np.full(t.size, np.nan))
        for line, b in zip(self._x_bounds, sol.x_bounds or (math.nan,) * 2, strict=True):
            line.set_ydata([b, b])
            line.set_visible(math.isfinite(b))
        self._slack.set_data(t[1:], sol.slack)
        z = np.linspace(0.0, model.pde.length, 101)
        idx = np.linspace(0, sol.positions.size, 5).round().astype(int)
        profiles = model.profile(sol.x[:, idx], z)
        for k, line in enumerate(self._profiles):
            line.set_data(z, profiles[:, k])
        self._actuator.set_xdata([sol.positions[0]] * 2)
        self.ax_p.set_title("predicted profiles at t = " + ", ".join(f"{t[i]:.2g}" for i in idx))
        for ax in (self.ax_u, self.ax_x, self.ax_p):
            ax.relim()
            ax.autoscale_view()
        return self.fig


class _MPCCache:
    """Builds the model and the MPC only when their structure changes; else DPP updates."""

    def __init__(self, dt: float, build_options: dict) -> None:
        self.dt = dt
        self.build_options = build_options
        self.key = None
        self.mpc = None
        self.builds = 0

    def get(self, kappa, eta, n_modes, horizon, constraint_point, cost_modes, **values):
        from .mmpc import build_mmpc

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
    from .mmpc import DEFAULT_SLACK_QUADRATIC_WEIGHT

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
    :func:`~workbench.mmpc.build_mmpc` (e.g. ``formulation="condensed"``).
    """
    sc = scenario if scenario is not None else paper_scenario()
    position = sc.start_position if position is None else position
    cache = _MPCCache(sc.dt, {"du_weight": sc.du_weight, **options})
    drawing = PlanFigure()
    controls = {
        "kappa": _float("κ", sc.kappa, 0.05, 0.5, 0.005, ".4g"),
        "eta": _float("η", sc.eta, 0.0, 4.0, 0.01, ".4g"),
        "n_modes": _int("n_modes", sc.n_modes, 2, 40),
        "horizon": _int("horizon N", sc.horizon, 5, 120),
        "Q": _log("Q", sc.Q, -1, 4),
        "R": _log("R", sc.R, -4, 1),
        "u_bounds": _range("u bounds", sc.u_bounds, -20.0, 20.0, 0.5),
        "x_bounds": _range("x(ζc) bounds", sc.x_bounds, -3.0, 4.0, 0.05),
        "constraint_point": _float("ζc", sc.constraint_point, 0.0, 1.0, 0.01),
        "slack_weight": _log("slack weight ρ", sc.slack_weight, -3, 8),
        "slack_quadratic_weight": _log("quadratic slack σ", _default_sigma(), -2, 8),
        "position": _float("actuator q", position, 0.0, 1.0, 0.01),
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


# -- 04: the activation policy -------------------------------------------------------------
def plot_decision(decision, transfer_weight: float, title: str | None = None) -> Figure:
    r"""The terms of (30) for every candidate of one decision, on a logarithmic axis.

    Per candidate :math:`p_i`: :math:`J_{mmpc}(p_i)` (blue), :math:`w\,J_{dmoc}(p_j \to
    p_i)` (orange) and their sum, the score (black diamond); the choice :math:`p^*` is
    marked, an infeasible candidate labelled.
    """
    fig = Figure(figsize=(7, 3.4), layout="constrained")
    ax = fig.add_subplot()
    k = np.arange(len(decision.candidates))
    mpc = np.array([c.mpc_cost for c in decision.candidates])
    dmoc = np.array([transfer_weight * c.dmoc_cost for c in decision.candidates])
    score = np.array([c.score for c in decision.candidates])
    ok = np.isfinite(score)
    ax.bar(k[ok] - 0.2, mpc[ok], width=0.4, color="C0", label=r"$J_{mmpc}(p_i)$")
    ax.bar(
        k - 0.2 + 0.4,
        np.maximum(dmoc, 1e-300),
        width=0.4,
        color="C1",
        label=r"$w\,J_{dmoc}(p_j \to p_i)$",
    )
    ax.plot(k[ok], score[ok], "kD", label="score (30)")
    ax.set_yscale("log")
    for i, c in enumerate(decision.candidates):
        if not c.feasible:
            ax.annotate(
                "infeasible", (i, 0.5), xycoords=("data", "axes fraction"), ha="center", color="r"
            )
        if c.position == decision.choice:
            ax.annotate(
                "p*",
                (i, c.score),
                textcoords="offset points",
                xytext=(0, 8),
                ha="center",
                weight="bold",
            )
    ax.set_xticks(k, [f"{c.position:g}" for c in decision.candidates])
    ax.set(
        xlabel=f"candidate position $p_i$ (arm at $p_j$ = {decision.current:g})",
        ylabel="cost",
        title=title or f"Decision (30) at t = {decision.time:g}",
    )
    ax.legend(fontsize="small", loc="best")
    return fig


def _scenario_from(sc: Scenario, **values) -> Scenario:
    return dataclasses.replace(sc, **values)


def decision_panel(scenario: Scenario | None = None) -> Panel:
    r"""The first decision (30) of the activation policy, from the initial profile.

    Controls: the transfer-cost weight w, the arm mass, α, the start position p_j and Q.
    The decision is the one :class:`~workbench.policy.SwitchingPolicy` takes at t = 0
    from the plant's initial state.

    Readout: the chosen p*, each candidate's MPC cost and DMOC cost, and the margin
    between the best and the second-best score.
    """
    from .policy import Study, SwitchingPolicy

    sc0 = scenario if scenario is not None else paper_scenario()
    controls = {
        "transfer_weight": _log("transfer weight w", sc0.transfer_weight, -9, 0, 0.25),
        "arm_mass": _log("arm mass M", sc0.arm_mass, 0, 5),
        "alpha": _float("α", sc0.alpha, 0.0, 1.0, 0.05),
        "start_position": W.Dropdown(
            options=list(sc0.positions), value=sc0.start_position, description="start p_j"
        ),
        "Q": _log("Q", sc0.Q, -1, 4),
    }
    studies: dict[Scenario, Study] = {}

    def compute(**values):
        sc = _scenario_from(sc0, **values)
        # the transfer weight enters only the scores: share the built objects across it
        key = dataclasses.replace(sc, transfer_weight=sc0.transfer_weight)
        study = studies.get(key)
        if study is None:
            studies.clear()
            study = studies[key] = Study(key)
        policy = SwitchingPolicy(sc, study.mpc, study.table)
        plant = study.plant
        x0 = plant.modal_coordinates(plant.initial_state(sc.initial_condition), sc.n_modes)
        policy(0, x0, 0.0)
        d = policy.decisions[0]
        scores = sorted(c.score for c in d.candidates)
        numbers = {"choice p*": d.choice, "moves": d.moves}
        for c in d.candidates:
            numbers[f"J_mmpc({c.position:g})"] = c.mpc_cost
        for c in d.candidates:
            numbers[f"J_dmoc({d.current:g}→{c.position:g})"] = c.dmoc_cost
        numbers["margin to 2nd"] = scores[1] - scores[0] if len(scores) > 1 else math.nan
        fig = plot_decision(
            d, sc.transfer_weight, title=f"Decision (30) at t = 0, w = {sc.transfer_weight:.3g}"
        )
        return numbers, [fig], d

    return Panel("Actuator activation policy (30): the first decision", controls, compute)


def closed_loop_panel(scenario: Scenario | None = None, steps: int = 120, history=None) -> Panel:
    r"""The switching closed loop (§III) on the high-fidelity plant, behind a Run button.

    Controls: the transfer weight w, the arm mass, κ, η and the number of samples.
    Readout: closed-loop cost, :math:`\max|u|`, worst violation at :math:`\zeta_c`, final
    :math:`\|x\|`, the number of decisions and of moves.

    ``history``, a :class:`~workbench.closed_loop.History` of the switching policy on
    ``scenario`` for ``steps`` samples computed before (e.g. by
    :func:`~workbench.report.run_study`), is shown as the default result instead of
    running the loop again.
    """
    from .policy import simulate
    from .report import summarize

    sc0 = scenario if scenario is not None else paper_scenario()
    controls = {
        "transfer_weight": _log("transfer weight w", sc0.transfer_weight, -9, 0, 0.25),
        "arm_mass": _log("arm mass M", sc0.arm_mass, 0, 5),
        "kappa": _float("κ", sc0.kappa, 0.05, 0.5, 0.005, ".4g"),
        "eta": _float("η", sc0.eta, 0.0, 4.0, 0.01, ".4g"),
        "steps": _int("steps", steps, 10, 500, 10),
    }

    memo = {(sc0, steps): history} if history is not None else {}

    def compute(steps, **values):
        sc = _scenario_from(sc0, **values)
        hist = memo.pop((sc, steps), None) or simulate(sc, steps, "switching")
        s = summarize(hist, sc)
        numbers = {
            "closed-loop cost": s["cost"],
            "max |u|": s["max_abs_input"],
            "worst violation": s["worst_violation"],
            "final ||x||": s["final_l2_norm"],
            "decisions": s["decisions"],
            "moves": len(s["moves"]),
            "path": " → ".join([f"{sc.start_position:g}"] + [f"{m['to']:g}" for m in s["moves"]]),
        }
        figs = [
            study_plots.plot_arm(hist, sc.positions),
            study_plots.plot_input(hist, sc.u_bounds),
        ]
        return numbers, figs, hist

    return Panel("Switching closed loop", controls, compute, button="Run")


# -- 05: the paper study --------------------------------------------------------------------
def study_panel(scenario: Scenario | None = None, steps: int = 250, result=None) -> Panel:
    r"""The whole paper study (switching and every fixed position), behind a Run button.

    Controls: κ, η, the transfer weight w, Q, R, n_modes and the number of samples.
    Readout: each run's closed-loop cost, the best fixed position, the switching
    policy's moves and, for every start position, the fixed run's cost over the
    switching run's (does moving pay?). Figures: the comparison, Figs. 3–5 and the
    constraint at :math:`\zeta_c`.

    ``result``, a :class:`~workbench.report.StudyResult` of ``scenario`` for ``steps``
    samples computed before, is shown as the default instead of running the study again.
    """
    from .report import comparison, run_study, study_figures

    sc0 = scenario if scenario is not None else paper_scenario()
    controls = {
        "kappa": _float("κ", sc0.kappa, 0.05, 0.5, 0.005, ".4g"),
        "eta": _float("η", sc0.eta, 0.0, 4.0, 0.01, ".4g"),
        "transfer_weight": _log("transfer weight w", sc0.transfer_weight, -9, 0, 0.25),
        "Q": _log("Q", sc0.Q, -1, 4),
        "R": _log("R", sc0.R, -4, 1),
        "n_modes": _int("n_modes", sc0.n_modes, 2, 40),
        "steps": _int("steps", steps, 10, 500, 10),
    }

    memo = {(sc0, steps): result} if result is not None else {}

    def compute(steps, **values):
        sc = _scenario_from(sc0, **values)
        result = memo.pop((sc, steps), None) or run_study(sc, steps)
        summary = comparison(result)
        numbers = {name: run["cost"] for name, run in summary["runs"].items()}
        numbers["best fixed"] = summary["best_fixed_position"]
        moves = summary["runs"]["switching"]["moves"]
        numbers["switching path"] = " → ".join(
            [f"{sc.start_position:g}"] + [f"{m['to']:g}" for m in moves]
        )
        for row in summary.get("fair", []):
            numbers[f"from {row['start']:g}: fixed / switching"] = row["ratio"]
        figs = study_figures(result, summary)
        order = ("comparison.png", "fig3_profile.png", "fig4_input.png", "fig5_arm.png")
        figs = [figs[name] for name in order] + [figs["constraint.png"]]
        return numbers, figs, (result, summary)

    return Panel("The paper study (§III)", controls, compute, button="Run study")


__all__ = [
    "DPI",
    "AltImage",
    "Panel",
    "PlanFigure",
    "closed_loop_panel",
    "decision_panel",
    "dmoc_panel",
    "figure_png",
    "galerkin_panel",
    "mpc_panel",
    "plot_decision",
    "image",
    "problem_summary",
    "readout_html",
    "stack_png",
    "study_panel",
]
