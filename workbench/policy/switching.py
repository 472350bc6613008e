r"""The actuator arm activation policy (paper §III, eq. 30) and the closed-loop study.

At a decision instant the arm rests at :math:`p_j`. For every prespecified position
:math:`p_i` the policy scores

.. math::

    J(p_i) = J_{mmpc}\big(x(\iota);\ q_0, q_1, \dots, q_{N_d}, p_i, \dots, p_i\big)
             + w\, J_{dmoc}(p_j \to p_i),
    \qquad p^* = \arg\min_{p_i} J(p_i),                                         \tag{30}

where the MPC (29a)–(29f) is solved with the input vectors :math:`\tilde B(q_k)` along
the DMOC trajectory :math:`p_j \to p_i` for the first :math:`N_d` samples and at
:math:`p_i` after that, and :math:`J_{dmoc}` is the control effort of that transfer
(10). Staying is the "transfer" :math:`p_j \to p_j`: holding the arm against its spring
for :math:`N_d` samples, which costs :math:`\tfrac12 (K p_j)^2 N_d h` and is tiny next to
a move. An infeasible candidate scores :math:`+\infty`.

If :math:`p^* \ne p_j`, the arm follows the committed DMOC trajectory; the MPC is
re-solved at every sample along it (step 3 of the algorithm) with the remaining
trajectory as its actuator path, and the next decision comes when the arm is at rest
at :math:`p^*` (step 4).

The weight :math:`w` (:attr:`~workbench.scenario.Scenario.transfer_weight`) is needed
because the paper adds the two costs as they are, and they have different units: the
MPC cost is in (state² + input²) units, the DMOC cost in force²·time.

:math:`J_{mmpc}` is the optimal value of the MPC, slack penalty included. Where a
candidate needs slack, the exact penalty :math:`\rho \sum \epsilon` dominates its
score (staying at 0.1 from the paper's start scores 7.6e5, 7.5e5 of it penalty), so
such decisions depend on :math:`\rho`: the policy then prefers the candidates that
keep the point constraint, which is what the penalty is for.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from workbench.core import validate as check
from workbench.core.threads import blas_threads
from workbench.dmoc.arm import Arm
from workbench.dmoc.build import build_dmoc
from workbench.loop.observer import Observer
from workbench.loop.output_feedback import OutputFeedback, backed_off_bounds, scenario_observer
from workbench.loop.run import History, Schedule, closed_loop, simulate_fixed
from workbench.modal.galerkin import ModalModel, modal_model
from workbench.mpc.build import build_mmpc
from workbench.mpc.problem import MMPCProblem
from workbench.plant.plants import FiniteElementPlant, ModalPlant
from workbench.policy.nodes import infeasible_reason
from workbench.scenario.definition import Scenario

POLICIES = ("switching", "fixed")


@dataclass(frozen=True)
class Candidate:
    """One candidate position scored at a decision instant.

    ``score`` is ``mpc_cost + transfer_weight * dmoc_cost``, or ``inf`` if the MPC
    along that transfer is infeasible; ``reason`` then says why (Remark 1: the
    candidate sits on a node, or on the plate a nodal line, of an unstable mode;
    :func:`~workbench.policy.nodes.infeasible_reason`), and is empty for a feasible
    candidate. ``position`` is a float on the bar, a point ``(q_1, q_2)`` on the plate.
    """

    position: float | tuple[float, float]
    mpc_cost: float
    dmoc_cost: float
    score: float
    status: str
    reason: str = ""

    @property
    def feasible(self) -> bool:
        return bool(np.isfinite(self.score))


@dataclass(frozen=True)
class Decision:
    """A decision of the policy (30): when, from where, every candidate, and the choice."""

    step: int
    time: float
    current: float | tuple[float, float]
    candidates: tuple[Candidate, ...]
    choice: float | tuple[float, float]

    @property
    def moves(self) -> bool:
        return self.choice != self.current


@dataclass(frozen=True)
class TransferTable:
    r"""DMOC transfers between every ordered pair of prespecified positions.

    ``trajectory[j][i]`` is :math:`q_0, \dots, q_{N_d}` from ``positions[j]`` to
    ``positions[i]`` (rest to rest), and ``cost[j, i]`` its :math:`J_{dmoc}`. On the
    plate (:func:`~workbench.policy.plate.plate_transfer_table`) the positions are
    points ``(q_1, q_2)`` and the trajectories have shape (N_d + 1, 2).
    """

    positions: tuple
    trajectory: tuple[tuple[np.ndarray, ...], ...]
    cost: np.ndarray

    def index(self, p) -> int:
        return self.positions.index(p)


def transfer_table(scenario: Scenario) -> TransferTable:
    """Solve DMOC for every ordered pair of ``scenario.positions``, re-using one DPP problem."""
    sc = scenario
    arm = Arm(mass=sc.arm_mass, damping=sc.arm_damping, stiffness=sc.arm_stiffness)
    p = sc.positions
    tr = build_dmoc(arm, start=p[0], end=p[0], steps=sc.dmoc_steps, dt=sc.dt, alpha=sc.alpha)
    m = len(p)
    cost = np.zeros((m, m))
    traj: list[list[np.ndarray]] = []
    for j in range(m):
        row = []
        for i in range(m):
            # i == j too: holding the arm against its spring at p_j is not free.
            sol = tr.solve(start=p[j], end=p[i])
            # The solver meets q_0 and q_N to round-off; keep the path inside the domain.
            row.append(np.clip(np.asarray(sol.q, dtype=float), 0.0, sc.length))
            cost[j, i] = sol.cost
        traj.append(row)
    return TransferTable(p, tuple(tuple(r) for r in traj), cost)


class SwitchingPolicy:
    r"""The actuator activation policy as a schedule for :func:`~workbench.loop.run.closed_loop`.

    Call it with ``(step, modal_state, previous_input)``; it returns the actuator path over the MPC
    horizon and records its :class:`Decision` objects in :attr:`decisions`. After a
    decision, :attr:`plan` holds the chosen candidate's MPC solution, which is exactly
    the problem the closed loop would solve next.

    With ``prune`` (the default) a decision skips the candidates that provably cannot
    win. Every term of a score is nonnegative (the MPC's cost is a sum of squares plus a
    nonnegative slack penalty; an infeasible candidate scores :math:`+\infty`), so a
    move :math:`p_j \to p_i` scores at least :math:`w J_{dmoc}(p_j \to p_i)`, and the
    arm moves only if a move scores strictly less than staying. So when

    .. math::

        J_{mmpc}(p_j) + w J_{dmoc}(p_j \to p_j) \le w \min_{i \ne j} J_{dmoc}(p_j \to p_i),

    the decision is "stay" whatever the moves' MPC costs are, and they are not solved;
    the :class:`Decision` then records the staying candidate only. Choices, plans and
    the whole run are those of the full scoring (``prune=False``; ``tests/test_report.py``
    checks it). The first decision is always scored in full, since the summary
    re-scores it for other weights. Once the state has decayed, every decision is of
    this kind, and a switching run costs little more than a fixed one.

    ``scenario`` is read for four numbers only: ``start_position``,
    ``decision_interval``, ``transfer_weight`` and ``dt``. A
    :class:`~workbench.scenario.Scenario` has them, and so has the plate's
    :class:`~workbench.policy.plate.PlateStudy`, whose positions are points
    ``(q_1, q_2)``: then the paths are (N, 2) and the table's trajectories (N_d + 1, 2).
    """

    def __init__(
        self,
        scenario: Scenario,
        mpc: MMPCProblem,
        table: TransferTable,
        fast: bool = False,
        prune: bool = True,
    ) -> None:
        self.scenario = scenario
        self.mpc = mpc
        self.fast = fast
        self.prune = bool(prune)
        self.table = table
        self.position = scenario.start_position
        self.decisions: list[Decision] = []
        self._route: np.ndarray | None = None  # committed trajectory during a transfer
        self._target = self.position
        self._route_step = 0
        self._rest_steps = 0
        #: The MPC solution of the current step, when a decision already computed it.
        self.plan = None

    def _path(self, route: np.ndarray, k: int = 0) -> np.ndarray:
        """Actuator positions over the horizon along ``route`` from its sample ``k`` on."""
        N = self.mpc.horizon
        rest = route[k:]
        if len(rest) >= N:
            return rest[:N].copy()
        return np.concatenate([rest, np.repeat(route[-1:], N - len(rest), axis=0)])

    def __call__(self, step: int, x: np.ndarray, u_prev: float) -> np.ndarray:
        self.plan = None
        if self._route is not None:
            self._route_step += 1
            if self._route_step < len(self._route) - 1:
                return self._path(self._route, self._route_step)
            self.position = self._target
            self._route, self._rest_steps = None, 0
        if self._rest_steps % self.scenario.decision_interval == 0:
            self._decide(step, x, u_prev)
        self._rest_steps += 1
        if self._route is not None:
            self._rest_steps = 0
            return self._path(self._route, 0)
        return self._stay()

    def _stay(self) -> np.ndarray:
        """The actuator held still at its position over the whole horizon."""
        if isinstance(self.position, tuple):  # a point of the plate
            return np.tile(np.array(self.position), (self.mpc.horizon, 1))
        return np.full(self.mpc.horizon, self.position)

    def _decide(self, step: int, x: np.ndarray, u_prev: float) -> None:
        tab, w = self.table, self.scenario.transfer_weight
        j = tab.index(self.position)
        stay = None  # the staying candidate's plan, once solved
        if self.prune and self.decisions:
            stay = self.mpc.solve(x, self._stay(), u_prev=u_prev, fast=self.fast)
            if self._stay_is_certain(step, stay, j):
                return
        candidates, plans = [], []
        for i, p in enumerate(tab.positions):
            if i == j and stay is not None:
                sol = stay
            else:
                path = self._stay() if i == j else self._path(tab.trajectory[j][i])
                sol = self.mpc.solve(x, path, u_prev=u_prev, fast=self.fast)
            dmoc = float(tab.cost[j, i])
            score = sol.cost + w * dmoc if sol.ok else np.inf
            reason = "" if sol.ok else infeasible_reason(self.mpc.model, p, sol)
            candidates.append(
                Candidate(p, float(sol.cost), dmoc, float(score), sol.status, reason)
            )
            plans.append(sol)
        scores = np.array([c.score for c in candidates])
        best = int(np.argmin(scores))
        if not scores[best] < scores[j]:  # ties, and an all-infeasible set, keep the arm still
            best = j
        choice = tab.positions[best]
        self.decisions.append(
            Decision(step, step * self.scenario.dt, self.position, tuple(candidates), choice)
        )
        # The chosen candidate's plan is this step's MPC solution: the closed loop re-uses
        # it (same state, same path, same previous input) instead of solving it again.
        self.plan = plans[best]
        if best != j:
            self._route, self._route_step = tab.trajectory[j][best], 0
            self._target = choice

    def _stay_is_certain(self, step: int, sol, j: int) -> bool:
        """Record a "stay" decision if no move can beat staying (see the class docstring).

        ``sol`` is the MPC plan of staying at position ``j``.
        """
        tab, w = self.table, self.scenario.transfer_weight
        moves = [tab.cost[j, i] for i in range(len(tab.positions)) if i != j]
        if not moves:
            return False
        stay = sol.cost + w * tab.cost[j, j]
        if not (sol.ok and stay <= w * min(moves)):
            return False
        c = Candidate(self.position, float(sol.cost), float(tab.cost[j, j]), stay, sol.status)
        self.decisions.append(
            Decision(step, step * self.scenario.dt, self.position, (c,), self.position)
        )
        self.plan = sol
        return True


@dataclass(frozen=True)
class Study:
    """The objects a scenario builds: model, MPC, plant and DMOC transfer table."""

    scenario: Scenario

    @cached_property
    def model(self) -> ModalModel:
        sc = self.scenario
        return modal_model(sc.pde, sc.n_modes, sc.dt)

    @cached_property
    def mpc(self) -> MMPCProblem:
        sc = self.scenario
        return build_mmpc(
            self.model,
            horizon=sc.horizon,
            Q=sc.Q,
            R=sc.R,
            u_bounds=sc.u_bounds,
            x_bounds=self.x_bounds,
            constraint_point=sc.constraint_point,
            slack_weight=sc.slack_weight,
            slack_quadratic_weight=sc.slack_quadratic_weight,
            du_weight=sc.du_weight,
            du_max=None if np.isinf(sc.du_max) else sc.du_max,
            cost_modes=sc.cost_modes,
            formulation=sc.mpc_formulation,
            solver=sc.mpc_solver,
        )

    @cached_property
    def observer(self) -> Observer | None:
        """The Kalman filter of output feedback, or None (full state: no sensors)."""
        return scenario_observer(self.scenario, self.model)

    @property
    def x_bounds(self) -> tuple[float, float]:
        """The point bounds the MPC enforces: the scenario's, backed off under output feedback."""
        sc = self.scenario
        return backed_off_bounds(sc.x_bounds, self.observer, sc.constraint_point, sc.backoff)

    def feedback(self) -> OutputFeedback | None:
        """A fresh sensing-and-estimation record for one run (None for full state)."""
        sc = self.scenario
        if self.observer is None:
            return None
        return OutputFeedback(
            self.observer, sc.measurement_noise, sc.noise_seed, sc.initial_estimate
        )

    @property
    def fast(self) -> bool:
        """Solve the condensed MPC directly, without CVXPY (see ``MMPCProblem.solve``)."""
        return self.scenario.mpc_formulation == "condensed"

    @cached_property
    def plant(self):
        sc = self.scenario
        if sc.plant == "modal":
            return ModalPlant(sc.pde, dt=sc.dt, n_modes=sc.plant_resolution)
        return FiniteElementPlant(sc.pde, dt=sc.dt, n_nodes=sc.plant_resolution)

    @cached_property
    def table(self) -> TransferTable:
        return transfer_table(self.scenario)

    def with_table(self, table: TransferTable) -> Study:
        """Use ``table`` as this study's DMOC transfer table (solved elsewhere: by another
        study of the same arm and positions, or by a worker process); returns ``self``."""
        if not isinstance(table, TransferTable):
            raise TypeError(f"table must be a TransferTable, got {type(table).__name__}")
        if tuple(table.positions) != tuple(self.scenario.positions):
            raise ValueError(
                f"table is for the positions {tuple(table.positions)}, the scenario has "
                f"{tuple(self.scenario.positions)}"
            )
        self.__dict__["table"] = table  # fills the cached_property
        return self


