"""The widget panels, driven programmatically: set a control, check what the model says.

Each test moves controls the way a slider release does (setting ``.value`` fires the
same observer) and checks the reported numbers against a direction or a relation that
follows from the model, derived in the test's docstring, never against an earlier output
of the panel. Tests whose claim is a number skip rasterizing the figures to PNG
(``numbers_only``); the tests of drawing and display rasterize them.
"""

from __future__ import annotations

import dataclasses
import io
import math

import ipywidgets as W
import numpy as np
import pytest

import workbench as wb
from workbench import panels
from workbench.core import paper
from workbench.panels.panel import float_slider, log_slider
from workbench.plots.style import layout_problems, png_size
from workbench.reference.arm import min_energy_cost
from workbench.report.results import run_study


def rel(a: float, b: float) -> float:
    return abs(a - b) / max(abs(a), abs(b))


@pytest.fixture
def numbers_only(monkeypatch):
    """For a test whose claim is about the panel's numbers: its figures are not rasterized.

    The panel still runs its whole compute function on every change, which builds its
    matplotlib figures, every line and label of them; only their conversion to PNG
    (:func:`workbench.panels.figure_png`, the costliest part of a redraw: 1-3 s of text
    layout for the Galerkin panel) returns a fixed one-pixel PNG instead. That the
    panels rasterize, redraw on a change and show their image statically is checked
    where it is the claim: ``test_every_slider_fires_on_release_only`` (the default
    figure of four panels), ``test_a_panel_draws_its_default_result_and_displays_statically``,
    ``test_moving_a_slider_resolves_and_redraws``, every notebook's Explore panels (the
    study panel's five figures in 05, the closed-loop panel in 04: ``test_notebooks.py``)
    and Chromium (``test_browser.py``, ``test_site.py``).
    """
    monkeypatch.setattr(
        "workbench.panels.panel.figure_png", lambda fig, dpi=panels.DPI: ONE_PIXEL_PNG
    )


def _one_pixel_png() -> bytes:
    import io

    import matplotlib.image as mpimg

    buf = io.BytesIO()
    mpimg.imsave(buf, np.ones((1, 1, 3)), format="png")
    return buf.getvalue()


ONE_PIXEL_PNG = _one_pixel_png()


# -- the panel machinery ------------------------------------------------------------------
@pytest.fixture(scope="module")
def mpc():
    return panels.mpc_panel()


def _on_grid(value: float, lo: float, step: float) -> bool:
    """Whether a slider from ``lo`` in steps of ``step`` lands exactly on ``value``."""
    k = round((value - lo) / step)
    return abs(k - (value - lo) / step) <= 1e-9 and lo + k * step == pytest.approx(
        value, rel=1e-15
    )


def check_sliders(panel, scenario) -> None:
    """Every slider's default is the scenario's value, reachable again, shown in full.

    A slider moves on the grid min + k step (for a log slider, of the exponent): a
    default off it is lost once the slider has moved (issue 23: η = 1.6631 on a 0.01
    grid landed on 1.660). The readout (a d3 format without a type letter, which trims
    zeros) shows the default's digits, and a range's two values fit its readout.
    """
    for name, c in panel.controls.items():
        if hasattr(scenario, name):
            assert c.value == getattr(scenario, name), name  # exactly the paper's value
        if isinstance(c, W.FloatLogSlider):
            assert _on_grid(math.log10(c.value), c.min, c.step), name
        elif isinstance(c, W.FloatRangeSlider):
            assert all(_on_grid(v, c.min, c.step) for v in c.value), name
            fmt = c.readout_format
            assert fmt[-1].isdigit(), (name, fmt)  # no type letter: trailing zeros trimmed
            shown = " – ".join(format(v, fmt + "g") for v in c.value)
            assert len(shown) <= 12, (name, shown)
        elif isinstance(c, W.FloatSlider):
            assert _on_grid(c.value, c.min, c.step), name
            fmt = c.readout_format
            assert fmt[-1].isdigit(), (name, fmt)
            assert float(format(c.value, fmt + "g")) == c.value, (name, fmt)  # all digits
        if isinstance(c, W.FloatSlider | W.FloatLogSlider | W.IntSlider | W.FloatRangeSlider):
            assert c.continuous_update is False, name


