r"""A plate study built from its :class:`~workbench.scenario.plate.PlateScenario`, and sweeps.

* :func:`plate_mpc`, :func:`plate_study`, :func:`plate_plant` — the MPC on the plate,
  the :class:`~workbench.policy.plate.PlateStudy` (it warns for every candidate on a
  nodal line of an unstable mode, Remark 1) and the Q1 finite-element plant;
* :func:`plate_variant` — the scenario with some fields set, and ``aspect``
  :math:`L_2/L_1`, which scales the plate's second side and, with it, the
  :math:`\zeta_2` of the candidates, the start and the constraint point;
* :func:`sweep_plate` — one row per point of a Cartesian grid and per policy
  (``"switching"``, the policy (30), or ``"fixed"``, the actuator held at the start),
  run in this process, in the grid's order: the closed-loop cost, the final norm, the
  largest input, the worst violation, ``moves`` (the samples at which the arm's position
  changes), the samples whose MPC solve was not optimal, and a status. A fixed actuator whose
  MPC is infeasible (on a nodal line, Remark 1) gets ``status = "infeasible"`` and the
  reason, never a cost.

The bar's :func:`~workbench.sweeps.runner.sweep` (Dask, a row cache) is unchanged; a
plate sweep is small enough to run in one process.
"""

from __future__ import annotations

import dataclasses
import difflib
import itertools
import time
import warnings
from collections.abc import Iterable, Mapping

import numpy as np

from workbench.core.errors import ArgumentTypeError, SolveError
from workbench.policy.nodes import NodalLineWarning
from workbench.policy.plate import PlateStudy, simulate_plate
from workbench.policy.switching import POLICIES
from workbench.scenario.plate import PlateScenario

#: The derived sweep parameter: the aspect ratio :math:`L_2/L_1`.
ASPECT = "aspect"
#: The columns of a row after the grid's fields.
PLATE_COLUMNS = (
    "policy",
    "cost",
    "final_l2_norm",
    "max_abs_input",
    "worst_violation",
    "moves",
    "non_optimal_steps",
    "wall_time",
    "status",
    "message",
)


def plate_mpc(psc: PlateScenario):
    """The modal MPC (26)-(29f) of the scenario's model on the plate."""
    from workbench.modal.galerkin import modal_model
    from workbench.mpc.build import build_mmpc

    model = modal_model(psc.pde, psc.n_modes, psc.dt, psc.actuator, psc.width)
    return build_mmpc(
        model,
        psc.horizon,
        psc.Q,
        psc.R,
        psc.u_bounds,
        psc.x_bounds,
        psc.constraint_point,
        slack_weight=psc.slack_weight,
        slack_quadratic_weight=psc.slack_quadratic_weight,
        formulation=psc.mpc_formulation,
        solver=psc.mpc_solver,
    )


def plate_study(psc: PlateScenario, mpc=None, start=None, table=None) -> PlateStudy:
    """The scenario's :class:`~workbench.policy.plate.PlateStudy`, from ``start``.

    It warns (:class:`~workbench.policy.nodes.NodalLineWarning`) for every candidate on
    a nodal line of an unstable mode. ``table``, a transfer table of the same arm and
    candidates, is re-used instead of solving it again.
    """
    study = PlateStudy(
        plate_mpc(psc) if mpc is None else mpc,
        psc.arm,
        psc.positions,
        psc.start_position if start is None else start,
        psc.dmoc_steps,
        psc.alpha,
        psc.transfer_weight,
        psc.decision_interval,
    )
    if table is not None:  # the cached_property's slot: the same arm and candidates
        study.__dict__["table"] = table
    return study


def plate_plant(psc: PlateScenario):
    """The Q1 finite-element plant of the scenario (exact in time)."""
    from workbench.plant.plate import PlateFiniteElementPlant

    return PlateFiniteElementPlant(
        psc.plate, psc.kappa, psc.eta, psc.dt, n_nodes=tuple(psc.plant_nodes)
    )


