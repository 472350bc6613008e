"""Figures. These functions only consume results; they hold no model code.

One submodule per part of the paper: :mod:`~workbench.plots.dmoc`,
:mod:`~workbench.plots.galerkin`, :mod:`~workbench.plots.mmpc` and
:mod:`~workbench.plots.study`.
"""
