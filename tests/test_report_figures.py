"""Every figure of the study renders at slide size, with its labels and legend entries.

The figures are drawn from a short run of the paper's study (30 samples: the arm's
move, the input's transient and the fixed-0.1 run's active slack all fall inside it)
and checked programmatically: 16:9, no text under 14 pt at 1280 px, subscripts in
mathtext, every line in a legend, bounds labelled, the arm drawn as its DMOC
trajectory, Fig. 2 following the scenario's positions.
"""

from __future__ import annotations

import dataclasses
import re
import types

import numpy as np
import pytest
from matplotlib.lines import Line2D

import workbench as wb
from workbench import report
from workbench.plots import study as plots
from workbench.plots.style import (
    MIN_FONT,
    SLIDE_SIZE,
    layout_problems,
    legends_outside,
    overlapping_texts,
    png_size,
    slide_figure,
    texts,
)

STEPS = 30


@pytest.fixture(scope="module")
def study():
    sc = dataclasses.replace(wb.paper_scenario(), plant_resolution=101)
    result = report.run_study(sc, steps=STEPS, fair=False)
    return result, report.comparison(result)


@pytest.fixture(scope="module")
def figures(study):
    result, summary = study
    figs = report.study_figures(result, summary)
    figs["fig2_dmoc_transfer.png"] = report.fig2_transfer(result.scenario)
    figs["dmoc_energy.png"] = report.energy_figure()
    return figs


def _outside_math(s: str) -> str:
    return re.sub(r"\$[^$]*\$", "", s)


def _legend_texts(ax) -> list[str]:
    legend = ax.get_legend()
    return [t.get_text() for t in legend.get_texts()] if legend is not None else []


def _main_axes(fig):
    """Axes that carry a legend (the zoomed panels, not the whole-run or colour bars)."""
    return [ax for ax in fig.axes if ax.get_legend() is not None]


def _style(line: Line2D):
    return (line.get_color(), line.get_linestyle(), line.get_marker())


def test_every_figure_is_16_9_and_legible(figures):
    assert len(figures) == 7
    for name, fig in figures.items():
        w, h = fig.get_size_inches()
        assert (w, h) == pytest.approx(SLIDE_SIZE), name
        shown = texts(fig)
        assert shown, name
        for t in shown:
            # the size in points that the text has on a 1280-px-wide slide
            assert t.get_fontsize() * SLIDE_SIZE[0] / w >= MIN_FONT - 1e-9, (name, t.get_text())
            assert "_" not in _outside_math(t.get_text()), (name, t.get_text())


def test_every_line_is_in_a_legend(figures):
    for name, fig in figures.items():
        for ax in _main_axes(fig):
            handles = ax.get_legend().legend_handles
            styles = {_style(hd) for hd in handles if isinstance(hd, Line2D)}
            for line in ax.lines:
                if line.get_label().startswith("_"):
                    # an unlabelled line repeats a labelled one (a second bound, say)
                    assert _style(line) in styles or any(
                        line.get_color() == s[0] for s in styles
                    ), (name, line)
                else:
                    assert line.get_label() in _legend_texts(ax), (name, line.get_label())


def test_zoom_shows_where_things_happen():
    t = np.arange(251) * 0.016
    hist = types.SimpleNamespace(
        t=t,
        u=np.where(t[:-1] < 0.4, -3.0, 0.0),
        l2_norm=np.exp(-10 * t),
        slack=np.zeros(250),
        position=np.full(250, 0.9),
    )
    zoom = plots.active_interval(hist)
    # ||x|| falls under 2 % of its start at t = ln(50)/10 = 0.391, u stops at 0.4
    assert 0.4 <= zoom <= 0.8
    fig = plots.plot_input(types.SimpleNamespace(**vars(hist), decisions=()), (-9, 9))
    zoomed, whole = fig.axes[0], fig.axes[1]
    assert zoomed.get_xlim() == pytest.approx((0.0, zoom))
    assert whole.get_xlim() == pytest.approx((0.0, 4.0))
    assert whole.get_title() == "whole run"


