"""The actuator arm and its DMOC transfer (§II-A of the paper).

* :mod:`~workbench.dmoc.arm` — the arm (1), a spring-mass-damper with one axis or d (a
  gantry, matrix M, C, K), and its scaled form;
* :mod:`~workbench.dmoc.integrator` — the variational integrator (5)-(8) and the energy;
* :mod:`~workbench.dmoc.scaling` — the units the QP is solved in;
* :mod:`~workbench.dmoc.qp` — the readable DMOC quadratic program (10a)-(10d);
* :mod:`~workbench.dmoc.problem` — :class:`DMOCProblem` and :class:`TransferSolution`;
* :mod:`~workbench.dmoc.build` — :func:`build_dmoc`, which checks and builds the problem.

It imports only :mod:`workbench.core`.
"""

from workbench.dmoc.arm import Arm
from workbench.dmoc.build import MAX_STEPS, build_dmoc
from workbench.dmoc.integrator import energy, integrate
from workbench.dmoc.problem import SOLVER, DMOCProblem, TransferSolution
from workbench.dmoc.scaling import Scales, transfer_scales

__all__ = [
    "MAX_STEPS",
    "SOLVER",
    "Arm",
    "DMOCProblem",
    "Scales",
    "TransferSolution",
    "build_dmoc",
    "energy",
    "integrate",
    "transfer_scales",
]
