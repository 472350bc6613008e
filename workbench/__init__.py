"""DMOC + modal MPC workbench for a reaction-diffusion bar with a moving actuator arm.

The modules follow the paper:

* :mod:`workbench.dmoc` — the actuator arm and its DMOC quadratic program (§II-A).
* :mod:`workbench.pde` — the reaction-diffusion PDE and its eigenpairs (§II-B).
* :mod:`workbench.galerkin` — its modal basis and exact discretization (§II-B, C).
* :mod:`workbench.plant` — an independent high-fidelity plant used as the truth.
* :mod:`workbench.mmpc` — modal MPC with slack-softened point-state constraints (§II-D).
* :mod:`workbench.observer`, :mod:`workbench.output_feedback` — point sensors, a modal
  Kalman filter and output feedback (the paper's future work).
* :mod:`workbench.scenario`, :mod:`workbench.policy` — the paper's study and the actuator
  activation policy (§III, eq. 30).
"""

from __future__ import annotations

import importlib
import sys
import types
from typing import TYPE_CHECKING

#: Where each public name lives. ``import workbench`` imports none of these modules
#: (nor CVXPY, SciPy or Matplotlib): a name's module is imported when the name is first
#: used (PEP 562), so ``python -m workbench --help`` and a refused option answer at once,
#: and the command line can prepare its process before the heavy imports.
_EXPORTS = {
    "Arm": "dmoc", "DMOCProblem": "dmoc", "TransferSolution": "dmoc", "build_dmoc": "dmoc",
    "InfeasibleError": "errors", "SolveError": "errors",
    "ModalModel": "galerkin", "ReactionDiffusion": "pde",
    "dynamics_constraints": "galerkin", "modal_model": "galerkin",
    "MMPCProblem": "mmpc", "MMPCSolution": "mmpc", "build_mmpc": "mmpc",
    "Observer": "observer", "build_observer": "observer",
    "FiniteElementPlant": "plant", "ModalPlant": "plant", "PlantRun": "plant",
    "simulate": "policy",
    "Scenario": "scenario", "load_scenario": "scenario", "paper_scenario": "scenario",
    "show": "show",
    "sweep": "sweep",
}  # fmt: skip

if TYPE_CHECKING:  # the same names, for type checkers and editors
    from .dmoc import Arm, DMOCProblem, TransferSolution, build_dmoc
    from .errors import InfeasibleError, SolveError
    from .galerkin import ModalModel, dynamics_constraints, modal_model
    from .mmpc import MMPCProblem, MMPCSolution, build_mmpc
    from .observer import Observer, build_observer
    from .pde import ReactionDiffusion
    from .plant import FiniteElementPlant, ModalPlant, PlantRun
    from .policy import simulate
    from .scenario import Scenario, load_scenario, paper_scenario
    from .show import show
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
    "show",
    "simulate",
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


class _Package(types.ModuleType):
    """The package, whose ``sweep`` is always the function :func:`workbench.sweep.sweep`.

    The submodule :mod:`workbench.sweep` has the same name, and importing a submodule
    sets the package's attribute of that name to the module. Before the package's names
    were lazy, ``__init__`` imported the function last, so it won; this property keeps
    it so, whichever module imports :mod:`workbench.sweep` first.
    """

    @property
    def sweep(self):
        from .sweep import sweep

        return sweep

    @sweep.setter
    def sweep(self, value) -> None:  # the import system's setattr: keep the function
        pass

    def __reduce__(self):
        # pickled by name, as dill pickles a plain module (a notebook's functions that
        # use ``wb`` are pickled with their globals, e.g. by otter and the grader)
        return importlib.import_module, (self.__name__,)


sys.modules[__name__].__class__ = _Package
