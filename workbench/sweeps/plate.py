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

:func:`sweep_plate` builds every point's objects afresh (the reference). The bar's
:func:`~workbench.sweeps.runner.sweep` runs a plate scenario's rows on Dask with the row
cache as the bar's: every (point, policy) is one :func:`run_plate_task`, which keeps the
MPC, the Q1 plant and the transfer table in this worker process's caches
(:data:`PLATE_CACHES`), keyed on the fields minus those each object ignores
(:data:`PLATE_IGNORED_BY`), as :mod:`~workbench.sweeps.worker` does for the bar.
"""

from __future__ import annotations

import dataclasses
import difflib
import itertools
import time
import traceback
import warnings
from collections.abc import Iterable, Mapping

import numpy as np

from workbench.core.errors import ArgumentTypeError, SolveError
from workbench.policy.nodes import NodalLineWarning
from workbench.policy.plate import PlateStudy, simulate_plate
from workbench.policy.switching import POLICIES
from workbench.scenario.plate import PlateScenario
from workbench.sweeps.worker import STATELESS_SOLVERS, LRUCache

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


# -- one row on a worker, with this process's caches ----------------------------------
_ARM = frozenset({"arm_mass", "arm_damping", "arm_stiffness", "dmoc_steps", "alpha"})
_POLICY = frozenset(
    {"positions", "start_position", "transfer_weight", "decision_interval", "initial", "steps"}
)
_MPC = frozenset(
    {"n_modes", "actuator", "width", "horizon", "Q", "R", "u_bounds", "x_bounds"}
    | {"constraint_point", "slack_weight", "slack_quadratic_weight"}
    | {"mpc_formulation", "mpc_solver"}
)
#: For each object a plate task keeps, the fields of
#: :class:`~workbench.scenario.plate.PlateScenario` it does not depend on (a field not
#: listed is part of the key: a cache can miss more often than needed, never go stale).
PLATE_IGNORED_BY = {
    "mpc": _ARM | _POLICY | {"plant_nodes"},
    "plant": _MPC | _ARM | _POLICY,
    "table": _MPC | (_POLICY - {"positions"}) | {"kappa", "eta", "plant_nodes"},
}
#: This process's caches of plate objects. Each Dask worker process has its own.
PLATE_CACHES = {kind: LRUCache() for kind in PLATE_IGNORED_BY}


def plate_cache_key(psc: PlateScenario, kind: str) -> tuple:
    """The fields of ``psc`` that object ``kind`` may depend on, as a hashable key."""
    ignored = PLATE_IGNORED_BY[kind]
    return tuple(
        (f.name, getattr(psc, f.name)) for f in dataclasses.fields(psc) if f.name not in ignored
    )


def plate_cache_info() -> dict:
    """Hits, misses and size of this process's plate caches (``client.run(...)``)."""
    return {
        k: {"hits": c.hits, "misses": c.misses, "size": len(c.data)}
        for k, c in PLATE_CACHES.items()
    }


def clear_plate_cache() -> None:
    """Empty this process's plate caches and reset their counters."""
    for c in PLATE_CACHES.values():
        c.clear()


def run_plate_task(psc: PlateScenario, policy: str, steps: int) -> dict:
    """One row of a plate sweep on this process: :data:`PLATE_COLUMNS` but the policy.

    The numbers are those of :func:`sweep_plate`'s row of the same point and policy.
    ``built`` lists the objects this task built (cache misses). Never raises for a failed
    run: it becomes a row with its ``status`` and ``message``.
    """
    from threadpoolctl import threadpool_limits

    t0 = time.perf_counter()
    built: list[str] = []

    def cached(kind, build):
        def make():
            built.append(kind)
            return build()

        return PLATE_CACHES[kind].get(plate_cache_key(psc, kind), make)

    try:
        with threadpool_limits(limits=1):
            if psc.mpc_solver.upper() in STATELESS_SOLVERS:
                mpc = cached("mpc", lambda: plate_mpc(psc))
            else:  # a warm-started solver: a fresh MPC, so a row never depends on another
                built.append("mpc")
                mpc = plate_mpc(psc)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", NodalLineWarning)
                study = plate_study(psc, mpc=mpc)
            study.__dict__["table"] = cached("table", lambda: study.table)
            plant = cached("plant", lambda: plate_plant(psc))
            row = _row(study, plant, psc, policy, steps)
    except ValueError as err:
        row = _failed("invalid", str(err))
    except Exception as err:  # a row records the failure; the sweep goes on
        row = _failed("error", f"{type(err).__name__}: {err}\n{traceback.format_exc(limit=3)}")
    del row["policy"]
    row.update(wall_time=time.perf_counter() - t0, built=",".join(built))
    return row


def _failed(status: str, message: str) -> dict:
    row = dict.fromkeys(PLATE_COLUMNS[1:-2], float("nan"))
    row.update(policy="", status=status, message=message)
    return row


__all__ = [
    "ASPECT",
    "PLATE_CACHES",
    "PLATE_COLUMNS",
    "PLATE_IGNORED_BY",
    "clear_plate_cache",
    "plate_cache_info",
    "plate_cache_key",
    "run_plate_task",
    "check_plate_grid",
    "plate_mpc",
    "plate_plant",
    "plate_study",
    "plate_variant",
    "sweep_plate",
]
