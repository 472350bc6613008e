"""The paper's numbers, in one place: the defaults of the workbench refer to these.

Only what the paper states (its §II-A Fig. 2 and its §III study); the workbench's own
choices, where the paper gives no value, stay beside the field they set (see
``workbench.scenario.help``). Units: lengths in the bar's units (:math:`l = 1`), times in
its time units.
"""

from __future__ import annotations

#: Diffusivity :math:`\kappa` of the PDE (11), length²/time.
KAPPA = 0.15
#: Reaction rate :math:`\eta` of the PDE (11), 1/time.
ETA = 1.6631
#: Modes of the controller's model ("15 eigenfunctions").
N_MODES = 15
#: Sample time :math:`h` of DMOC and of the MPC, time units.
SAMPLE_TIME = 0.016
#: MPC horizon :math:`N`, samples.
HORIZON = 50
#: MPC weight on the squared :math:`L^2` norm of the profile.
STATE_WEIGHT = 100.0
#: MPC weight on :math:`u^2`.
INPUT_WEIGHT = 0.01
#: Hard input bounds (29c).
INPUT_BOUNDS = (-9.0, 9.0)
#: Point-state bounds (29d)-(29e).
STATE_BOUNDS = (-1.0, 2.0)
#: Where the point-state constraint acts, :math:`\zeta_c` (:math:`r_w = \delta(\zeta - 0.41)`).
CONSTRAINT_POINT = 0.41
#: The prespecified actuator positions :math:`p_j`.
POSITIONS = (0.1, 0.3, 0.5, 0.7, 0.9)
#: Where the arm starts, :math:`p_1`.
START_POSITION = 0.1
#: Steps :math:`N_d` of one DMOC transfer.
DMOC_STEPS = 25
