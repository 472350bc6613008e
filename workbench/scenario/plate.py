r"""A study on the plate (issue 25): a rectangle, a gantry, candidate points of the plane.

:class:`PlateScenario` is the plate's counterpart of the bar's
:class:`~workbench.scenario.Scenario`: every number of a plate study in one frozen
dataclass, checked on construction with a ValueError that names the field. It only
holds and checks numbers; the study is built from it by
:func:`workbench.report.plate.plate_study` (the policy sits above the scenario).

A plate scenario file says which domain it is with ``domain = "rectangle"`` on its first
level, and groups its fields in the tables of :data:`SECTIONS` (``[plate]``,
``[model]``, ``[mpc]``, ``[arm]``, ``[policy]``, ``[initial]``, ``[plant]``); see
``examples/plate.toml``. :func:`is_plate_file` tells a plate file from the bar's,
:func:`load_plate_scenario` reads one, :meth:`PlateScenario.to_toml` writes one back.

Units: lengths in the plate's length unit (the plate is
:math:`[0, L_1] \times [0, L_2]`), times in the PDE's time unit, the arm in consistent
mechanical units (mass, force·time/length, force/length), per axis.
"""

from __future__ import annotations

import difflib
import math
import tomllib
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np

from workbench.core import validate as check
from workbench.core.errors import ArgumentTypeError
from workbench.core.outputs import atomic_write_text
from workbench.dmoc.arm import Arm
from workbench.dmoc.build import MAX_STEPS as MAX_DMOC_STEPS
from workbench.modal.pde import ReactionDiffusion
from workbench.modal.rectangle import PLATE_ACTUATORS, Rectangle
from workbench.mpc.build import FORMULATIONS, QP_SOLVERS
from workbench.scenario.ranges import MAX_DECISION_INTERVAL, MAX_HORIZON, MAX_POSITIONS

#: The value of ``domain`` that marks a plate scenario file.
PLATE_DOMAIN = "rectangle"
#: Largest plate scenario file read (bytes).
MAX_PLATE_BYTES = 1 << 20
#: Upper limits of the integers (the run time grows with each).
MAX_PLATE_MODES = 200
MAX_PLATE_STEPS = 100_000
MAX_GRID_NODES = 401


