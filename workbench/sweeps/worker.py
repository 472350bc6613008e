r"""What a Dask worker does for one row of a sweep: one scenario, one policy.

A task runs :func:`~workbench.policy.simulate` and reduces its
:class:`~workbench.loop.run.History` to the numbers of a row (:func:`run_task`). The
objects a scenario builds are expensive next to a short closed loop (building the MPC,
the plant and the DMOC transfer table takes about as long as 30 closed-loop samples), and
most of them do not depend on most fields. So every worker process keeps them in small
least-recently-used caches, one per kind of object, keyed on the scenario's fields *minus*
the fields that object is known to ignore:

=========  ================================================================
object     rebuilt when one of these changes
=========  ================================================================
model      the PDE (κ, η, l, boundary), ``n_modes``, ``dt``
mpc        the model's fields and every MPC setting (horizon, Q, R, bounds, ζ_c,
           slack weights, Δu, cost modes, formulation, solver)
plant      the PDE, ``dt``, ``plant``, ``plant_resolution``
table      the arm (M, C, K), ``positions``, ``dmoc_steps``, ``dt``, α, l
=========  ================================================================

A sweep over ``transfer_weight`` therefore builds each of them once per worker. Keys list
what an object *ignores* rather than what it uses, so that a field added to
:class:`~workbench.scenario.Scenario` later is part of every key until someone states
otherwise: the cache can then miss more often than needed, never return a stale object.

An MPC is re-used only with a solver that keeps no state between solves (DAQP, the
default, and Clarabel); a warm-started solver such as OSQP would make a row depend on the
rows the worker ran before it, so for those the MPC is built afresh in every task.
"""

from __future__ import annotations

import dataclasses
import time
import traceback
from collections import OrderedDict
from collections.abc import Callable

from threadpoolctl import threadpool_limits

from workbench.core.errors import InfeasibleError, SolveError
from workbench.policy.switching import Study, simulate
from workbench.scenario.definition import IGNORED_BY, Scenario

# For each cached object, the scenario fields it does not depend on, are declared with
# the scenario: :data:`workbench.scenario.definition.IGNORED_BY`.
#: The objects a worker keeps (the observer is cheap to build again).
CACHED_KINDS = ("model", "mpc", "plant", "table")

#: Solvers that keep no state between solves, so that a re-used MPC answers exactly as a
#: fresh one.
STATELESS_SOLVERS = ("DAQP", "CLARABEL")

#: Objects of each kind a worker process keeps.
CACHE_SIZE = 16


class LRUCache:
    """A small least-recently-used cache that counts its hits and misses."""

    def __init__(self, maxsize: int = CACHE_SIZE) -> None:
        self.maxsize = maxsize
        self.data: OrderedDict = OrderedDict()
        self.hits = 0
        self.misses = 0

    def get(self, key, build: Callable):
        """The object stored under ``key``, or ``build()`` stored under it."""
        if key in self.data:
            self.hits += 1
            self.data.move_to_end(key)
            return self.data[key]
        self.misses += 1
        value = build()
        self.data[key] = value
        if len(self.data) > self.maxsize:
            self.data.popitem(last=False)
        return value

    def clear(self) -> None:
        self.data.clear()
        self.hits = self.misses = 0


#: This process's caches. Each Dask worker process has its own.
CACHES = {name: LRUCache() for name in CACHED_KINDS}


def cache_key(scenario: Scenario, kind: str) -> tuple:
    """The fields of ``scenario`` that object ``kind`` may depend on, as a hashable key."""
    ignored = IGNORED_BY[kind]
    return tuple(
        (f.name, getattr(scenario, f.name))
        for f in dataclasses.fields(scenario)
        if f.name not in ignored
    )


def cache_info() -> dict:
    """Hits, misses and size of this process's caches (``client.run(cache_info)``)."""
    return {
        k: {"hits": c.hits, "misses": c.misses, "size": len(c.data)} for k, c in CACHES.items()
    }


def clear_cache() -> None:
    """Empty this process's caches and reset their counters."""
    for c in CACHES.values():
        c.clear()