def check_figures(panel) -> None:
    """No text of a panel's figures covers another, every legend is inside its axes or
    its figure, and each PNG has twice the pixels of the size it is shown at."""
    assert panel.figures
    for fig in panel.figures:
        assert layout_problems(fig) == [], (panel.title, fig.axes[0].get_title())
    for fig, img in zip(panel.figures, panel.images.children, strict=True):
        width, height = png_size(bytes(img.value))
        assert width >= 2 * int(img.width) - 1, (panel.title, width, img.width)
        w_in, h_in = fig.get_size_inches()
        # matplotlib truncates a fractional pixel
        assert abs(width - w_in * panels.DPI) < 1 and abs(height - h_in * panels.DPI) < 1
        assert panels.DPI >= 144
    _, metadata = panel._repr_mimebundle_()
    assert metadata["image/png"]["width"] == max(int(i.width) for i in panel.images.children)


@pytest.mark.parametrize(
    "make", [panels.dmoc_panel, panels.galerkin_panel, panels.mpc_panel, panels.decision_panel]
)
def test_every_panel_at_its_default_fires_on_release_draws_sharp_and_clear(make):
    """Each panel at its default: the sliders (:func:`check_sliders`) and the figures
    (:func:`check_figures`), rendered once."""
    panel = make()
    sliders = [
        c
        for c in panel.controls.values()
        if isinstance(c, W.FloatSlider | W.FloatLogSlider | W.IntSlider | W.FloatRangeSlider)
    ]
    assert len(sliders) >= 3
    check_sliders(panel, wb.paper_scenario())
    check_figures(panel)


def test_a_default_off_the_grid_moves_the_minimum_to_reach_it():
    """A scenario's value off a slider's grid (the paper's η on the old 0.01 grid from 0,
    a transfer weight 3e-5 on a 0.25 grid of exponents) stays the default and reachable:
    the minimum moves up by less than one step."""
    grid = float_slider("η", paper.ETA, 0.0, 4.0, 0.01)
    assert grid.value == paper.ETA and _on_grid(paper.ETA, grid.min, grid.step)
    assert 0.0 <= grid.min < 0.01  # its minimum moved up to reach 1.6631
    log = log_slider("w", 3e-5, -9, 0, 0.25)
    assert log.value == 3e-5 and _on_grid(math.log10(3e-5), log.min, log.step)
    assert -9 < log.min < -9 + 0.25


def test_a_panel_draws_its_default_result_and_displays_statically(mpc):
    assert mpc.updates >= 1 and mpc.error is None
    assert mpc.numbers["status"] == "optimal"
    assert mpc.images.children and bytes(mpc.images.children[0].value).startswith(b"\x89PNG")
    bundle, metadata = mpc._repr_mimebundle_()
    assert "application/vnd.jupyter.widget-view+json" in bundle
    assert bundle["image/png"].startswith("iVBORw0KGgo")  # base64 of the PNG signature
    assert "cost" in bundle["text/plain"]
    assert metadata["image/png"]["alt"].startswith(mpc.title)  # alt text of the figure


def test_image_carries_its_alt_text():
    from matplotlib.figure import Figure

    fig = Figure(figsize=(4, 3))
    fig.add_subplot().plot([0, 1], [1, 0])
    bundle, metadata = panels.image(fig, alt='A falling line, "x" against t')._repr_mimebundle_()
    assert bundle["image/png"].startswith("iVBORw0KGgo")
    assert 'alt="A falling line, &quot;x&quot; against t"' in bundle["text/html"]
    assert bundle["image/png"] in bundle["text/html"]
    assert metadata["image/png"]["alt"] == 'A falling line, "x" against t'
    with pytest.raises(ValueError, match="alt"):
        panels.image(fig, alt=" ")