@dataclass(frozen=True)
class PlateScenario:
    r"""A plate study: the PDE on a rectangle, the modal MPC, a gantry and the policy (30).

    Attributes
    ----------
    length_1, length_2 : float
        The plate :math:`[0, L_1] \times [0, L_2]`, in length units.
    boundary_1, boundary_2 : {"neumann", "dirichlet"}
        The condition on the sides :math:`\zeta_1 \in \{0, L_1\}`, resp. :math:`\zeta_2`.
    kappa, eta : float
        Diffusivity :math:`\kappa > 0` (length²/time) and reaction rate :math:`\eta`
        (1/time) of :math:`\partial_t x = \kappa\Delta x + \eta x + b u`.
    n_modes : int
        Modes of the controller's model (those with the largest eigenvalues).
    dt : float
        Sample time h of the MPC and of DMOC (time units).
    actuator : {"point", "box", "bump"}
        The actuator's footprint; ``width`` its widths :math:`(w_1, w_2)` (0 for a point),
        each at most the plate's side.
    horizon, Q, R, u_bounds, x_bounds, slack_weight, slack_quadratic_weight
        The MPC (26)-(29f) as on the bar (:func:`~workbench.mpc.build_mmpc`).
    constraint_point : (float, float)
        :math:`\zeta_c` of the point-state constraint, a point of the plate.
    mpc_formulation, mpc_solver
        The closed loop's MPC formulation and QP solver.
    arm_mass, arm_damping, arm_stiffness : tuple
        The gantry's axes: two numbers each (diagonal :math:`M, C, K`), or a 2×2 matrix
        as two rows (a coupled arm); :math:`M` symmetric positive definite, :math:`C, K`
        symmetric positive semidefinite.
    dmoc_steps, alpha
        Samples :math:`N_d` of a DMOC transfer and its quadrature parameter.
    positions : tuple of (float, float)
        The candidate points of the policy (30), inside the plate, distinct.
    start_position : (float, float)
        Where the arm starts in the main run; one of ``positions``.
    transfer_weight : float
        Weight :math:`w \ge 0` of :math:`J_{dmoc}` in the score (30).
    decision_interval : int
        Samples between decisions while the arm rests.
    initial : tuple of (j, k, a)
        The initial profile :math:`x(\zeta, 0) = \sum a\,c_j(\zeta_1) c_k(\zeta_2)`
        with :math:`c_j = \cos(j\pi\zeta_1/L_1)` on Neumann sides and
        :math:`\sin(j\pi\zeta_1/L_1)` on Dirichlet sides (likewise along :math:`\zeta_2`).
    plant_nodes : (int, int)
        Nodes of the Q1 finite-element plant along each side.
    steps : int
        Closed-loop samples of each run of ``reproduce`` (``--steps`` overrides it).
    """

    length_1: float = 1.0
    length_2: float = 0.6
    boundary_1: str = "neumann"
    boundary_2: str = "neumann"
    kappa: float = 0.1
    eta: float = 1.6631
    n_modes: int = 16
    dt: float = 0.016
    actuator: str = "point"
    width: tuple = (0.0, 0.0)
    horizon: int = 30
    Q: float = 100.0
    R: float = 0.01
    u_bounds: tuple = (-9.0, 9.0)
    x_bounds: tuple = (-1.0, 2.0)
    constraint_point: tuple = (0.41, 0.55)
    slack_weight: float = 1e5
    slack_quadratic_weight: float = 100.0
    mpc_formulation: str = "condensed"
    mpc_solver: str = "DAQP"
    arm_mass: tuple = (1000.0, 1000.0)
    arm_damping: tuple = (0.01, 0.01)
    arm_stiffness: tuple = (20.0, 20.0)
    dmoc_steps: int = 10
    alpha: float = 0.5
    positions: tuple = tuple((a, b) for a in (0.25, 0.5, 0.75) for b in (0.15, 0.3, 0.45))
    start_position: tuple = (0.5, 0.3)
    transfer_weight: float = 1e-5
    decision_interval: int = 5
    initial: tuple = ((1, 0, 0.6), (0, 1, 0.4), (0, 0, 0.2))
    plant_nodes: tuple = (21, 13)
    steps: int = 200

    def __post_init__(self) -> None:
        plate = self.plate  # checks the lengths and the boundaries, naming them
        self._set("kappa", check.positive("kappa", self.kappa))
        self._set("eta", check.finite("eta", self.eta))
        self._set("dt", check.positive("dt", self.dt))
        check.integer_in_range("n_modes", self.n_modes, 1, MAX_PLATE_MODES)
        check.integer_in_range("horizon", self.horizon, 1, MAX_HORIZON)
        check.integer_in_range("dmoc_steps", self.dmoc_steps, 2, MAX_DMOC_STEPS)
        check.integer_in_range(
            "decision_interval", self.decision_interval, 1, MAX_DECISION_INTERVAL
        )
        check.integer_in_range("steps", self.steps, 1, MAX_PLATE_STEPS)
        check.in_interval("alpha", self.alpha, 0.0, 1.0)
        for name in ("Q", "slack_quadratic_weight"):
            if check.finite(name, getattr(self, name)) < 0.0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)!r}")
        self._set("R", check.positive("R", self.R))
        self._set("slack_weight", check.positive("slack_weight", self.slack_weight))
        w = check.finite("transfer_weight", self.transfer_weight)
        if w < 0.0:
            raise ValueError(f"transfer_weight must be >= 0, got {self.transfer_weight!r}")
        check.one_of("actuator", self.actuator, PLATE_ACTUATORS)
        check.one_of("mpc_formulation", self.mpc_formulation, FORMULATIONS)
        check.one_of("mpc_solver", self.mpc_solver, QP_SOLVERS)
        for name in ("u_bounds", "x_bounds"):
            low, high = self._pair(name, getattr(self, name))
            if not (math.isfinite(low) and math.isfinite(high) and low < high):
                raise ValueError(
                    f"{name} must be two finite numbers low < high, got {(low, high)}"
                )
        self._set("width", tuple(float(v) for v in plate.check_width(self.actuator, self.width)))
        self._set("constraint_point", self._point("constraint_point", self.constraint_point))
        points = self._points("positions", self.positions)
        if len(points) > MAX_POSITIONS:
            raise ValueError(
                f"positions must hold at most {MAX_POSITIONS} points, got {len(points)}"
            )
        if len(set(points)) != len(points):
            raise ValueError(f"positions must be distinct points, got repeats in {points}")
        self._set("positions", points)
        start = self._point("start_position", self.start_position)
        if start not in points:
            raise ValueError(f"start_position must be one of positions {points}, got {start}")
        self._set("start_position", start)
        for name in ("arm_mass", "arm_damping", "arm_stiffness"):
            self._set(name, self._arm_field(name, getattr(self, name)))
        try:
            self.arm  # noqa: B018 (checks symmetry and definiteness)
        except ValueError as err:
            text = str(err)
            for f, short in (
                ("arm_mass", "mass"),
                ("arm_damping", "damping"),
                ("arm_stiffness", "stiffness"),
            ):
                if text.startswith(short):
                    raise ValueError(f"{f}{text[len(short) :]}") from None
            raise ValueError(f"arm_mass, arm_damping, arm_stiffness: {text}") from None
        self._set("initial", self._initial(self.initial))
        nodes = self._pair("plant_nodes", self.plant_nodes, integer=True)
        for n in nodes:
            check.integer_in_range("plant_nodes", n, 3, MAX_GRID_NODES)
        self._set("plant_nodes", nodes)

    # -- checks -------------------------------------------------------------------------
    def _set(self, name: str, value) -> None:
        object.__setattr__(self, name, value)

    def _pair(self, name: str, value, integer: bool = False) -> tuple:
        if isinstance(value, str | bytes) or np.shape(value) != (2,):
            raise ValueError(f"{name} must be a pair of numbers, got {value!r}")
        items = tuple(value)
        if integer:
            if not all(isinstance(v, int | np.integer) and not isinstance(v, bool) for v in items):
                raise ValueError(f"{name} must be a pair of integers, got {value!r}")
            return tuple(int(v) for v in items)
        out = tuple(check.real(name, v) for v in items)
        self._set(name, out)
        return out

    def _point(self, name: str, value) -> tuple[float, float]:
        if isinstance(value, str | bytes) or np.shape(value) != (2,):
            raise ValueError(
                f"{name} must be a point (zeta_1, zeta_2) of the plate, got {value!r}"
            )
        p = self.plate.check_position(name, np.asarray(value, dtype=float))
        return (float(p[0]), float(p[1]))

    def _points(self, name: str, value) -> tuple:
        if isinstance(value, str | bytes):
            raise ValueError(f"{name} must be a list of points [zeta_1, zeta_2], got {value!r}")
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(
                f"{name} must be a list of points [zeta_1, zeta_2], got {value!r}"
            ) from None
        if arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] < 1:
            raise ValueError(
                f"{name} must be a list of k >= 1 points [zeta_1, zeta_2], got {value!r}"
            )
        arr = self.plate.check_position(name, arr)
        return tuple((float(a), float(b)) for a, b in arr)

    def _arm_field(self, name: str, value) -> tuple:
        shape = np.shape(value) if not isinstance(value, str | bytes) else ()
        if shape == (2,):
            return tuple(check.real(name, v) for v in value)
        if shape == (2, 2):
            return tuple(tuple(check.real(name, v) for v in row) for row in value)
        raise ValueError(
            f"{name} must be two numbers (one per axis) or a 2x2 matrix [[a, b], [c, d]], "
            f"got {value!r}"
        )

    def _initial(self, value) -> tuple:
        rows = []
        for term in value if not isinstance(value, str | bytes) else [value]:
            if isinstance(term, str | bytes) or np.shape(term) != (3,):
                raise ValueError(
                    f"initial must be a list of terms [j, k, amplitude], got {term!r}"
                )
            j, k, a = term
            for v in (j, k):
                if (
                    not isinstance(v, int | np.integer)
                    or isinstance(v, bool)
                    or not 0 <= v <= 1000
                ):
                    raise ValueError(
                        f"initial: wavenumbers j, k must be integers in [0, 1000], got {term!r}"
                    )
            rows.append((int(j), int(k), check.finite("initial", a)))
        if not rows:
            raise ValueError("initial must hold at least one term [j, k, amplitude]")
        return tuple(rows)

    # -- built pieces (model-free: the plate, the arm, the PDE, the profile) -------------
    @property
    def plate(self) -> Rectangle:
        """The :class:`~workbench.modal.rectangle.Rectangle`."""
        return Rectangle(self.length_1, self.length_2, self.boundary_1, self.boundary_2)

    @property
    def pde(self) -> ReactionDiffusion:
        """The PDE on the plate."""
        return ReactionDiffusion(self.kappa, self.eta, domain=self.plate)

    @property
    def arm(self) -> Arm:
        """The gantry (diagonal) or the coupled arm (matrices)."""

        def matrix(v):
            return np.diag(v) if np.ndim(v) == 1 else np.array(v)

        return Arm(
            mass=matrix(self.arm_mass),
            damping=matrix(self.arm_damping),
            stiffness=matrix(self.arm_stiffness),
        )

    def initial_condition(self, z1, z2):
        """The initial profile :math:`x(\\zeta, 0)` at the points ``(z1, z2)``."""
        z1, z2 = np.asarray(z1, dtype=float), np.asarray(z2, dtype=float)
        f1 = np.sin if self.boundary_1 == "dirichlet" else np.cos
        f2 = np.sin if self.boundary_2 == "dirichlet" else np.cos
        out = np.zeros(np.broadcast(z1, z2).shape)
        for j, k, a in self.initial:
            out = out + a * f1(j * np.pi * z1 / self.length_1) * f2(k * np.pi * z2 / self.length_2)
        return out

    # -- TOML -----------------------------------------------------------------------------
    def to_dict(self) -> dict:
        """``{section: {field: value}}`` as :data:`SECTIONS` groups them, TOML-ready."""
        flat = asdict(self)
        return {s: {n: _plain(flat[n]) for n in names} for s, names in SECTIONS.items()}

    def to_toml(self) -> str:
        """The scenario as a plate scenario file that reads back to it."""
        lines = [f'domain = "{PLATE_DOMAIN}"']
        for section, values in self.to_dict().items():
            lines += ["", f"[{section}]"]
            lines += [f"{name} = {_toml_value(v)}" for name, v in values.items()]
        return "\n".join(lines) + "\n"

    def save(self, path: str | Path) -> Path:
        """Write :meth:`to_toml` to ``path`` atomically."""
        return atomic_write_text(Path(path), self.to_toml())


