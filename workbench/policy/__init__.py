"""The transfers, the actuator activation policy (30) and the paper's study (§III).

* :mod:`~workbench.policy.switching` — the DMOC transfer table, :class:`SwitchingPolicy`
  (30), :class:`Study` (every object a scenario builds) and :func:`simulate`.

It imports every subpackage below it: :mod:`workbench.scenario`, :mod:`workbench.loop`,
:mod:`workbench.mpc`, :mod:`workbench.plant`, :mod:`workbench.dmoc`,
:mod:`workbench.modal` and :mod:`workbench.core`.
"""

from workbench.policy.switching import (
    POLICIES,
    Candidate,
    Decision,
    Study,
    SwitchingPolicy,
    TransferTable,
    simulate,
    transfer_table,
)

__all__ = [
    "POLICIES",
    "Candidate",
    "Decision",
    "Study",
    "SwitchingPolicy",
    "TransferTable",
    "simulate",
    "transfer_table",
]
