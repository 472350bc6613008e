"""The notebooks' slider panels: each redraws a figure of the paper from its results.

* :mod:`~workbench.panels.panel` — :class:`Panel`, its sliders and images;
* :mod:`~workbench.panels.model` — the DMOC, Galerkin and MPC panels (§II);
* :mod:`~workbench.panels.policy` — the decision, closed-loop and study panels (§III);
* :mod:`~workbench.panels.observer` — the output-feedback panel;
* :mod:`~workbench.panels.sweep` — the sweep-map panel;
* :mod:`~workbench.panels.plate` — the plate panel (a rectangle and a gantry).

It imports :mod:`workbench.report`, :mod:`workbench.plots` and what lies below them.
"""

from workbench.panels.model import PlanFigure, dmoc_panel, galerkin_panel, mpc_panel
from workbench.panels.observer import output_feedback_panel
from workbench.panels.panel import (
    DPI,
    AltImage,
    Panel,
    figure_png,
    image,
    problem_summary,
    readout_html,
    stack_png,
)
from workbench.panels.plate import PlateRun, plate_panel
from workbench.panels.policy import closed_loop_panel, decision_panel, plot_decision, study_panel
from workbench.panels.sweep import sweep_panel

__all__ = [
    "DPI",
    "AltImage",
    "Panel",
    "PlanFigure",
    "PlateRun",
    "closed_loop_panel",
    "decision_panel",
    "dmoc_panel",
    "figure_png",
    "galerkin_panel",
    "image",
    "mpc_panel",
    "output_feedback_panel",
    "plate_panel",
    "plot_decision",
    "problem_summary",
    "readout_html",
    "stack_png",
    "study_panel",
    "sweep_panel",
]