def test_moving_a_slider_resolves_and_redraws(mpc):
    before, png = mpc.numbers["cost"], bytes(mpc.images.children[0].value)
    updates = mpc.updates
    mpc.controls["R"].value = 1.0  # 100× the default: the plan must change visibly
    assert mpc.updates == updates + 1
    assert mpc.numbers["cost"] != before
    assert bytes(mpc.images.children[0].value) != png
    mpc.controls["R"].value = 0.01


@pytest.mark.usefixtures("numbers_only")
def test_weights_and_bounds_reuse_the_compiled_problem(mpc):
    """Q, R, the bounds and ρ are DPP parameters: no rebuild. N is structural: rebuild."""
    builds = mpc.cache.builds
    mpc.set(Q=50.0, R=0.02, u_bounds=(-10.0, 10.0), x_bounds=(-1.5, 2.0), slack_weight=1e5)
    assert mpc.cache.builds == builds
    mpc.set(horizon=40)
    assert mpc.cache.builds == builds + 1
    mpc.set(Q=100.0, R=0.01, u_bounds=(-9.0, 9.0), x_bounds=(-1.0, 2.0), slack_weight=1e4)
    mpc.set(horizon=50)


@pytest.mark.usefixtures("numbers_only")
def test_an_infeasible_setting_is_reported_not_raised(mpc):
    """|u| ≤ 0.01 cannot bring the unstable modes to zero in N steps (29f)."""
    good = dict(mpc.numbers)
    mpc.set(u_bounds=(-0.01, 0.01))
    assert mpc.error is not None and "infeasible" in mpc.error
    assert "infeasible" in mpc.readout.value
    assert mpc.numbers == good  # the last valid result stays
    mpc.set(u_bounds=(-9.0, 9.0))
    assert mpc.error is None


def test_unknown_control_names_are_rejected(mpc):
    with pytest.raises(ValueError, match="unknown control"):
        mpc.set(gamma=1.0)


# -- 03: the MPC responds as the model says -----------------------------------------------
def _cost(panel, **values) -> float:
    panel.set(**values)
    assert panel.error is None, panel.error
    return panel.numbers["cost"]


@pytest.mark.usefixtures("numbers_only")
def test_raising_eta_raises_the_mpc_cost():
    r"""η shifts every eigenvalue up, λ_n = η − κ(nπ)²: the modes grow faster.

    In continuous time the substitution u(t) = e^{Δη t} u'(t), x = e^{Δη t} x' maps a plan
    of the slower PDE onto one of the faster PDE with pointwise larger |x| and |u|, both
    bounds containing 0, so the slower PDE's optimum is no larger; the sampled problem
    follows it up to O(h) corrections, far below the change tested here.
    """
    p = panels.mpc_panel()
    costs = [_cost(p, eta=eta) for eta in (1.2, 1.6631, 2.0, 2.4)]
    assert all(b > a for a, b in zip(costs, costs[1:], strict=False)), costs


@pytest.mark.usefixtures("numbers_only")
def test_lowering_kappa_raises_the_mpc_cost():
    """Smaller κ raises every λ_n (n ≥ 1): the same x0 costs more to bring down."""
    p = panels.mpc_panel()
    costs = [_cost(p, kappa=k) for k in (0.3, 0.2, 0.15, 0.12)]
    assert all(b > a for a, b in zip(costs, costs[1:], strict=False)), costs


@pytest.mark.usefixtures("numbers_only")
def test_widening_the_input_bounds_cannot_raise_the_cost():
    """A wider box (29c) only enlarges the feasible set of the same objective."""
    p = panels.mpc_panel()
    costs = [_cost(p, u_bounds=(-b, b)) for b in (8.0, 9.0, 12.0, 20.0)]
    for a, b in zip(costs, costs[1:], strict=False):
        assert b <= a * (1 + 1e-6), costs
    p.set(u_bounds=(-6.0, 6.0))
    assert p.numbers["max |u|"] <= 6.0 + 1e-6


