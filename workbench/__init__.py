"""DMOC + modal MPC workbench for a reaction-diffusion bar with a moving actuator arm.

The modules follow the paper:

* :mod:`workbench.dmoc` — the actuator arm and its DMOC quadratic program (§II-A).
* :mod:`workbench.galerkin` — the PDE, its modal basis and exact discretization (§II-B, C).
* :mod:`workbench.plant` — an independent high-fidelity plant used as the truth.
* :mod:`workbench.mmpc` — modal MPC with slack-softened point-state constraints (§II-D).
* :mod:`workbench.observer`, :mod:`workbench.output_feedback` — point sensors, a modal
  Kalman filter and output feedback (the paper's future work).
* :mod:`workbench.scenario`, :mod:`workbench.policy` — the paper's study and the actuator
  activation policy (§III, eq. 30).
"""

from .dmoc import Arm, DMOCProblem, TransferSolution, build_dmoc
from .errors import InfeasibleError, SolveError
from .galerkin import ModalModel, ReactionDiffusion, dynamics_constraints, modal_model
from .mmpc import MMPCProblem, MMPCSolution, build_mmpc
from .observer import Observer, build_observer
from .plant import FiniteElementPlant, ModalPlant, PlantRun
from .policy import simulate
from .scenario import Scenario, load_scenario, paper_scenario
from .sweep import sweep

__all__ = [
    "Arm",
    "DMOCProblem",
    "FiniteElementPlant",
    "InfeasibleError",
    "MMPCProblem",
    "MMPCSolution",
    "ModalModel",
    "ModalPlant",
    "Observer",
    "PlantRun",
    "ReactionDiffusion",
    "Scenario",
    "SolveError",
    "TransferSolution",
    "build_dmoc",
    "build_mmpc",
    "build_observer",
    "dynamics_constraints",
    "load_scenario",
    "modal_model",
    "paper_scenario",
    "simulate",
    "sweep",
]

__version__ = "0.1.0"