class _CountingMPC:
    """An MPC that counts its solves and otherwise behaves as the MPC it wraps."""

    def __init__(self, mpc, counter: dict) -> None:
        self._mpc = mpc
        self._counter = counter

    def __getattr__(self, name):
        return getattr(self._mpc, name)

    def solve(self, *args, **kwargs):
        self._counter["solves"] += 1
        return self._mpc.solve(*args, **kwargs)


@dataclasses.dataclass(frozen=True)
class CachedStudy(Study):
    """A :class:`~workbench.policy.Study` whose objects come from this process's caches.

    ``built`` collects the kinds of object this study had to build (cache misses) and
    ``counter["solves"]`` the MPC solves made through it.
    """

    counter: dict = dataclasses.field(default_factory=lambda: {"solves": 0}, compare=False)
    built: list = dataclasses.field(default_factory=list, compare=False)

    def _cached(self, kind: str, build: Callable):
        def make():
            self.built.append(kind)
            return build()

        return CACHES[kind].get(cache_key(self.scenario, kind), make)

    @property
    def model(self):
        return self._cached("model", lambda: Study.model.func(self))

    @property
    def mpc(self):
        if self.scenario.mpc_solver.upper() in STATELESS_SOLVERS:
            mpc = self._cached("mpc", lambda: Study.mpc.func(self))
        else:
            mpc = self.__dict__.get("_fresh_mpc")
            if mpc is None:
                self.built.append("mpc")
                mpc = self.__dict__["_fresh_mpc"] = Study.mpc.func(self)
        return _CountingMPC(mpc, self.counter)

    @property
    def plant(self):
        return self._cached("plant", lambda: Study.plant.func(self))

    @property
    def table(self):
        return self._cached("table", lambda: Study.table.func(self))


#: The numbers of a row that a task computes, in column order.
RESULT_COLUMNS = (
    "cost",
    "max_abs_input",
    "worst_violation",
    "final_l2_norm",
    "moves",
    "mpc_solves",
    "fallbacks",
    "non_optimal_steps",
)


def empty_result() -> dict:
    """The result columns of a row that has no closed loop (NaN numbers)."""
    nan = float("nan")
    return {c: nan for c in RESULT_COLUMNS}


def run_task(scenario: Scenario, policy: str, steps: int) -> dict:
    """Run one closed loop and return its row: result columns, timing and status.

    Never raises for a failed run: an infeasible start, a solver failure or a bad
    combination of values becomes ``status`` (``"infeasible"``, ``"solve_error"``,
    ``"invalid"``, ``"error"``) with the error's text in ``message``. BLAS is held to one
    thread, since Dask runs one task per worker thread.
    """
    t0 = time.perf_counter()
    study = CachedStudy(scenario)
    row = empty_result()
    status, message = "ok", ""
    try:
        with threadpool_limits(limits=1):
            hist = simulate(scenario, steps, policy, study=study)
    except InfeasibleError as err:
        status, message = "infeasible", str(err)
    except SolveError as err:
        status, message = "solve_error", str(err)
    except ValueError as err:
        status, message = "invalid", str(err)
    except Exception as err:  # a row records the failure; the sweep goes on
        status = "error"
        message = f"{type(err).__name__}: {err}\n{traceback.format_exc(limit=3)}"
    else:
        fallbacks = getattr(hist, "fallbacks", 0)
        row.update(
            cost=float(hist.cost),
            max_abs_input=hist.max_abs_input,
            worst_violation=hist.worst_violation(scenario.x_bounds),
            final_l2_norm=float(hist.l2_norm[-1]),
            moves=int(sum(d.moves for d in hist.decisions)),
            mpc_solves=int(study.counter["solves"]),
            fallbacks=int(fallbacks if not hasattr(fallbacks, "__len__") else len(fallbacks)),
            non_optimal_steps=int(sum(s != "optimal" for s in hist.status)),
        )
    row.update(
        wall_time=time.perf_counter() - t0,
        built=",".join(study.built),
        status=status,
        message=message,
    )
    return row