@pytest.mark.usefixtures("numbers_only")
def test_widening_the_point_bounds_cannot_raise_the_cost():
    r"""Wider bounds on x(ζc) (29d)–(29e) cannot raise the soft-constrained optimum.

    For a fixed plan (u, x) the cheapest admissible slack is
    ε_i = max(0, S x_i − x_max, x_min − S x_i), which cannot grow when [x_min, x_max]
    widens; the penalty ρΣε + σΣε² increases with every ε_i ≥ 0. So every plan's objective
    is nonincreasing in the width, and so is the minimum. At q = 0.1 the plan buys slack
    at x_min = −1: moving both bounds out by 0.5 lowers that same plan's largest slack by
    min(ε_max, 0.5) at least, so the optimum falls by at least ρ·min(ε_max, 0.5).
    """
    p = panels.mpc_panel()
    bounds = [(-0.5, 1.5), (-1.0, 2.0), (-1.5, 2.5), (-3.0, 4.0)]
    costs = [_cost(p, x_bounds=b) for b in bounds]
    for a, b in zip(costs, costs[1:], strict=False):
        assert b <= a * (1 + 1e-6), costs
    p.set(x_bounds=(-1.0, 2.0))
    eps = p.numbers["max slack"]
    assert eps > 0.1
    rho = wb.paper_scenario().slack_weight
    assert costs[1] - costs[2] >= rho * min(eps, 0.5) * (1 - 1e-6), costs


@pytest.mark.usefixtures("numbers_only")
def test_a_longer_horizon_cannot_raise_the_dual_mode_cost():
    r"""J(N + k) ≤ J(N) when the optimal N-plan's free tail keeps x(ζc) within bounds.

    Extend the optimal N-plan by k zero inputs. The unstable modes stay zero,
    x_s(N + j) = Ã_s^j x_s(N) = 0, so (29f) holds at N + k; u = 0 lies within the input
    bounds; Δu_N = −u_{N−1} is the same row as before and the later Δu are zero. The
    stable modes run freely, and their stage costs over the k extra steps plus the
    Lyapunov tail Q x^T P_f x at N + k equal the tail at N (P_f = diag(1/(1 − a_n²)) is the
    sum of the free response). If the free response also keeps x(ζc) = S x within the
    bounds for those k steps, checked below, no new slack is needed: the extended plan
    is feasible for horizon N + k at the same cost, so the optimum cannot be higher. At
    q = 0.9 the premise holds (at 0.1 the free tail dips below −1, so no claim is made).
    """
    sc = wb.paper_scenario()
    model = wb.modal_model(sc.pde, sc.n_modes, sc.dt)
    S = model.point_functional(sc.constraint_point)
    p = panels.mpc_panel(position=0.9)
    horizons = (40, 50, 60, 80)
    costs, tails = [], []
    for N in horizons:
        costs.append(_cost(p, horizon=N))
        x_N = p.result.x[:, -1]
        assert np.max(np.abs(x_N[model.slow])) < 1e-9  # (29f)
        tails.append(x_N)
    for N, M, x_N in zip(horizons, horizons[1:], tails, strict=False):
        free = model.A[:, None] ** np.arange(1, M - N + 1) * x_N[:, None]  # u = 0 after N
        lo, hi = sc.x_bounds
        assert np.all((S @ free >= lo) & (S @ free <= hi)), f"premise fails from N = {N}"
    for a, b in zip(costs, costs[1:], strict=False):
        assert b <= a * (1 + 1e-6), costs


@pytest.mark.usefixtures("numbers_only")
@pytest.mark.parametrize("name, values", [("R", (1e-3, 1e-2, 1e-1)), ("Q", (10.0, 100.0, 1e3))])
def test_a_larger_weight_cannot_lower_the_cost(name, values):
    """The objective is nondecreasing in Q and in R for every plan, so is its minimum."""
    p = panels.mpc_panel()
    costs = [_cost(p, **{name: v}) for v in values]
    for a, b in zip(costs, costs[1:], strict=False):
        assert b >= a * (1 - 1e-6), costs