#: The tables of a plate scenario file and the fields each holds.
SECTIONS = {
    "plate": ("length_1", "length_2", "boundary_1", "boundary_2", "kappa", "eta"),
    "model": ("n_modes", "dt", "actuator", "width"),
    "mpc": (
        "horizon",
        "Q",
        "R",
        "u_bounds",
        "x_bounds",
        "constraint_point",
        "slack_weight",
        "slack_quadratic_weight",
        "mpc_formulation",
        "mpc_solver",
    ),  # fmt: skip
    "arm": ("arm_mass", "arm_damping", "arm_stiffness", "dmoc_steps", "alpha"),
    "policy": ("positions", "start_position", "transfer_weight", "decision_interval"),
    "initial": ("initial",),
    "plant": ("plant_nodes", "steps"),
}
assert sorted(n for v in SECTIONS.values() for n in v) == sorted(  # noqa: S101
    f.name for f in fields(PlateScenario)
)
_SECTION_OF = {n: s for s, names in SECTIONS.items() for n in names}


def _plain(v):
    if isinstance(v, tuple):
        return [_plain(x) for x in v]
    return v


def _toml_value(v) -> str:
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ("inf" if v > 0 else "-inf")
    return str(v)


def is_plate_file(data: dict) -> bool:
    """Whether the TOML mapping ``data`` is a plate scenario (``domain = "rectangle"``)."""
    return isinstance(data, dict) and data.get("domain") == PLATE_DOMAIN


