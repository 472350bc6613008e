"""The documented range of every number of a :class:`~workbench.scenario.Scenario`.

Each real field has a largest magnitude (:data:`FIELD_LIMITS`) and some a smallest value
(:data:`FIELD_MINIMA`); the lists have a longest length (:data:`MAX_POSITIONS`,
:data:`MAX_SENSORS`), the integers an upper bound (:data:`MAX_HORIZON`,
:data:`MAX_DECISION_INTERVAL`, :data:`MAX_NOISE_SEED`), and the plant's resolution stays
within the plant's budget. Beyond each field, every product of fields that feeds a solver
(:meth:`Scenario.products <workbench.scenario.Scenario.products>`) is at most
:data:`MAX_PRODUCT`. :func:`field_range` says a field's range as the command line's help
shows it.

The ``check_*`` functions are the checks of :meth:`Scenario.__post_init__
<workbench.scenario.Scenario>` that use these limits; each raises a ``ValueError`` that
names the field.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from workbench.core import validate as check
from workbench.dmoc.build import MAX_STEPS as MAX_DMOC_STEPS
from workbench.modal.galerkin import check_project_budget
from workbench.plant.plants import MAX_NODES

if TYPE_CHECKING:
    from workbench.scenario.definition import Scenario

#: Most prespecified positions: a run is 2 m_a + 1 closed loops and m_a (m_a - 1) DMOC
#: transfers, so 2000 positions would run for hours; 20 keeps a run within minutes.
MAX_POSITIONS = 20
#: Most sensors: the filter's covariances are (sensors x sensors); 10^5 sensors ran out
#: of memory. 100 is far past the handful a bar needs.
MAX_SENSORS = 100
#: Longest MPC horizon N of a scenario (the condensed QP is N x N).
MAX_HORIZON = 1000
#: Most samples between two decisions (the longest run of the command line).
MAX_DECISION_INTERVAL = 100_000
#: Largest noise seed (NumPy's generators take any non-negative integer; 64 bits are plenty).
MAX_NOISE_SEED = 2**63 - 1
#: Largest magnitude of each real field, ``|value| <= limit`` (``inf`` stays allowed where
#: the field says so: ``slack_weight``, ``du_max``). Bounds, weights and the arm's
#: constants get 10^6, 10^6 times their paper values or more; the slack weights, whose
#: defaults are 10^5 and 10^2, get 10^9.
FIELD_LIMITS = {
    "kappa": 1e6,
    "eta": 1e6,
    "length": 1e3,
    "dt": 1e3,
    "Q": 1e6,
    "R": 1e6,
    "u_bounds": 1e6,
    "x_bounds": 1e6,
    "slack_weight": 1e9,
    "slack_quadratic_weight": 1e9,
    "du_weight": 1e6,
    "du_max": 1e6,
    "initial_amplitude": 1e6,
    "initial_wavenumber": 1e3,
    "arm_mass": 1e6,
    "arm_damping": 1e6,
    "arm_stiffness": 1e6,
    "transfer_weight": 1e6,
    "measurement_noise": 1e6,
    "process_noise": 1e6,
    "backoff": 1e3,
}
#: Smallest value of the fields whose small values blow a product up: the modal
#: eigenvalues grow as (π / length)², the arm's forces as 1 / (dmoc_steps dt)².
FIELD_MINIMA = {"length": 1e-3, "dt": 1e-6}
#: Largest value of each product of fields that feeds a solver
#: (:meth:`Scenario.products <workbench.scenario.Scenario.products>`): its data stay
#: finite, and far from overflow.
MAX_PRODUCT = 1e15


def field_range(name: str) -> str:
    """The documented range of a numeric field beyond its sign, as the help shows it."""
    counts = {"positions": MAX_POSITIONS, "sensors": MAX_SENSORS}
    parts = []
    if name in counts:
        parts.append(f"at most {counts[name]} entries")
    if name in FIELD_LIMITS:
        parts.append(f"|value| <= {FIELD_LIMITS[name]:g}")
    if name in FIELD_MINIMA:
        parts.append(f">= {FIELD_MINIMA[name]:g}")
    integers = {
        "horizon": (1, MAX_HORIZON),
        "dmoc_steps": (2, MAX_DMOC_STEPS),
        "decision_interval": (1, MAX_DECISION_INTERVAL),
        "noise_seed": (0, MAX_NOISE_SEED),
    }
    if name in integers:
        parts.append("{} to {}".format(*integers[name]))
    return ", ".join(parts)


def check_ranges(scenario: Scenario) -> None:
    """Every real field of ``scenario`` within :data:`FIELD_LIMITS` and :data:`FIELD_MINIMA`."""
    for name, limit in FIELD_LIMITS.items():
        value = getattr(scenario, name)
        for v in value if isinstance(value, tuple) else (value,):
            if abs(v) > limit and not (math.isinf(v) and name in ("slack_weight", "du_max")):
                raise ValueError(
                    f"{name} must be at most {limit:g} in magnitude (its documented "
                    f"range: {field_range(name)}), got {v!r}"
                )
    for name, low in FIELD_MINIMA.items():
        if getattr(scenario, name) < low:
            raise ValueError(
                f"{name} must be at least {low:g} (its documented range: "
                f"{field_range(name)}), got {getattr(scenario, name)!r}"
            )


def check_products(scenario: Scenario) -> None:
    """Every product of :meth:`Scenario.products
    <workbench.scenario.Scenario.products>` at most :data:`MAX_PRODUCT`."""
    for name, what, value in scenario.products():
        if not value <= MAX_PRODUCT:  # also NaN
            raise ValueError(
                f"{name}: {what} is {value:.3g}, above {MAX_PRODUCT:g}, the limit of the "
                "products of fields that feed the solvers; choose smaller magnitudes"
            )


def check_plant_resolution(scenario: Scenario) -> None:
    """``plant_resolution`` of ``scenario``: at least 2 n_modes + 1, within the plant's budget.

    At most :data:`~workbench.plant.plants.MAX_NODES` nodes for the finite-element plant;
    for the modal plant, a projection within
    :func:`~workbench.modal.galerkin.check_project_budget`.
    """
    try:
        n = check.integer_at_least(
            "plant_resolution", scenario.plant_resolution, 2 * scenario.n_modes + 1
        )
    except ValueError as err:  # the bound comes from n_modes: name both
        if isinstance(err, TypeError):
            raise
        raise ValueError(
            f"{err} (at least 2 n_modes + 1 for n_modes = {scenario.n_modes}: lower n_modes "
            "or raise plant_resolution)"
        ) from None
    if scenario.plant == "finite_element" and n > MAX_NODES:
        raise ValueError(
            f"plant_resolution must be at most {MAX_NODES} nodes for the finite-element "
            f"plant (its dense propagator of {n} x {n} is refused), got {n}"
        )
    if scenario.plant == "modal":
        try:
            check_project_budget(n)
        except ValueError as err:
            raise ValueError(f"plant_resolution: {err}") from None