@pytest.mark.usefixtures("numbers_only")
@pytest.mark.parametrize(
    "name, values",
    [("slack_weight", (1e2, 1e4, 1e6)), ("slack_quadratic_weight", (1.0, 1e2, 1e4))],
)
def test_a_larger_slack_weight_cannot_lower_the_cost(name, values):
    """The penalty ρΣε + σΣε² grows with ρ and σ for every plan (ε ≥ 0)."""
    p = panels.mpc_panel()
    costs = [_cost(p, **{name: v}) for v in values]
    for a, b in zip(costs, costs[1:], strict=False):
        assert b >= a * (1 - 1e-6), costs


@pytest.mark.usefixtures("numbers_only")
def test_the_number_of_unstable_modes_follows_the_spectrum():
    r"""λ_n = η − κ(nπ)² ≥ 0 for n = 0 … ⌊√(η/κ)/π⌋ (Neumann, l = 1)."""
    p = panels.mpc_panel()
    for kappa, eta in ((0.15, 1.6631), (0.05, 1.6631), (0.15, 0.5)):
        p.set(kappa=kappa, eta=eta)
        expected = math.floor(math.sqrt(eta / kappa) / math.pi) + 1
        assert p.numbers["unstable modes"] == expected


# -- 01: DMOC --------------------------------------------------------------------------------
@pytest.mark.usefixtures("numbers_only")
def test_dmoc_cost_scales_with_mass_squared_without_spring_and_damping():
    r"""With C = K = 0 the discrete equations (10) read M(v_k − v_{k−1})/h = (1−α)u_{k+α}
    + αu_{k−1+α} with rest-to-rest ends: substituting u = M w leaves a problem in (q, w)
    that does not involve M, with cost M²·½hΣw². So J_dmoc ∝ M², exactly."""
    p = panels.dmoc_panel()
    p.set(damping=0.0, stiffness=0.0, mass=1000.0)
    j1 = p.numbers["J_dmoc"]
    p.set(mass=2000.0)
    assert p.numbers["J_dmoc"] / j1 == pytest.approx(4.0, rel=1e-6)
    p.set(mass=500.0)
    assert p.numbers["J_dmoc"] / j1 == pytest.approx(0.25, rel=1e-6)


@pytest.mark.usefixtures("numbers_only")
def test_dmoc_transfer_is_translation_invariant_without_spring():
    """With K = 0 nothing depends on where the arm is, only on the distance moved."""
    p = panels.dmoc_panel()
    p.set(stiffness=0.0, start=0.1, end=0.3)
    j = p.numbers["J_dmoc"]
    p.set(start=0.5, end=0.7)
    assert p.numbers["J_dmoc"] == pytest.approx(j, rel=1e-6)


@pytest.mark.usefixtures("numbers_only")
def test_dmoc_panel_agrees_with_the_gramian():
    """Fig. 2's transfer with α = ½, N_d = 25: second order, about 1.6e-3 from J*."""
    p = panels.dmoc_panel()
    assert abs(p.numbers["relative difference"]) < 5e-3
    exact = min_energy_cost(wb.Arm.scaled(10), 0.1, 0.0, 0.3, 0.0, 0.4)
    assert p.numbers["J_continuous"] == pytest.approx(exact)


