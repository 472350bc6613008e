"""The high-fidelity plants that stand in for the true process, and their convergence.

* :mod:`~workbench.plant.fem` — P1 finite elements of the PDE (11)-(13);
* :mod:`~workbench.plant.interface` — what every plant offers (:class:`PlantRun`, the
  base class :class:`Plant`);
* :mod:`~workbench.plant.plants` — :class:`FiniteElementPlant`, independent of the modal
  model, and :class:`ModalPlant`, the modal model itself as a plant;
* :mod:`~workbench.plant.convergence` — the open-loop convergence study of the two.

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

__all__ = [
    "INTEGRATORS",
    "MAX_NODES",
    "MIN_NODES",
    "ConvergenceStudy",
    "FiniteElementPlant",
    "ModalPlant",
    "Plant",
    "PlantRun",
    "open_loop_study",
    "sweep_inputs",
]
