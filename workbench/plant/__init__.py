"""The high-fidelity plants that stand in for the true process, and their convergence.

* :mod:`~workbench.plant.fem` — P1 finite elements of the PDE (11)-(13);
* :mod:`~workbench.plant.interface` — what every plant offers (:class:`PlantRun`, the
  base class :class:`Plant`);
* :mod:`~workbench.plant.plants` — :class:`FiniteElementPlant`, independent of the modal
  model, and :class:`ModalPlant`, the modal model itself as a plant;
* :mod:`~workbench.plant.convergence` — the open-loop convergence study of the two;
* :mod:`~workbench.plant.plate` — the heated plate's plant (issue 25): Q1 finite elements
  assembled from the bar's P1 matrices by Kronecker products, exact in time
  (:class:`PlateFiniteElementPlant`), and its record of a run (:class:`PlateRun`).
* :mod:`~workbench.plant.plate_convergence` — the plate's spillover study, the bar's
  study on the rectangle: the modal model against the Q1 plant on refining grids.

It imports :mod:`workbench.modal` and :mod:`workbench.core`.
"""

from workbench.plant.convergence import ConvergenceStudy, open_loop_study, sweep_inputs
from workbench.plant.interface import Plant, PlantRun
from workbench.plant.plants import (
    INTEGRATORS,
    MAX_NODES,
    MIN_NODES,
    FiniteElementPlant,
    ModalPlant,
)
from workbench.plant.plate import PlateFiniteElementPlant, PlateRun

__all__ = [
    "INTEGRATORS",
    "MAX_NODES",
    "MIN_NODES",
    "ConvergenceStudy",
    "FiniteElementPlant",
    "ModalPlant",
    "Plant",
    "PlantRun",
    "PlateFiniteElementPlant",
    "PlateRun",
    "open_loop_study",
    "sweep_inputs",
]