def test_fig3_to_5_labels(study, figures):
    result, _ = study
    h = result.switching
    fig = figures["fig3_profile.png"]
    ax = fig.axes[0]
    assert len(fig.axes) == 2  # the profile and its colour bar: no whole-run inset
    assert ax.get_xlabel() == "time t (dimensionless)"
    assert ax.get_ylabel() == r"position $\zeta$ on the bar (dimensionless)"
    assert fig.axes[1].get_ylabel() == r"state $x(\zeta, t)$ (dimensionless)"
    assert _legend_texts(ax) == ["arm $q(t)$ (DMOC)"]
    (mesh,) = ax.collections
    # Gouraud: one colour per node, blended between them (nearest-pixel shading has one
    # more edge than values along each axis)
    assert mesh.get_coordinates().shape[:2] == mesh.get_array().shape
    # the title says what the zoom leaves out: nothing in 30 samples (0.48 time units);
    # zoomed to 0.3, how small the state is afterwards, from the plant's profile
    assert ax.get_title().endswith(", the whole run")
    title = plots.plot_profile(h, zoom=0.3).axes[0].get_title()
    later = np.abs(h.profile[h.t > 0.3]).max() / np.abs(h.profile).max()
    assert title.endswith(f"t ≤ 0.3 of {h.t[-1]:g}, later $|x|$ ≤ {later:.1%} of its peak")

    ax = figures["fig4_input.png"].axes[0]
    assert _legend_texts(ax) == ["input $u(t)$", "bounds (29c)"]
    bounds = sorted(line.get_ydata()[0] for line in ax.lines if line.get_linestyle() == "--")
    assert bounds == [-9.0, 9.0]
    notes = {t.get_text() for t in ax.texts}
    assert {r"$u_{\mathrm{min}} = -9$", r"$u_{\mathrm{max}} = 9$"} <= notes
    assert ("reaches its bound" in ax.get_title()) == bool(h.max_abs_input >= 9 - 1e-6)

    ax = figures["fig5_arm.png"].axes[0]
    assert _legend_texts(ax) == [
        "prespecified positions $p_i$",
        "arm $q(t)$: DMOC nodes $q_k$ joined",
        "decision (30) to move",
    ]
    arm = next(line for line in ax.lines if line.get_label().startswith("arm"))
    # the DMOC nodes joined by straight lines, not a staircase
    assert arm.get_drawstyle() == "default"
    np.testing.assert_array_equal(arm.get_xdata(), h.t)
    np.testing.assert_array_equal(arm.get_ydata()[:-1], h.position)
    assert np.count_nonzero(np.diff(h.position)) > 10  # it moves through many nodes
    assert "0.1 → 0.9" in ax.get_title()


def test_constraint_figure_shows_a_binding_run(study, figures):
    fig = figures["constraint.png"]
    zoomed = [ax for ax in fig.axes if ax.get_legend() is not None]
    assert len(zoomed) == 2
    top, bottom = zoomed
    assert top.get_title().startswith("switching policy from 0.1")
    assert "fixed at 0.1" in bottom.get_title() and "slack active" in bottom.get_title()
    fixed = study[0].fixed[0.1]
    assert np.max(fixed.slack) > 0 and fixed.constraint_value.min() < -1.0
    for ax in zoomed:
        assert {r"$x_{\mathrm{min}} = -1$", r"$x_{\mathrm{max}} = 2$"} <= {
            t.get_text() for t in ax.texts
        }
        assert "bounds (29d)–(29e)" in _legend_texts(ax)
    # the switching run's slack is zero all along: no axis for it, the title says so
    assert np.max(study[0].switching.slack) == 0.0
    assert r"slack $\epsilon$ = 0 throughout" in top.get_title()
    assert r"slack $\epsilon$" not in _legend_texts(top)
    assert r"slack $\epsilon$" in _legend_texts(bottom)
    slack_axes = [ax for ax in fig.axes if ax.get_ylabel().startswith(r"slack $\epsilon$")]
    assert len(slack_axes) == 1  # the binding run's only
    assert slack_axes[0].get_ylim()[1] > 0.0 and slack_axes[0].get_ylim()[1] < 1.0
    assert r"$\zeta_c = 0.41$" in fig.get_suptitle()


