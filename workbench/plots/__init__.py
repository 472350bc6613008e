"""Figures. These functions only consume results; they hold no model code.

One submodule per part of the paper: :mod:`~workbench.plots.dmoc`,
:mod:`~workbench.plots.galerkin`, :mod:`~workbench.plots.mmpc` and
:mod:`~workbench.plots.study`; :mod:`~workbench.plots.plate` draws a plate study (heat
maps with the arm's path, the input, the arm's coordinates, the constraint, "does moving
pay?").
"""