def plate_variant(base: PlateScenario, **values) -> PlateScenario:
    r"""``base`` with ``values`` set; ``aspect`` sets :math:`L_2 = \text{aspect}\, L_1`.

    With ``aspect`` the :math:`\zeta_2` of the candidates, of the start and of the
    constraint point are scaled with :math:`L_2`, so that they keep their place relative
    to the plate. Every other name must be a field of
    :class:`~workbench.scenario.plate.PlateScenario`.
    """
    if not isinstance(base, PlateScenario):
        raise ArgumentTypeError(f"base must be a PlateScenario, got {type(base).__name__}")
    values = dict(values)
    changes = {}
    if ASPECT in values:
        aspect = values.pop(ASPECT)
        if isinstance(aspect, bool) or not isinstance(aspect, int | float) or not aspect > 0:
            raise ValueError(f"aspect must be a number > 0 (L2/L1), got {aspect!r}")
        if "length_2" in values:
            raise ValueError("aspect and length_2 cannot both be set")
        length_1 = values.get("length_1", base.length_1)
        scale = aspect * length_1 / base.length_2
        changes = {
            "length_2": aspect * length_1,
            "positions": tuple((a, b * scale) for a, b in base.positions),
            "start_position": (base.start_position[0], base.start_position[1] * scale),
            "constraint_point": (base.constraint_point[0], base.constraint_point[1] * scale),
        }
    return dataclasses.replace(base, **{**changes, **values})


def check_plate_grid(grid: Mapping) -> dict[str, tuple]:
    if not isinstance(grid, Mapping) or not grid:
        raise ValueError("grid must be a non-empty mapping of field names to lists of values")
    known = [f.name for f in dataclasses.fields(PlateScenario)] + [ASPECT]
    out = {}
    for name, values in grid.items():
        if name not in known:
            close = difflib.get_close_matches(str(name), known, n=2, cutoff=0.6)
            hint = f" (did you mean {' or '.join(map(repr, close))}?)" if close else ""
            raise ValueError(f"grid: unknown plate scenario field {name!r}{hint}")
        if isinstance(values, str | bytes) or not isinstance(values, Iterable):
            raise ValueError(f"grid: {name} must be a list of values, got {values!r}")
        values = tuple(values)
        if not values:
            raise ValueError(f"grid: {name} must have at least one value")
        out[name] = values
    return out


def _row(study: PlateStudy, plant, psc: PlateScenario, policy: str, steps: int) -> dict:
    t0 = time.perf_counter()
    row = dict.fromkeys(PLATE_COLUMNS[1:-2], float("nan"))
    row.update(policy=policy, status="ok", message="")
    try:
        h = simulate_plate(study, plant, psc.initial_condition, steps, policy)
    except SolveError as err:  # an InfeasibleError too: a fixed actuator on a nodal line
        row.update(status="infeasible", message=" ".join(str(err).split()))
    else:
        row.update(
            cost=float(h.cost),
            final_l2_norm=float(h.l2_norm[-1]),
            max_abs_input=h.max_abs_input,
            worst_violation=h.worst_violation(psc.x_bounds),
            moves=int(np.sum(np.any(np.diff(h.position, axis=0) != 0, axis=1))),
            non_optimal_steps=int(sum(s != "optimal" for s in h.status)),
        )
    row["wall_time"] = time.perf_counter() - t0
    return row


def sweep_plate(
    base: PlateScenario,
    grid: Mapping,
    steps: int | None = None,
    policies: Iterable[str] = POLICIES,
) -> list[dict]:
    """One row per point of ``grid`` (a Cartesian product) and per policy, in order.

    ``grid`` maps fields of :class:`~workbench.scenario.plate.PlateScenario` (or
    ``aspect``, :func:`plate_variant`) to their values; ``steps`` defaults to the
    scenario's. Each row holds the point's values, then :data:`PLATE_COLUMNS`. A point
    whose scenario is refused raises the ValueError, naming the field, before any run.
    """
    grid = check_plate_grid(grid)
    policies = tuple(policies)
    for p in policies:
        if p not in POLICIES:
            raise ValueError(f"policies must be among {POLICIES}, got {p!r}")
    points = [dict(zip(grid, values, strict=True)) for values in itertools.product(*grid.values())]
    variants = [plate_variant(base, **point) for point in points]  # every point checked first
    rows = []
    for point, psc in zip(points, variants, strict=True):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", NodalLineWarning)
            study = plate_study(psc)
        plant = plate_plant(psc)
        n = psc.steps if steps is None else steps
        rows += [{**point, **_row(study, plant, psc, p, n)} for p in policies]
    return rows


__all__ = [
    "ASPECT",
    "PLATE_COLUMNS",
    "check_plate_grid",
    "plate_mpc",
    "plate_plant",
    "plate_study",
    "plate_variant",
    "sweep_plate",
]
