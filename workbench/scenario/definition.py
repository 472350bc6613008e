r"""Every number of the paper's simulation study (§III) in one frozen dataclass.

:func:`paper_scenario` returns the study as printed, with the readings of
``docs/readings.md`` where the paper is silent or garbled:

* the five prespecified positions 0.1, 0.3, 0.5, 0.7, 0.9 (the printed
  "p_j = [0 1 0.3 0.5 0.7 0.9]"), the arm starting at p_1 = 0.1;
* one sample time h = 0.016 for DMOC and for the MPC, so that the MPC is solved "at
  each time instance of the actuator arm movement"; a transfer takes N_d h = 0.4 and
  the horizon N = 50 spans 0.8;
* the arm of Fig. 2 with L = 10 (M = 10 L², K = 2 L, C = 10⁻³ L), since §III gives none;
* a transfer-cost weight w in (30), because J_mmpc and J_dmoc have different units.

Variants come from :func:`dataclasses.replace`, and a scenario round-trips through a
TOML file (:meth:`Scenario.to_toml`, :func:`workbench.scenario.toml.load_scenario`), so
that an assignment can ship its own. The range of every number is in
:mod:`workbench.scenario.ranges`.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from workbench.core import paper
from workbench.core import validate as check
from workbench.core.errors import ArgumentTypeError
from workbench.core.outputs import atomic_write_text
from workbench.dmoc.build import MAX_STEPS as MAX_DMOC_STEPS
from workbench.loop.observer import DEFAULT_PROCESS_NOISE
from workbench.modal.pde import ReactionDiffusion
from workbench.mpc.build import (
    DEFAULT_SLACK_QUADRATIC_WEIGHT,
    DEFAULT_SLACK_WEIGHT,
    FORMULATIONS,
    QP_SOLVERS,
)
from workbench.scenario.ranges import (
    MAX_DECISION_INTERVAL,
    MAX_HORIZON,
    MAX_NOISE_SEED,
    MAX_POSITIONS,
    MAX_SENSORS,
    check_plant_resolution,
    check_products,
    check_ranges,
)

INITIAL_PROFILES = ("sine", "cosine", "gaussian")
INITIAL_ESTIMATES = ("zero", "exact")
PLANTS = ("finite_element", "modal")

#: Default weight of the transfer cost in (30); see :attr:`Scenario.transfer_weight`.
DEFAULT_TRANSFER_WEIGHT = 1e-5


# -- which fields feed which built object ------------------------------------------------
# Groups of fields, by the part of the study that reads them.
PDE_FIELDS = {"kappa", "eta", "length", "boundary"}
MPC_SETTINGS_FIELDS = {
    "horizon",
    "Q",
    "R",
    "u_bounds",
    "x_bounds",
    "constraint_point",
    "slack_weight",
    "slack_quadratic_weight",
    "du_weight",
    "du_max",
    "cost_modes",
    "mpc_formulation",
    "mpc_solver",
}
POLICY_FIELDS = {"positions", "start_position", "transfer_weight", "decision_interval"}
INITIAL_FIELDS = {"initial_profile", "initial_amplitude", "initial_wavenumber", "initial_center"}
ARM_FIELDS = {"arm_mass", "arm_damping", "arm_stiffness", "dmoc_steps", "alpha"}
PLANT_FIELDS = {"plant", "plant_resolution"}

#: For each object a :class:`~workbench.policy.Study` builds (the modal model, the MPC,
#: the plant, the DMOC transfer table, the observer), the scenario fields it does not
#: depend on: the sweep's cache and the panels share an object across scenarios that
#: differ only there. The observer is the model's with the sensors and their noise.
IGNORED_BY = {
    "model": MPC_SETTINGS_FIELDS | POLICY_FIELDS | INITIAL_FIELDS | ARM_FIELDS | PLANT_FIELDS,
    "mpc": POLICY_FIELDS | INITIAL_FIELDS | ARM_FIELDS | PLANT_FIELDS,
    "plant": {"n_modes"} | MPC_SETTINGS_FIELDS | POLICY_FIELDS | INITIAL_FIELDS | ARM_FIELDS,
    "table": (PDE_FIELDS - {"length"})
    | {"n_modes", "start_position", "transfer_weight", "decision_interval"}
    | MPC_SETTINGS_FIELDS
    | INITIAL_FIELDS
    | PLANT_FIELDS,
    "observer": MPC_SETTINGS_FIELDS | POLICY_FIELDS | INITIAL_FIELDS | ARM_FIELDS | PLANT_FIELDS,
}

#: Fields that only the activation policy's scores (30) read: no built object depends on
#: them.
SCORE_FIELDS = frozenset({"transfer_weight"})
assert all(SCORE_FIELDS <= ignored for ignored in IGNORED_BY.values())  # noqa: S101


@dataclass(frozen=True)
class Scenario:
    r"""The paper's simulation study, every number in one place.

    Units: lengths in the bar's length unit (the bar is :math:`[0, l]`), times in the
    PDE's time unit, the arm in consistent mechanical units (mass, force·time/length,
    force/length).

    Every numeric field has a documented range (:mod:`workbench.scenario.ranges`),
    checked on construction with an error that names the field:
    :data:`~workbench.scenario.ranges.FIELD_LIMITS` and
    :data:`~workbench.scenario.ranges.FIELD_MINIMA` for the real fields,
    :data:`~workbench.scenario.ranges.MAX_POSITIONS` and
    :data:`~workbench.scenario.ranges.MAX_SENSORS` for the lists, an upper bound for each
    integer; and each product of fields that feeds a solver (:meth:`products`) is at most
    :data:`~workbench.scenario.ranges.MAX_PRODUCT`.

    Attributes
    ----------
    kappa, eta, length, boundary
        The PDE (11): diffusivity :math:`\kappa`, reaction rate :math:`\eta`, length
        :math:`l`, boundary conditions (13).
    n_modes : int
        Modes in the controller's model ("15 eigenfunctions").
    dt : float
        Sample time h of the MPC and of DMOC.
    horizon : int
        MPC horizon N.
    Q, R : float
        MPC weights on :math:`\|x\|_{L^2}^2` and on :math:`u^2`.
    u_bounds, x_bounds : (float, float)
        Hard input bounds (29c) and the point-state bounds (29d)–(29e). Both sides
        finite: an infinite side would silently drop a constraint of the study.
    constraint_point : float
        :math:`\zeta_c` of the point-state constraint :math:`r_w = \delta(\zeta - \zeta_c)`.
    slack_weight : float
        Weight :math:`\rho` of the linear (exact) part of the slack penalty; see
        :func:`~workbench.mpc.build_mmpc`.
    slack_quadratic_weight : float
        Weight :math:`\sigma` of the quadratic part, the paper's
        :math:`\epsilon^T Q \epsilon` (26).
    du_weight : float
        Weight P on :math:`\Delta u` in (25).
    du_max : float
        Limit on :math:`|\Delta u|` in (26); ``inf`` for none.
    cost_modes : {"all", "slow"}
        Full modal cost, or the paper's (28) cost on the slow modes only.
    positions : tuple of float
        The prespecified actuator positions :math:`p_1, \dots, p_{m_a}`.
    start_position : float
        Where the arm starts; one of ``positions``.
    initial_profile : {"sine", "cosine", "gaussian"}
        Shape of :math:`x(\zeta, 0)`: ``sine`` is
        :math:`a \sin(k\pi\zeta/l)`, ``cosine`` is :math:`a\cos(k\pi\zeta/l)`, ``gaussian`` is
        :math:`a\exp(-(\zeta - c)^2 / (2 s^2))` with :math:`s = l / (4k)`.
    initial_amplitude, initial_wavenumber, initial_center : float
        The a, k and c of the initial profile. The paper's :math:`\sin(\pi\zeta)` is the default.
    arm_mass, arm_damping, arm_stiffness : float
        The arm (2): M, C, K. Default: Fig. 2's scaled arm with L = 10.
    dmoc_steps : int
        Steps N_d of a DMOC transfer.
    alpha : float
        DMOC quadrature parameter :math:`\alpha \in [0, 1]`.
    transfer_weight : float
        Weight w of :math:`J_{dmoc}` in the decision (30),
        :math:`p^* = \arg\min_i J_{mmpc}(p_i) + w\,J_{dmoc}(p_j \to p_i)`.
        The default 1e-5: a neighbour transfer of the Fig. 2 arm (0.2 in 0.4 time units)
        costs :math:`J_{dmoc}` = 3.75e6 and the longest (0.8) 6.0e7, so
        :math:`w J_{dmoc}` is 37.5 to 600, against a best MPC cost of about 780 at the
        paper's first decision. A move must then save about 5 % (short) to 80 % (long)
        of the predicted regulation cost to be worth making. The summary of the main
        job shows where the first decision goes for w from 0 to 1e-2.
    decision_interval : int
        Samples between decisions while the arm is at rest (1: decide at every sample).
    mpc_formulation : {"condensed", "sparse"}
        The MPC formulation used in the closed loop. ``"condensed"`` (states eliminated)
        is solved directly by ``mpc_solver`` without CVXPY's overhead (``fast=True``);
        both give the same plan to solver tolerance (``tests/test_mpc.py``).
    mpc_solver : str
        QP solver of the closed-loop MPC.
    plant : {"finite_element", "modal"}
        The high-fidelity plant: P1 finite elements, or a many-mode modal model.
    plant_resolution : int
        Nodes of the finite-element plant, or modes of the modal plant.
    sensors : tuple of float
        Point sensor positions :math:`\zeta_j` for output feedback
        (:mod:`workbench.loop.observer`). Empty, the default, is full-state feedback as in the
        paper; otherwise the plant is read at the sensors and the MPC gets the Kalman
        filter's estimate.
    measurement_noise : float
        Standard deviation :math:`\sigma_v` of each reading, in state units; applied to
        the readings and assumed by the filter.
    process_noise : float
        Standard deviation :math:`\sigma_w` of the noise on each modal coordinate per
        sample that the filter assumes (:data:`~workbench.loop.observer.DEFAULT_PROCESS_NOISE`);
        the plant is not disturbed.
    noise_seed : int
        Seed of the measurement noise: the same seed gives a bit-identical run.
    initial_estimate : {"zero", "exact"}
        The filter's prior :math:`\hat x(0|-1)`: zero (nothing known), or the plant's
        true modal state (for checks).
    backoff : float
        k of the back-off: with sensors, the MPC's point bounds become
        :math:`x^{min} + k\sigma_c \le x(\zeta_c) \le x^{max} - k\sigma_c`,
        :math:`\sigma_c` the filter's standard deviation of :math:`\hat x(\zeta_c)`.
    """

    kappa: float = paper.KAPPA
    eta: float = paper.ETA
    length: float = 1.0
    boundary: str = "neumann"
    n_modes: int = paper.N_MODES
    dt: float = paper.SAMPLE_TIME
    horizon: int = paper.HORIZON
    Q: float = paper.STATE_WEIGHT
    R: float = paper.INPUT_WEIGHT
    u_bounds: tuple[float, float] = paper.INPUT_BOUNDS
    x_bounds: tuple[float, float] = paper.STATE_BOUNDS
    constraint_point: float = paper.CONSTRAINT_POINT
    slack_weight: float = DEFAULT_SLACK_WEIGHT
    slack_quadratic_weight: float = DEFAULT_SLACK_QUADRATIC_WEIGHT
    du_weight: float = 0.0
    du_max: float = math.inf
    cost_modes: str = "all"
    positions: tuple[float, ...] = paper.POSITIONS
    start_position: float = paper.START_POSITION
    initial_profile: str = "sine"
    initial_amplitude: float = 1.0
    initial_wavenumber: float = 1.0
    initial_center: float = 0.5
    arm_mass: float = 1000.0
    arm_damping: float = 0.01
    arm_stiffness: float = 20.0
    dmoc_steps: int = paper.DMOC_STEPS
    alpha: float = 0.5
    transfer_weight: float = DEFAULT_TRANSFER_WEIGHT
    decision_interval: int = 1
    mpc_formulation: str = "condensed"
    mpc_solver: str = "DAQP"
    plant: str = "finite_element"
    plant_resolution: int = 401
    sensors: tuple[float, ...] = ()
    measurement_noise: float = 0.0
    process_noise: float = DEFAULT_PROCESS_NOISE
    noise_seed: int = 0
    initial_estimate: str = "zero"
    backoff: float = 0.0

    def _in_domain(self, name: str, value: float) -> float:
        """``value`` checked to lie in the domain [0, length]; an error names both fields."""
        v = check.finite(name, value)
        if not 0.0 <= v <= self.length:
            raise ValueError(
                f"{name} must lie in the domain [0, length] = [0, {self.length:g}], "
                f"got {value!r}; change {name} or length"
            )
        return v

    def __post_init__(self) -> None:
        # Every field is checked for type, finiteness and range before anything is built;
        # a bool or a string where a number is meant is refused, never converted.
        for name in ("u_bounds", "x_bounds", "positions", "sensors"):
            value = getattr(self, name)
            if isinstance(value, str | bytes) or not isinstance(value, Sequence | np.ndarray):
                raise ArgumentTypeError(
                    f"{name} must be a sequence of numbers, got {type(value).__name__} {value!r}"
                )
            # Normalize to tuples of floats so that the dataclass stays hashable.
            object.__setattr__(self, name, tuple(check.real(name, v) for v in value))
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(f.default, float):
                object.__setattr__(self, f.name, check.real(f.name, value))
        ReactionDiffusion(self.kappa, self.eta, self.length, self.boundary)  # validates them
        check.integer_at_least("n_modes", self.n_modes, 1)
        check.positive("dt", self.dt)
        check.integer_in_range("horizon", self.horizon, 1, MAX_HORIZON)
        check.nonnegative("Q", self.Q)
        check.positive("R", self.R)
        # Hard bounds: both sides finite; (inf, inf) would silently mean "no bound".
        check.bounds("u_bounds", self.u_bounds, allow_none=False, allow_open=False)
        check.bounds("x_bounds", self.x_bounds, allow_none=False, allow_open=False)
        self._in_domain("constraint_point", self.constraint_point)
        check.positive_or_inf("slack_weight", self.slack_weight, "a hard constraint")
        check.nonnegative("slack_quadratic_weight", self.slack_quadratic_weight)
        check.nonnegative("du_weight", self.du_weight)
        check.positive_or_inf("du_max", self.du_max, "no limit")
        check.one_of("cost_modes", self.cost_modes, ("all", "slow"))
        self._check_positions()
        check.one_of("initial_profile", self.initial_profile, INITIAL_PROFILES)
        check.finite("initial_amplitude", self.initial_amplitude)
        check.positive("initial_wavenumber", self.initial_wavenumber)
        self._in_domain("initial_center", self.initial_center)
        check.positive("arm_mass", self.arm_mass)
        check.nonnegative("arm_damping", self.arm_damping)
        check.nonnegative("arm_stiffness", self.arm_stiffness)
        check.integer_in_range("dmoc_steps", self.dmoc_steps, 2, MAX_DMOC_STEPS)
        check.in_interval("alpha", self.alpha, 0.0, 1.0)
        check.nonnegative("transfer_weight", self.transfer_weight)
        check.integer_in_range(
            "decision_interval", self.decision_interval, 1, MAX_DECISION_INTERVAL
        )
        check.one_of("mpc_formulation", self.mpc_formulation, FORMULATIONS)
        if not isinstance(self.mpc_solver, str) or self.mpc_solver.upper() not in QP_SOLVERS:
            raise ValueError(f"mpc_solver must be one of {QP_SOLVERS}, got {self.mpc_solver!r}")
        check.one_of("plant", self.plant, PLANTS)
        check_plant_resolution(self)
        self._check_output_feedback()
        check_ranges(self)
        check_products(self)

    def products(self) -> list[tuple[str, str, float]]:
        r"""The products of fields that feed the solvers: ``(field, what, value)``.

        With :math:`S` the state's scale (the larger of :math:`|x^{min}|, |x^{max}|` and
        the initial amplitude), :math:`U = \max |u_{bounds}|`, the transfer time
        :math:`T = N_d h` and the arm's force scale

        .. math::

            F = \frac{M l}{T^2} + \frac{C l}{T} + K l ,

        they are :math:`Q S^2`, :math:`R U^2`, :math:`P (2U)^2`, :math:`\rho S`,
        :math:`\sigma S^2` (the MPC's cost terms), :math:`e^{\lambda_0 h N}` (the growth
        of the slowest mode over the horizon, in the condensed predictions), :math:`F`
        (the DMOC constraints) and :math:`w F^2 T` (the weighted transfer cost in (30)).
        :meth:`__post_init__` refuses a scenario where one exceeds
        :data:`~workbench.scenario.ranges.MAX_PRODUCT`.
        """
        state = max(abs(v) for v in (*self.x_bounds, self.initial_amplitude))
        u = max(abs(v) for v in self.u_bounds)
        T = self.dmoc_steps * self.dt
        length = self.length
        force = (
            self.arm_mass * length / T**2 + self.arm_damping * length / T
        ) + self.arm_stiffness * length
        lam0 = float(self.pde.eigenvalues(1)[0])
        exponent = max(lam0, 0.0) * self.dt * self.horizon
        growth = math.exp(exponent) if exponent < 700 else math.inf
        rows = [
            (
                "Q",
                "Q x S^2 (S: the larger of |x_bounds| and |initial_amplitude|)",
                self.Q * state**2,
            ),
            ("R", "R x max|u_bounds|^2", self.R * u**2),
            ("du_weight", "du_weight x (2 max|u_bounds|)^2", self.du_weight * (2 * u) ** 2),
            (
                "slack_quadratic_weight",
                "slack_quadratic_weight x S^2",
                self.slack_quadratic_weight * state**2,
            ),
            (
                "eta",
                "exp(lambda_0 dt horizon), the slowest mode's growth over the horizon",
                growth,
            ),
            (
                "arm_mass",
                "the arm's force scale M l/T^2 + C l/T + K l (T = dmoc_steps x dt)",
                force,
            ),
            (
                "transfer_weight",
                "transfer_weight x F^2 T, the scale of the weighted transfer cost",
                self.transfer_weight * force**2 * T,
            ),
        ]
        if math.isfinite(self.slack_weight):
            rows.append(("slack_weight", "slack_weight x S", self.slack_weight * state))
        return rows

    def _check_output_feedback(self) -> None:
        """The fields of output feedback (:mod:`workbench.loop.observer`)."""
        if len(self.sensors) > MAX_SENSORS:
            raise ValueError(
                f"sensors must hold at most {MAX_SENSORS} positions, got {len(self.sensors)}"
            )
        for v in self.sensors:
            self._in_domain("sensors", v)
        if len(set(self.sensors)) != len(self.sensors):
            raise ValueError(f"sensors must be distinct, got duplicates in {self.sensors}")
        check.nonnegative("measurement_noise", self.measurement_noise)
        check.nonnegative("process_noise", self.process_noise)
        check.integer_in_range("noise_seed", self.noise_seed, 0, MAX_NOISE_SEED)
        check.one_of("initial_estimate", self.initial_estimate, INITIAL_ESTIMATES)
        check.nonnegative("backoff", self.backoff)

    def _check_positions(self) -> None:
        p = self.positions
        if len(p) < 1:
            raise ValueError("positions must hold at least one actuator position")
        if len(p) > MAX_POSITIONS:
            raise ValueError(
                f"positions must hold at most {MAX_POSITIONS} actuator positions (a run is "
                f"2 m_a + 1 closed loops and m_a (m_a - 1) DMOC transfers), got {len(p)}"
            )
        for v in p:
            self._in_domain("positions", v)
        if len(set(p)) != len(p):
            raise ValueError(f"positions must be distinct, got duplicates in {p}")
        if self.start_position not in p:
            raise ValueError(
                f"start_position must be one of positions {p}, got {self.start_position!r}"
            )

    # -- derived objects ------------------------------------------------------------
    @property
    def pde(self) -> ReactionDiffusion:
        """The PDE (11) of this scenario."""
        return ReactionDiffusion(self.kappa, self.eta, self.length, self.boundary)

    @property
    def transfer_time(self) -> float:
        """Duration N_d h of one arm transfer."""
        return self.dmoc_steps * self.dt

    def initial_condition(self, z):
        """The initial profile :math:`x(\\zeta, 0)` evaluated at ``z``."""
        z = np.asarray(z, dtype=float)
        a, k, l = self.initial_amplitude, self.initial_wavenumber, self.length
        if self.initial_profile == "sine":
            return a * np.sin(k * np.pi * z / l)
        if self.initial_profile == "cosine":
            return a * np.cos(k * np.pi * z / l)
        s = l / (4.0 * k)
        return a * np.exp(-((z - self.initial_center) ** 2) / (2.0 * s**2))

    # -- TOML ---------------------------------------------------------------------------
    def to_toml(self) -> str:
        """The scenario as TOML text, one ``key = value`` line per field."""
        lines = ["# DMOC + modal MPC workbench scenario"]
        for f in fields(self):
            lines.append(f"{f.name} = {_toml_value(getattr(self, f.name))}")
        return "\n".join(lines) + "\n"

    def save(self, path: str | Path) -> Path:
        """Write the scenario to a TOML file and return its path."""
        return atomic_write_text(Path(path), self.to_toml())


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} to TOML")


def paper_scenario() -> Scenario:
    """The simulation study of §III, with the readings of ``docs/readings.md``."""
    return Scenario()


__all__ = [
    "DEFAULT_TRANSFER_WEIGHT",
    "INITIAL_ESTIMATES",
    "INITIAL_PROFILES",
    "PLANTS",
    "Scenario",
    "paper_scenario",
]