def _is_number(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def plate_scenario_from_dict(data: dict) -> PlateScenario:
    """A plate scenario from ``{"domain": "rectangle", section: {field: value}}``.

    Every table and key is checked (an unknown one gets a "did you mean"), and every
    value's type against the field's default; missing fields take the defaults.
    """
    if not isinstance(data, dict):
        raise ArgumentTypeError(f"a plate scenario must be a mapping, got {type(data).__name__}")
    if data.get("domain") != PLATE_DOMAIN:
        raise ValueError(
            f'domain must be "{PLATE_DOMAIN}" for a plate scenario, got {data.get("domain")!r}'
        )
    values = {}
    for section, table in data.items():
        if section == "domain":
            continue
        if section not in SECTIONS:
            if section in _SECTION_OF:
                raise ValueError(
                    f"field {section!r} belongs in the table [{_SECTION_OF[section]}] of a plate "
                    "scenario"
                )
            raise ValueError(_unknown(section, SECTIONS, "table"))
        if not isinstance(table, dict):
            raise ValueError(f"[{section}] must be a table of fields, got {table!r}")
        for name, raw in table.items():
            if name not in SECTIONS[section]:
                if name in _SECTION_OF:
                    raise ValueError(
                        f"field {name!r} belongs in [{_SECTION_OF[name]}], not [{section}]"
                    )
                raise ValueError(_unknown(name, SECTIONS[section], f"field of [{section}]"))
            values[name] = _coerce(name, raw, getattr(PlateScenario, name))
    return PlateScenario(**values)


def _unknown(name, known, what: str) -> str:
    close = difflib.get_close_matches(str(name), list(known), n=3, cutoff=0.6)
    if close:
        return f"unknown {what} {name!r} (did you mean {' or '.join(map(repr, close))}?)"
    return f"unknown {what} {name!r}; known: {', '.join(known)}"


def _coerce(name: str, raw, default):
    if isinstance(default, str):
        ok = isinstance(raw, str)
    elif isinstance(default, int) and not isinstance(default, bool):
        ok = isinstance(raw, int) and not isinstance(raw, bool)
    elif isinstance(default, float):
        ok = _is_number(raw)
        raw = float(raw) if ok else raw
    elif isinstance(default, tuple):
        ok = isinstance(raw, list | tuple)
    else:
        ok = True
    if not ok:
        raise ValueError(
            f"{name} must be like {_plain(default)!r} ({type(default).__name__}), got {raw!r}"
        )
    return raw


def read_scenario_file(path: str | Path) -> dict:
    """The TOML mapping of a scenario file, with the file's errors named."""
    if isinstance(path, bool) or not isinstance(path, str | Path):
        raise ArgumentTypeError(f"path must be a str or Path, got {type(path).__name__}")
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"scenario file {str(path)!r} does not exist or is not a file")
    if path.stat().st_size > MAX_PLATE_BYTES:
        raise ValueError(f"scenario file {str(path)!r} has more than {MAX_PLATE_BYTES} bytes")
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as err:
        raise ValueError(f"{path}: not a valid TOML file: {err}") from None
    except (OSError, UnicodeDecodeError) as err:
        raise ValueError(f"{path}: cannot read the scenario file: {err}") from None


def load_plate_scenario(path: str | Path) -> PlateScenario:
    """Read a plate scenario file; every error names the file and the field."""
    data = read_scenario_file(path)
    try:
        return plate_scenario_from_dict(data)
    except ValueError as err:
        raise ValueError(f"{path}: {err}") from None


__all__ = [
    "PLATE_DOMAIN",
    "SECTIONS",
    "PlateScenario",
    "is_plate_file",
    "load_plate_scenario",
    "plate_scenario_from_dict",
    "read_scenario_file",
]