def simulate(
    scenario: Scenario,
    steps: int,
    policy: str | Schedule = "switching",
    plant=None,
    position: float | None = None,
    progress: bool = False,
    study: Study | None = None,
    prune: bool = True,
) -> History:
    """Run the paper's closed loop for ``steps`` samples.

    Parameters
    ----------
    scenario : Scenario
        The study; see :func:`~workbench.scenario.paper_scenario`.
    steps : int
        Number of samples (250 samples of h = 0.016 make the paper's 4 time units).
    policy : {"switching", "fixed"} or callable
        The activation policy (30), the actuator held at ``position``, or a policy of
        your own: a :data:`~workbench.loop.run.Schedule`, called as
        ``policy(step, x, u_prev)`` at every sample, that returns the actuator positions
        over the MPC horizon, shape ``(scenario.horizon,)``. Its attribute
        ``decisions``, if it has one, is recorded in the History at the end.
    plant : optional
        The high-fidelity plant; by default the scenario's.
    position : float, optional
        For ``policy="fixed"``: where the actuator stays (default: the start position).
    progress : bool
        Show a progress bar.
    study : Study, optional
        Pre-built objects for this scenario, re-used across calls (the sliders do this).
    prune : bool
        For ``policy="switching"``: skip the candidates that provably cannot win
        (:class:`SwitchingPolicy`); the run is the same either way.

    With ``scenario.sensors`` the loop runs output feedback
    (:mod:`workbench.loop.output_feedback`): the plant is read at the sensors, the MPC gets
    the Kalman filter's estimate, and the History records ``estimate`` and
    ``measurements``.
    """
    if not isinstance(scenario, Scenario):
        raise TypeError(
            f"scenario must be a Scenario (e.g. workbench.paper_scenario()), got {scenario!r}"
        )
    steps = check.integer_at_least("steps", steps, 1)
    if not callable(policy) and policy not in POLICIES:
        raise ValueError(f"policy must be one of {POLICIES} or a callable, got {policy!r}")
    if position is not None and policy != "fixed":
        raise ValueError("position is only used with policy='fixed'")
    study = study if study is not None else Study(scenario)
    if study.scenario != scenario:
        raise ValueError("study was built for a different scenario")
    with blas_threads():  # building the plant and the table: small dense work too
        plant = plant if plant is not None else study.plant
        table = study.table if policy == "switching" else None
    x0 = scenario.initial_condition
    if policy == "fixed":
        p = scenario.start_position if position is None else position
        return simulate_fixed(
            study.mpc,
            plant,
            x0,
            p,
            steps,
            progress=progress,
            fast=study.fast,
            feedback=study.feedback(),
        )
    if callable(policy):  # the user's policy
        schedule = policy
    else:
        schedule = SwitchingPolicy(scenario, study.mpc, table, fast=study.fast, prune=prune)
    return closed_loop(
        study.mpc,
        plant,
        x0,
        steps,
        schedule,
        progress=progress,
        decisions=lambda: tuple(getattr(schedule, "decisions", ())),
        fast=study.fast,
        feedback=study.feedback(),
    )
