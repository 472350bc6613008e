"""The reaction-diffusion PDE and its modal model (§II-B and §II-C of the paper).

* :mod:`~workbench.modal.pde` — the PDE (11)-(13) and its eigenpairs, on the bar or on
  a :class:`Domain` such as the plate (``ReactionDiffusion(..., domain=Rectangle(...))``);
* :mod:`~workbench.modal.galerkin` — the modal basis, the actuator's input vector and the
  exact discretization (17)-(21): :class:`ModalModel`, :func:`modal_model`;
* :mod:`~workbench.modal.dynamics` — the readable modal dynamics constraints (29a)-(29b);
* :mod:`~workbench.modal.rectangle` — the heated plate (issue 25): :class:`Rectangle`, its
  separable eigenpairs built from the bar's, their order and nodal lines
  (:class:`NodalLine`), and the plate actuator's input vector.

It imports only :mod:`workbench.core`.
"""

from workbench.modal.dynamics import dynamics_constraints
from workbench.modal.galerkin import (
    ACTUATOR_SHAPES,
    MAX_EXPONENT,
    EigenspaceCutWarning,
    ModalModel,
    check_project_budget,
    modal_model,
    warn_eigenspace_cut,
    zoh_factor,
)
from workbench.modal.pde import BOUNDARIES, Domain, ReactionDiffusion
from workbench.modal.rectangle import PLATE_ACTUATORS, TIE_TOLERANCE, NodalLine, Rectangle

__all__ = [
    "ACTUATOR_SHAPES",
    "BOUNDARIES",
    "MAX_EXPONENT",
    "PLATE_ACTUATORS",
    "TIE_TOLERANCE",
    "Domain",
    "EigenspaceCutWarning",
    "ModalModel",
    "NodalLine",
    "ReactionDiffusion",
    "Rectangle",
    "check_project_budget",
    "dynamics_constraints",
    "modal_model",
    "warn_eigenspace_cut",
    "zoh_factor",
]