@pytest.mark.usefixtures("numbers_only")
def test_midpoint_dmoc_is_closer_to_the_gramian_on_a_stiff_damped_arm():
    r"""α = ½ beats α = 0 and α = 1 on a stiff, heavily damped arm, at second order.

    α = ½ is the midpoint rule: it is symmetric in the step, so the error of J_dmoc
    against the continuous optimum J* = ½ dᵀW_T⁻¹d is O(h²). The end-point rules α ∈ {0, 1}
    evaluate the damping force −C v_k and the forcing at one end of each step; that leaves
    an O(h) error term that grows with C/M (and with the end velocities, which the panel
    keeps at zero: rest to rest). On M = 1, K = 1000, C = 50 (C/M = 50, ωT ≈ 13) the term
    is large: α = ½ must be the closest of the three, and halving h must divide its error
    by about 4 and the α = 0 error by only about 2. The Fig. 2 arm (C/M = 1e-5) would not
    show it (notebook 01).
    """
    arm = wb.Arm(mass=1.0, damping=50.0, stiffness=1000.0)
    errors = {}
    for dt, steps in ((0.004, 100), (0.002, 200)):  # the same T = 0.4
        p = panels.dmoc_panel(arm, dt=dt, steps=steps)
        for alpha in (0.0, 0.5, 1.0):
            p.set(alpha=alpha)
            errors[alpha, dt] = abs(p.numbers["relative difference"])
        assert errors[0.5, dt] < 0.1 * min(errors[0.0, dt], errors[1.0, dt]), errors
    assert 3.0 < errors[0.5, 0.004] / errors[0.5, 0.002] < 5.0, errors
    assert 1.5 < errors[0.0, 0.004] / errors[0.0, 0.002] < 2.7, errors


# -- 02: Galerkin ----------------------------------------------------------------------------
@pytest.mark.usefixtures("numbers_only")
def test_more_modes_lower_the_truncation_error():
    """The n kept coordinates are exact in open loop, so the error is the norm of the
    neglected ones (Parseval): it cannot grow when modes are added."""
    p = panels.galerkin_panel()
    errors = []
    for n in (4, 8, 16):
        p.set(n_modes=n)
        errors.append(p.numbers["L2 error vs series"])
    assert all(b < a for a, b in zip(errors, errors[1:], strict=False)), errors


@pytest.mark.usefixtures("numbers_only")
def test_raising_eta_shifts_the_spectrum():
    r"""λ_0 = η exactly (Neumann), and λ_n ≥ 0 for n ≤ √(η/κ)/π: more modes are unstable."""
    p = panels.galerkin_panel(n_modes=8)
    counts = []
    for eta in (1.6631, 4.5):
        p.set(kappa=0.1, eta=eta)
        assert p.numbers["largest λ"] == pytest.approx(eta)
        counts.append(p.numbers["unstable modes"])
        assert counts[-1] == math.floor(math.sqrt(eta / 0.1) / math.pi) + 1
    assert counts[1] > counts[0]


# -- 04: the policy --------------------------------------------------------------------------
@pytest.fixture(scope="module")
def decision():
    return panels.decision_panel()


def _candidates(panel):
    n = panel.numbers
    mpc = {float(k[7:-1]): v for k, v in n.items() if k.startswith("J_mmpc(")}
    dmoc = {float(k.split("→")[1][:-1]): v for k, v in n.items() if k.startswith("J_dmoc(")}
    return mpc, dmoc


@pytest.mark.usefixtures("numbers_only")
def test_a_tiny_transfer_weight_goes_where_the_mpc_is_cheapest(decision):
    """With w → 0, (30) is the argmin of J_mmpc over the feasible candidates."""
    decision.set(transfer_weight=1e-9)
    mpc, _ = _candidates(decision)
    feasible = {p: c for p, c in mpc.items() if math.isfinite(c)}
    assert decision.numbers["choice p*"] == min(feasible, key=feasible.get)


@pytest.mark.usefixtures("numbers_only")
def test_a_large_transfer_weight_keeps_the_arm_still(decision):
    """If every move's w·J_dmoc exceeds the MPC cost of staying, (30) stays."""
    decision.set(transfer_weight=1.0)
    mpc, dmoc = _candidates(decision)
    start = wb.paper_scenario().start_position
    stay = mpc[start] + dmoc[start]
    assert all(dmoc[p] > stay for p in dmoc if p != start)
    assert decision.numbers["choice p*"] == start
    assert decision.numbers["moves"] is False
    decision.set(transfer_weight=wb.paper_scenario().transfer_weight)


