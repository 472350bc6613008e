"""The transfers, the actuator activation policy (30) and the paper's study (§III).

* :mod:`~workbench.policy.switching` — the DMOC transfer table, :class:`SwitchingPolicy`
  (30), :class:`Study` (every object a scenario builds) and :func:`simulate`;
* :mod:`~workbench.policy.plate` — the policy on the plate from its pieces (issue 25):
  candidate points (k, 2), the gantry's DMOC transfers (:func:`plate_transfer_table`),
  :class:`PlateStudy` and :func:`simulate_plate`;
* :mod:`~workbench.policy.nodes` — Remark 1 for the candidates: the unstable modes an
  actuator cannot steer there, the reason an infeasible candidate records, and
  :class:`NodalLineWarning`.

It imports every subpackage below it: :mod:`workbench.scenario`, :mod:`workbench.loop`,
:mod:`workbench.mpc`, :mod:`workbench.plant`, :mod:`workbench.dmoc`,
:mod:`workbench.modal` and :mod:`workbench.core`.
"""

from workbench.policy.nodes import NodalLineWarning, blind_modes, describe_blind
from workbench.policy.plate import (
    PlateStudy,
    check_candidates,
    plate_transfer_table,
    simulate_plate,
)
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
    "NodalLineWarning",
    "PlateStudy",
    "Study",
    "SwitchingPolicy",
    "TransferTable",
    "blind_modes",
    "check_candidates",
    "describe_blind",
    "plate_transfer_table",
    "simulate",
    "simulate_plate",
    "transfer_table",
]
