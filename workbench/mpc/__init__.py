"""Modal MPC with slack-softened point-state constraints (§II-D of the paper).

* :mod:`~workbench.mpc.sparse` — the readable sparse MMPC (26), (28), (29a)-(29f);
* :mod:`~workbench.mpc.condensing`, :mod:`~workbench.mpc.condensed` — the condensed QP;
* :mod:`~workbench.mpc.fast` — the fast path (DAQP) and its KKT certificate;
* :mod:`~workbench.mpc.checks` — the checks of a solve's inputs and the hints of a failure;
* :mod:`~workbench.mpc.solution` — :class:`MMPCSolution`;
* :mod:`~workbench.mpc.problem` — :class:`MMPCProblem`, which solves and certifies;
* :mod:`~workbench.mpc.build` — :func:`build_mmpc`, which checks and builds it.

It imports :mod:`workbench.modal` and :mod:`workbench.core`.
"""

from workbench.mpc.build import (
    COST_MODES,
    DEFAULT_SLACK_QUADRATIC_WEIGHT,
    DEFAULT_SLACK_WEIGHT,
    FORMULATIONS,
    QP_SOLVERS,
    build_mmpc,
)
from workbench.mpc.problem import MMPCProblem, MMPCSettings
from workbench.mpc.solution import MMPCSolution
from workbench.mpc.sparse import SparseMMPC, sparse_mmpc, terminal_weights

__all__ = [
    "COST_MODES",
    "DEFAULT_SLACK_QUADRATIC_WEIGHT",
    "DEFAULT_SLACK_WEIGHT",
    "FORMULATIONS",
    "QP_SOLVERS",
    "MMPCProblem",
    "MMPCSettings",
    "MMPCSolution",
    "SparseMMPC",
    "build_mmpc",
    "sparse_mmpc",
    "terminal_weights",
]