@pytest.mark.usefixtures("numbers_only")
def test_a_heavier_arm_costs_more_to_move(decision):
    """J_dmoc ∝ M² for the spring-free arm; Fig. 2's arm is nearly so (ωT ≈ 0.06)."""
    decision.set(arm_mass=1000.0)
    _, light = _candidates(decision)
    decision.set(arm_mass=10_000.0)
    _, heavy = _candidates(decision)
    for p in light:
        if light[p] > 1e3:  # a real transfer, not holding still
            assert heavy[p] / light[p] == pytest.approx(100.0, rel=2e-2)
    decision.set(arm_mass=1000.0)


# -- the Run-button panels -------------------------------------------------------------------
@pytest.mark.usefixtures("numbers_only")
def test_closed_loop_panel_runs_on_its_button_only():
    p = panels.closed_loop_panel(steps=20)
    assert p.button is not None and p.updates == 1
    # its figures are Figs. 4 and 5 of the main job, whose layout test_report_figures checks
    check_sliders(p, wb.paper_scenario())
    cost = p.numbers["closed-loop cost"]
    p.controls["steps"].value = 30
    assert p.updates == 1  # a slider alone does not run the loop
    p.button.click()
    assert p.updates == 2 and p.error is None
    assert p.result.u.shape == (30,)
    assert np.all(np.abs(p.result.u) <= 9.0 + 1e-6)
    assert p.numbers["closed-loop cost"] > cost  # 10 more nonnegative stage costs


@pytest.mark.usefixtures("numbers_only")
def test_study_panel_shows_a_given_result_and_runs_afresh_on_its_button():
    """The reuse mechanics, not a numerical check: a given result is shown as computed,
    and the button runs a new study instead of returning it again.

    The one relation checked on numbers follows from the cost: the closed-loop cost is a
    sum of nonnegative stage costs, and the first 10 samples of a 20-sample run are the
    10-sample run, so 10 more samples cannot lower any run's cost.
    """
    # a 101-node plant instead of 401: nothing here depends on the plant's resolution
    sc = dataclasses.replace(wb.paper_scenario(), plant_resolution=101)
    result = run_study(sc, steps=10)
    p = panels.study_panel(sc, steps=10, result=result)
    assert p.updates == 1 and p.result[0] is result  # shown, not recomputed
    assert p.numbers["switching"] == result.switching.cost
    assert len(p.images.children) == 5
    check_sliders(p, sc)  # its figures are the main job's: test_report_figures checks them
    p.controls["steps"].value = 20
    p.button.click()
    fresh, _ = p.result
    assert fresh is not result and p.error is None
    assert fresh.switching.u.shape == (20,)
    assert p.numbers["switching"] == fresh.switching.cost
    pairs = [(fresh.switching, result.switching)]
    pairs += [(fresh.fixed[q], result.fixed[q]) for q in sc.positions]
    for longer, shorter in pairs:
        assert longer.cost >= shorter.cost * (1 - 1e-9), (longer.cost, shorter.cost)


@pytest.mark.usefixtures("numbers_only")  # its PNGs are encoded like every panel's
def test_the_sweep_panel_draws_clear_maps_with_one_number_format():
    """A finished sweep's maps (made-up rows: the panel computes nothing), every map drawn
    and checked like the other panels'; the cost cells share one format, 841 beside 8,632
    (not 841 beside 8.63e+03)."""
    import re

    import pandas as pd

    from workbench.sweeps.worker import RESULT_COLUMNS

    rng = np.random.default_rng(0)
    rows = []
    for eta in (1.0, paper.ETA, 2.5):
        for w in (1e-6, 1e-5):
            for policy in ("switching", "fixed"):
                row = {c: float(rng.uniform(500.0, 1e4)) for c in RESULT_COLUMNS}
                row.update(eta=eta, transfer_weight=w, policy=policy, status="ok")
                row.update(message="", wall_time=0.1, built=1, key=f"{eta}-{w}")
                rows.append(row)
    df = pd.DataFrame(rows)
    p = panels.sweep_panel(df)
    assert layout_problems(p.figures[0]) == []
    p.set(column="cost")
    assert layout_problems(p.figures[0]) == []
    cells = [t.get_text() for ax in p.figures[0].axes for t in ax.texts]
    assert len(cells) == len(df)
    assert all(re.fullmatch(r"\d{1,3}(,\d{3})*", c) for c in cells), cells


