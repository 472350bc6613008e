"""The sweep-map panel of ``notebooks/07_sweeps.ipynb``: heat maps of a finished sweep."""

from __future__ import annotations

import ipywidgets as W

from workbench.panels.panel import Panel
from workbench.plots.sweep import grid_fields, plot_benefit_map, plot_map
from workbench.sweeps.runner import benefit_of_moving


def sweep_panel(df):
    """An Explore panel: pick the column a heat map shows (cost, benefit, violation, …).

    A :class:`~workbench.panels.Panel` over a finished sweep; it computes nothing, so it
    is instant. Shows the benefit of moving by default.
    """
    options = ["benefit of moving", "cost", "worst_violation", "max_abs_input", "moves"]
    controls = {"column": W.Dropdown(options=options, value=options[0], description="map")}
    fields = grid_fields(df)

    def compute(column):
        if column == "benefit of moving":
            wide = benefit_of_moving(df)
            numbers = {
                "points where moving pays": int((wide["benefit"] > 0).sum()),
                "of": int(len(wide)),
                "best benefit": float(wide["benefit"].max()),
            }
            return numbers, [plot_benefit_map(df)], wide
        numbers = {
            f"max {column}": float(df[column].astype(float).max()),
            "grid": " × ".join(fields),
        }
        return numbers, [plot_map(df, column)], df

    return Panel("Sweep heat maps", controls, compute)
