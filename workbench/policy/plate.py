r"""The policy (30) on the plate: candidate points of the plane and a gantry's transfers.

The bar's :class:`~workbench.policy.switching.SwitchingPolicy` and
:func:`~workbench.loop.run.closed_loop` run unchanged; this module gives them the
plate's pieces directly, without a :class:`~workbench.scenario.Scenario` (which is the
bar's):

* :func:`plate_transfer_table` — the DMOC transfers (10a)-(10d) in vector form of an
  arm with two axes (a gantry, :meth:`~workbench.dmoc.arm.Arm.gantry`, or any
  symmetric positive definite :math:`M, C, K`) between every ordered pair of candidate
  points :math:`p_i \in \mathbb{R}^2`; :math:`J_{dmoc} = \sum_k h\,\tfrac12
  \|u_{k+\alpha}\|^2`, for a diagonal gantry the sum of its axes' 1-D costs;
* :class:`PlateStudy` — an MPC on the plate (:func:`~workbench.mpc.build_mmpc` of a
  model on a :class:`~workbench.modal.rectangle.Rectangle`), the arm, the candidates
  (k, 2), the start and the weights; it checks them, warns for every candidate on a
  nodal line of an unstable mode (Remark 1,
  :func:`~workbench.policy.nodes.warn_blind_candidates`) and reports each candidate's
  controllability of the unstable modes, as the bar's report does;
* :func:`simulate_plate` — the closed loop of the policy (30), or of a fixed actuator,
  on a plate plant (:class:`~workbench.plant.plate.PlateFiniteElementPlant` or a
  :class:`~workbench.plant.plants.ModalPlant` of the plate's PDE).

The score of candidate :math:`p_i` from the rest point :math:`p_j` is the bar's,

.. math::

    J(p_i) = J_{mmpc}\big(x(\iota);\ q_0, \dots, q_{N_d}, p_i, \dots, p_i\big)
        + w\, J_{dmoc}(p_j \to p_i), \qquad q_k \in \mathbb{R}^2,

with the MPC solved along the gantry's DMOC path, an (N, 2) array of points.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from workbench.core import validate as check
from workbench.core.errors import ArgumentTypeError
from workbench.core.threads import blas_threads
from workbench.dmoc.arm import Arm
from workbench.dmoc.build import MAX_STEPS as MAX_DMOC_STEPS
from workbench.dmoc.build import build_dmoc
from workbench.loop.observer import gramian_scan
from workbench.loop.run import History, closed_loop, simulate_fixed
from workbench.modal.rectangle import Rectangle
from workbench.mpc.problem import MMPCProblem
from workbench.policy.nodes import blind_modes, warn_blind_candidates
from workbench.policy.switching import POLICIES, SwitchingPolicy, TransferTable
from workbench.scenario.definition import DEFAULT_TRANSFER_WEIGHT
from workbench.scenario.ranges import MAX_DECISION_INTERVAL, MAX_POSITIONS


def check_candidates(plate: Rectangle, positions) -> tuple[tuple[float, float], ...]:
    """Candidate points as a tuple of distinct ``(q_1, q_2)`` in the plate.

    Raises a ValueError naming ``positions`` for another shape than (k, 2), k >= 1, a
    point outside the plate or a repeated point.
    """
    if isinstance(positions, str | bytes):
        raise ArgumentTypeError(f"positions must be points (k, 2) of the plate, got {positions!r}")
    arr = np.asarray(positions)
    if arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] < 1:
        raise ValueError(
            f"positions must be an array of k >= 1 points of shape (k, 2), got shape {arr.shape}"
        )
    if arr.shape[0] > MAX_POSITIONS:
        raise ValueError(f"positions must hold at most {MAX_POSITIONS} points, got {arr.shape[0]}")
    arr = plate.check_position("positions", arr)
    points = tuple((float(a), float(b)) for a, b in arr)
    if len(set(points)) != len(points):
        raise ValueError(f"positions must be distinct points, got repeats in {points}")
    return points


def plate_transfer_table(
    arm: Arm, positions, steps: int, dt: float, alpha: float = 0.5, plate: Rectangle | None = None
) -> TransferTable:
    r"""Solve the gantry's DMOC for every ordered pair of candidate points (k, 2).

    One DPP problem (:func:`~workbench.dmoc.build.build_dmoc` in vector form) is re-used
    for all :math:`k^2` transfers, rest to rest; staying :math:`p_j \to p_j` is holding
    the arm against its springs. With ``plate`` the paths are clipped to it (the solver
    meets :math:`q_0` and :math:`q_{N_d}` to round-off). Returns a
    :class:`~workbench.policy.switching.TransferTable` whose positions are the points as
    tuples and whose trajectories have shape (N_d + 1, 2).
    """
    if not isinstance(arm, Arm) or arm.axes != 2:
        raise ValueError(
            f"arm must be an Arm with two axes (e.g. Arm.gantry(mass=[m1, m2])), got {arm!r}"
        )
    if plate is not None:
        points = check_candidates(plate, positions)
    else:
        arr = check.array("positions", positions, np.shape(positions))
        if arr.ndim != 2 or arr.shape[1] != 2:
            raise ValueError(f"positions must have shape (k, 2), got shape {arr.shape}")
        points = tuple((float(a), float(b)) for a, b in arr)
    P = np.array(points)
    tr = build_dmoc(arm, start=P[0], end=P[0], steps=steps, dt=dt, alpha=alpha)
    m = len(points)
    cost = np.zeros((m, m))
    traj = []
    high = None if plate is None else np.array(plate.lengths)
    for j in range(m):
        row = []
        for i in range(m):
            sol = tr.solve(start=P[j], end=P[i])
            q = np.asarray(sol.q, dtype=float)
            row.append(q if high is None else np.clip(q, 0.0, high))
            cost[j, i] = sol.cost
        traj.append(tuple(row))
    return TransferTable(points, tuple(traj), cost)


@dataclass(frozen=True)
class PlateStudy:
    r"""The policy (30) on the plate, from its pieces.

    Parameters
    ----------
    mpc : MMPCProblem
        The MPC (:func:`~workbench.mpc.build_mmpc`) of a model whose PDE lies on a
        :class:`~workbench.modal.rectangle.Rectangle`, with a constraint point (2,).
    arm : Arm
        The arm that carries the actuator, with two axes (a gantry).
    positions : array_like, shape (k, 2)
        The candidate points :math:`p_1, \dots, p_k` of the plate, distinct.
    start_position : array_like, shape (2,)
        Where the arm starts; one of ``positions``.
    dmoc_steps : int
        Samples :math:`N_d` of a transfer, in [2, 5000]; it lasts :math:`N_d h`.
    alpha : float
        DMOC quadrature parameter :math:`\alpha \in [0, 1]`.
    transfer_weight : float
        Weight :math:`w \ge 0` of :math:`J_{dmoc}` in the score (30).
    decision_interval : int
        Samples between decisions while the arm rests, >= 1.

    Candidates on a node line of an unstable mode get a
    :class:`~workbench.policy.nodes.NodalLineWarning` when the study is made; their
    texts are kept in :attr:`warnings`.
    """

    mpc: MMPCProblem
    arm: Arm
    positions: tuple
    start_position: tuple
    dmoc_steps: int = 25
    alpha: float = 0.5
    transfer_weight: float = DEFAULT_TRANSFER_WEIGHT
    decision_interval: int = 1
    warnings: tuple[str, ...] = field(default=(), init=False, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.mpc, MMPCProblem):
            raise ArgumentTypeError(
                f"mpc must be an MMPCProblem (workbench.build_mmpc), got {type(self.mpc).__name__}"
            )
        plate = self.mpc.model.pde.domain
        if not isinstance(plate, Rectangle):
            raise ValueError(
                "mpc must be built on a model of the plate (ReactionDiffusion(..., "
                f"domain=Rectangle(...))), got a model on {plate or 'the bar'}"
            )
        if self.mpc.constraint_point is None:
            raise ValueError("mpc must have a constraint_point: the loop records x(zeta_c)")
        if not isinstance(self.arm, Arm) or self.arm.axes != 2:
            raise ValueError(
                "arm must be an Arm with two axes (e.g. Arm.gantry(mass=[m1, m2])), "
                f"got {self.arm!r}"
            )
        points = check_candidates(plate, self.positions)
        start = plate.check_position("start_position", self.start_position)
        if start.shape != (2,):
            raise ValueError(f"start_position must be one point (2,), got shape {start.shape}")
        start = (float(start[0]), float(start[1]))
        if start not in points:
            raise ValueError(f"start_position must be one of positions {points}, got {start}")
        object.__setattr__(self, "positions", points)
        object.__setattr__(self, "start_position", start)
        check.integer_in_range("dmoc_steps", self.dmoc_steps, 2, MAX_DMOC_STEPS)
        check.in_interval("alpha", self.alpha, 0.0, 1.0)
        w = check.finite("transfer_weight", self.transfer_weight)
        if w < 0.0:
            raise ValueError(f"transfer_weight must be >= 0, got {self.transfer_weight!r}")
        check.integer_in_range(
            "decision_interval", self.decision_interval, 1, MAX_DECISION_INTERVAL
        )
        object.__setattr__(self, "warnings", tuple(warn_blind_candidates(self.model, points)))

    @property
    def model(self):
        """The MPC's modal model on the plate."""
        return self.mpc.model

    @property
    def plate(self) -> Rectangle:
        return self.mpc.model.pde.domain

    @property
    def dt(self) -> float:
        """The sample time :math:`h` (the policy reads it for the decision times)."""
        return self.mpc.model.dt

    @property
    def fast(self) -> bool:
        """Solve the condensed MPC directly, without CVXPY (see ``MMPCProblem.solve``)."""
        return self.mpc.formulation == "condensed"

    @cached_property
    def table(self) -> TransferTable:
        """The gantry's DMOC transfers between every ordered pair of candidates."""
        with blas_threads():
            return plate_transfer_table(
                self.arm, self.positions, self.dmoc_steps, self.dt, self.alpha, self.plate
            )

    def policy(self, prune: bool = True) -> SwitchingPolicy:
        """A fresh :class:`~workbench.policy.switching.SwitchingPolicy` for one run."""
        return SwitchingPolicy(self, self.mpc, self.table, fast=self.fast, prune=prune)

    def unstable_nodes(self, x0_profile: Callable | None = None) -> list[dict]:
        r"""Candidates on a nodal line of an unstable mode (Remark 1), as the bar's report.

        One row per candidate :math:`p` and unstable mode :math:`(j, k)` with
        :math:`B_{jk}(p) = 0`: ``position``, ``mode`` (its index in the model),
        ``indices`` :math:`(j, k)`, ``lines`` (the
        :class:`~workbench.modal.rectangle.NodalLine` through :math:`p`) and, with an
        initial profile ``f(zeta_1, zeta_2)``, ``content``: its coordinate in that
        mode relative to its norm.
        """
        model = self.model
        jk = model.pde.wavenumbers(model.n_modes)
        lines = self.plate.nodal_lines(model.n_modes)
        x0 = None if x0_profile is None else model.project(x0_profile)
        scale = 1.0 if x0 is None else (float(np.linalg.norm(x0)) or 1.0)
        rows = []
        for p in self.positions:
            for n in blind_modes(model, p):
                on = tuple(ln for ln in lines[n] if abs(p[ln.axis - 1] - ln.position) <= 1e-12)
                row = {
                    "position": p,
                    "mode": int(n),
                    "indices": (int(jk[n, 0]), int(jk[n, 1])),
                    "lines": on,
                }
                if x0 is not None:
                    row["content"] = float(x0[n] / scale)
                rows.append(row)
        return rows

    def controllability(self, steps: int | None = None) -> np.ndarray:
        r"""Smallest eigenvalue of the unstable modes' controllability Gramian, per candidate.

        :func:`~workbench.loop.observer.gramian_scan` over ``steps`` samples (default the
        MPC horizon), one value per candidate, shape (k,): zero where the actuator sits
        on a nodal line of an unstable mode (Remark 1), as on the bar.
        """
        steps = self.mpc.horizon if steps is None else steps
        return gramian_scan(self.model, np.array(self.positions), steps)[1]