def test_comparison_has_values_and_a_log_option(study):
    _, summary = study
    costs = [r["cost"] for r in summary["runs"].values()]
    for log in (True, False):
        ax = plots.plot_comparison(summary, log=log).axes[0]
        assert ax.get_yscale() == ("log" if log else "linear")
        labels = [t.get_text() for t in ax.texts]
        # one format for every value of the figure: the same decimals, no exponent
        assert labels == [f"{c:,.0f}" for c in costs]
    ax = plots.plot_comparison(summary).axes[0]
    assert _legend_texts(ax) == ["switching policy from 0.1", "actuator fixed at p"]
    assert ax.get_title().startswith("Closed-loop cost: the switching policy from 0.1")
    fair = {
        "fair": [
            {"start": 0.1, "switching_cost": 778.0, "fixed_cost": 13377.0},
            {"start": 0.5, "switching_cost": 480.0, "fixed_cost": 480.0},
        ]
    }
    ax = plots.plot_comparison(fair).axes[0]
    assert [t.get_text() for t in ax.texts] == ["778", "480", "13,377", "480"]
    assert [t.get_text() for t in ax.get_xticklabels()] == ["0.1", "0.5"]
    assert _legend_texts(ax) == ["switching policy, starts at p", "actuator fixed at p"]


def test_fig2_follows_the_positions_and_the_energy_figure_names_its_oscillator():
    sc = dataclasses.replace(wb.paper_scenario(), positions=(0.2, 0.6), start_position=0.2)
    fig = report.fig2_transfer(sc)
    assert "0.2 → 0.6" in fig.get_suptitle() and "$N_d$" in fig.get_suptitle()
    q = fig.axes[0].lines[0].get_ydata()
    assert q[0] == pytest.approx(0.2, abs=1e-6) and q[-1] == pytest.approx(0.6, abs=1e-6)
    for ax in fig.axes:
        assert "continuous optimum" in _legend_texts(ax)

    ax = report.energy_figure().axes[0]
    assert "unit oscillator" in ax.get_title() and "ω = 2π" in ax.get_title()
    assert "not the arm" in ax.get_title()
    assert _legend_texts(ax) == ["variational, α = ½", "variational, α = 0", "explicit Euler"]


def test_no_text_covers_another_and_every_legend_is_inside(figures):
    """Tick labels, axis labels, titles, annotations, bar labels and legends of every
    main-job figure, drawn: no two boxes overlap, each legend lies in its axes."""
    for name, fig in figures.items():
        assert layout_problems(fig) == [], name


def test_the_layout_checks_see_an_overlap_and_a_legend_outside():
    """The checks above can fail: two texts at one place, a legend pushed out."""
    fig = slide_figure()
    ax = fig.add_subplot()
    ax.plot([0, 1], [0, 1], label="a line")
    ax.text(0.5, 0.5, "first")
    ax.text(0.5, 0.5, "second")
    ax.legend(loc="upper left", bbox_to_anchor=(0.9, 1.0), bbox_transform=ax.transAxes)
    assert ("first", "second") in overlapping_texts(fig)
    assert legends_outside(fig) == []  # anchored beside the axes: inside the figure is enough
    ax.legend(loc="center left", bbox_to_anchor=(1.5, 0.5))
    assert legends_outside(fig) == ["a line"]
    fig2 = slide_figure()
    ax2 = fig2.add_subplot()
    ax2.plot([0, 1], [0, 1], label="inside")
    ax2.legend(loc="upper left")
    assert legends_outside(fig2) == []


def test_every_axis_says_what_its_quantity_is(figures):
    """Each labelled axis names its quantity with its unit or "dimensionless"."""
    for name, fig in figures.items():
        for ax in fig.axes:
            for label in (ax.get_xlabel(), ax.get_ylabel()):
                if label:
                    assert "dimensionless" in label or "unit" in label, (name, label)


def test_a_main_job_png_is_1280_px_wide():
    fig = plots.plot_comparison(
        {"fair": [{"start": 0.1, "switching_cost": 778.0, "fixed_cost": 13377.0}]}
    )
    assert png_size(report.png_bytes(fig)) == (1280, 720)


def test_a_slack_that_is_zero_all_along_gets_no_empty_axis():
    """Notebook 03's closed-loop figure: a zero slack has one tick, 0, and says so."""
    from workbench.plots.mmpc import plot_history

    t = np.linspace(0.0, 1.0, 11)
    hist = types.SimpleNamespace(
        t=t, u=-np.ones(10), l2_norm=np.exp(-t), constraint_value=np.sin(t), slack=np.zeros(10)
    )
    ax_s = plot_history(hist, (-9, 9), (-1, 2)).axes[3]
    assert list(ax_s.get_yticks()) == [0.0]
    assert "= 0 throughout" in ax_s.get_title()
    hist.slack = np.linspace(0.0, 0.5, 10)
    ax_s = plot_history(hist, (-9, 9), (-1, 2)).axes[3]
    assert ax_s.get_title() == "" and len(ax_s.get_yticks()) > 1
