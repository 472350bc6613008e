"""DMOC + modal MPC workbench for a reaction-diffusion bar with a moving actuator arm.

The subpackages follow the paper, in its order:

* :mod:`workbench.dmoc` — the actuator arm and its DMOC quadratic program (§II-A).
* :mod:`workbench.modal` — the reaction-diffusion PDE and its modal model (§II-B, C).
* :mod:`workbench.plant` — the high-fidelity plants used as the truth.
* :mod:`workbench.mpc` — modal MPC with slack-softened point-state constraints (§II-D).
* :mod:`workbench.loop` — the closed loop, point sensors, a modal Kalman filter and
  output feedback (the paper's future work).
* :mod:`workbench.scenario` — the study's inputs, from the paper or a TOML file.
* :mod:`workbench.policy` — the actuator activation policy (§III, eq. 30) and the study.
* :mod:`workbench.sweeps` — parameter sweeps of the study.
* :mod:`workbench.plots`, :mod:`workbench.report`, :mod:`workbench.panels` — figures,
  what ``reproduce`` writes, the notebooks' slider panels.
* :mod:`workbench.site`, :mod:`workbench.cli` — the course site and the command line.
* :mod:`workbench.reference` — independent textbook solutions, for tests and notebooks.
* :mod:`workbench.core` — under all of them: errors, argument checks, the paper's
  numbers, threads, outputs.

Each imports only from the layers below it (``docs/architecture.md``; the contract is
``[tool.importlinter]`` in ``pyproject.toml``).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

#: Where each public name lives. ``import workbench`` imports none of these modules
#: (nor CVXPY, SciPy or Matplotlib): a name's module is imported when the name is first
#: used (PEP 562), so ``python -m workbench --help`` and a refused option answer at once,
#: and the command line can prepare its process before the heavy imports.
_EXPORTS = {
    "Arm": "dmoc", "DMOCProblem": "dmoc", "TransferSolution": "dmoc", "build_dmoc": "dmoc",
    "InfeasibleError": "core.errors", "SolveError": "core.errors",
    "ModalModel": "modal", "ReactionDiffusion": "modal", "Rectangle": "modal",
    "dynamics_constraints": "modal", "modal_model": "modal",
    "MMPCProblem": "mpc", "MMPCSolution": "mpc", "build_mmpc": "mpc",
    "Observer": "loop", "build_observer": "loop",
    "FiniteElementPlant": "plant", "ModalPlant": "plant", "PlantRun": "plant",
    "PlateStudy": "policy", "simulate": "policy", "simulate_plate": "policy",
    "Scenario": "scenario", "load_scenario": "scenario", "paper_scenario": "scenario",
    "show": "core.show",
    "sweep": "sweeps",
}  # fmt: skip

if TYPE_CHECKING:  # the same names, for type checkers and editors
    from workbench.core.errors import InfeasibleError, SolveError
    from workbench.core.show import show
    from workbench.dmoc import Arm, DMOCProblem, TransferSolution, build_dmoc
    from workbench.loop import Observer, build_observer
    from workbench.modal import (
        ModalModel,
        ReactionDiffusion,
        Rectangle,
        dynamics_constraints,
        modal_model,
    )
    from workbench.mpc import MMPCProblem, MMPCSolution, build_mmpc
    from workbench.plant import FiniteElementPlant, ModalPlant, PlantRun
    from workbench.policy import PlateStudy, simulate, simulate_plate
    from workbench.scenario import Scenario, load_scenario, paper_scenario
    from workbench.sweeps import sweep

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
    "PlateStudy",
    "ReactionDiffusion",
    "Rectangle",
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
    "show",
    "simulate",
    "simulate_plate",
    "sweep",
]

__version__ = "0.1.0"


def __getattr__(name: str):
    """Import a public name's module (or a submodule, ``workbench.report``) on first use."""
    if name in _EXPORTS:
        value = getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
    else:
        try:
            value = importlib.import_module(f".{name}", __name__)
        except ModuleNotFoundError as err:
            if err.name != f"{__name__}.{name}":
                raise
            raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