# -- 03: the plan figure redraws by blitting, pixel for pixel what a full draw gives -------
def _pixels(png: bytes) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("RGBA"))


def test_the_plan_figure_blits_what_a_full_draw_shows():
    """The MPC panel's :class:`PlanFigure` draws its lines and top title onto a cached
    background when nothing else changed. After each update of a sequence (weights that
    move the plan but not the limits, bounds and a horizon that change the limits, the
    ticks and the legend, a new actuator position that changes the title), its PNG must
    equal, pixel for pixel, that of a new figure drawn in full with the same plan, and
    match matplotlib's own ``savefig`` of the figure but where a line crosses a spine
    (``savefig`` interleaves the lines below the spines, by z-order)."""
    p = panels.mpc_panel()
    drawing = p.figures[0].panel_png.__self__
    steps = [
        {},
        {"R": 0.0105},
        {"R": 0.01},
        {"Q": 120.0},
        {"u_bounds": (-12.0, 12.0)},  # the input axis's limits change
        {"u_bounds": (-12.0, 11.5)},
        {"x_bounds": (-1.5, 2.5)},
        {"position": 0.3},  # the title changes
        {"horizon": 30},  # the time axes, the ticks and the legend's labels change
        {"R": 0.02},
        {"eta": 1.9},
    ]
    for values in steps:
        p.set(**values)
        assert p.error is None, p.error
        blitted = _pixels(p._png[0])
        fresh = panels.PlanFigure()
        fresh.update(p.result, p.cache.mpc.model, title=drawing.ax_u.title.get_text())
        assert fresh.full_draws == 0
        full = _pixels(panels.figure_png(fresh.fig))
        assert fresh.full_draws == 1 and fresh.blits == 0
        assert blitted.shape == full.shape
        assert np.array_equal(blitted, full), (values, int((blitted != full).any(-1).sum()))

        buf = io.BytesIO()
        fresh.fig.savefig(buf, format="png", dpi=panels.DPI)  # everything, in z-order
        saved = _pixels(buf.getvalue())
        differ = (saved != blitted).any(-1)
        assert differ.mean() < 1e-3, (values, int(differ.sum()))
    assert drawing.blits >= 3 and drawing.full_draws >= 4, (drawing.blits, drawing.full_draws)


def test_the_plan_figure_redraws_in_full_after_any_other_change(mpc):
    """A change of an artist that is not blitted (an axis label here) marks the figure
    stale: the next PNG is a full draw and shows it, never the cached background."""
    drawing = mpc.figures[0].panel_png.__self__
    before = panels.figure_png(mpc.figures[0])
    full, blits = drawing.full_draws, drawing.blits
    assert panels.figure_png(mpc.figures[0]) == before and drawing.blits == blits + 1
    label = drawing.ax_p.get_xlabel()
    drawing.ax_p.set_xlabel("another label")
    try:
        assert panels.figure_png(mpc.figures[0]) != before
        assert drawing.full_draws == full + 1
    finally:
        drawing.ax_p.set_xlabel(label)
    assert panels.figure_png(mpc.figures[0]) == before


def test_rgba_png_is_lossless():
    from PIL import Image

    rng = np.random.default_rng(23)
    rgba = rng.integers(0, 256, size=(7, 5, 4), dtype=np.uint8)
    png = panels.panel.rgba_png(rgba)
    assert png_size(png) == (5, 7)
    img = Image.open(io.BytesIO(png))
    assert img.mode == "RGBA"
    assert np.array_equal(np.asarray(img), rgba)