def simulate_plate(
    study: PlateStudy,
    plant,
    x0_profile: Callable,
    steps: int,
    policy: str = "switching",
    position=None,
    progress: bool = False,
    prune: bool = True,
    feedback=None,
) -> History:
    """Run the closed loop on the plate for ``steps`` samples.

    Parameters
    ----------
    study : PlateStudy
        The MPC, the arm, the candidates and the weights.
    plant : PlateFiniteElementPlant or ModalPlant
        The plate plant, on the study's rectangle.
    x0_profile : callable
        The initial profile ``f(zeta_1, zeta_2)``.
    steps : int
        Number of samples.
    policy : {"switching", "fixed"}
        The policy (30), or the actuator held at ``position``.
    position : array_like (2,), optional
        For ``policy="fixed"``: where the actuator stays (default: the start).
    progress : bool
        Show a progress bar.
    prune : bool
        Skip the candidates that provably cannot win (the run is the same either way).
    feedback : OutputFeedback, optional
        Output feedback (:class:`~workbench.loop.output_feedback.OutputFeedback`, a
        fresh one per run, of an observer built on ``study.model`` with sensors at points
        of the plate): the plant is read at the sensors and the MPC and the policy get
        the Kalman filter's estimate; the History records ``estimate`` and
        ``measurements``. None (default): full state.

    Returns
    -------
    History
        With ``position`` of shape (T, 2) and, for the policy, its decisions.
    """
    if not isinstance(study, PlateStudy):
        raise ArgumentTypeError(f"study must be a PlateStudy, got {type(study).__name__}")
    steps = check.integer_at_least("steps", steps, 1)
    if policy not in POLICIES:
        raise ValueError(f"policy must be one of {POLICIES}, got {policy!r}")
    if position is not None and policy != "fixed":
        raise ValueError("position is only used with policy='fixed'")
    if policy == "fixed":
        p = study.start_position if position is None else position
        return simulate_fixed(
            study.mpc,
            plant,
            x0_profile,
            p,
            steps,
            progress=progress,
            fast=study.fast,
            feedback=feedback,
        )
    schedule = study.policy(prune=prune)
    return closed_loop(
        study.mpc,
        plant,
        x0_profile,
        steps,
        schedule,
        progress=progress,
        decisions=lambda: tuple(schedule.decisions),
        fast=study.fast,
        feedback=feedback,
    )


__all__ = ["PlateStudy", "check_candidates", "plate_transfer_table", "simulate_plate"]
