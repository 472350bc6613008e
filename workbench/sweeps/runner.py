r"""Parameter sweeps on Dask: many closed loops, one table.

A sweep runs the closed loop of every point of a Cartesian grid of scenario fields, once
per policy, and collects one row per (point, policy):

.. math::

    \text{grid} = V_1 \times V_2 \times \dots \times V_k, \qquad
    \text{row}(v, \pi) = \text{summary of } \texttt{simulate}(\text{base}[v], \pi),

where :math:`V_j` are the values of the j-th swept field, ``base[v]`` is the base
scenario with the fields set to the point ``v`` (:func:`dataclasses.replace`), and
:math:`\pi` is ``"switching"`` (the policy (30)) or ``"fixed"`` (the actuator held at the
start position). Each row holds the closed-loop cost :math:`J_{cl}`, :math:`\max|u|`, the
worst violation of the point constraint on the plant, the final :math:`\|x\|_{L^2}`, the
number of moves, of MPC solves and of fallbacks, the wall time, a status and a message.

Every (point, policy) is one Dask task (:func:`~workbench.sweeps.worker.run_task`), so
rows are computed independently and in any order: the same grid gives the same numbers
with any number of workers, locally or on a cluster, and each row equals a direct
:func:`~workbench.policy.simulate` of its scenario.

Rows are keyed by a hash of the scenario, the policy and the number of steps
(:func:`row_key`). With ``cache=DIR`` every row is written to ``DIR`` as it finishes (a
small JSON file, written to a temporary name and renamed), and consolidated into
``DIR/rows.parquet`` at the end; a second call computes only the rows that are missing.
An interrupted sweep (Ctrl-C) keeps every row that had finished.
"""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import importlib.util
import itertools
import json
import math
import os
from asyncio import CancelledError
from collections.abc import Callable, Iterable, Mapping
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from workbench.core import validate as check
from workbench.core.outputs import atomic_write
from workbench.policy.switching import POLICIES
from workbench.scenario.definition import Scenario
from workbench.scenario.plate import PlateScenario
from workbench.sweeps.plate import (
    PLATE_COLUMNS,
    check_plate_grid,
    plate_variant,
    run_plate_task,
)
from workbench.sweeps.worker import RESULT_COLUMNS, empty_result, run_task

#: Columns after the grid fields, in order.
COLUMNS = ("policy", *RESULT_COLUMNS, "wall_time", "status", "message", "built", "key")
#: Result columns that count things.
COUNT_COLUMNS = ("moves", "mpc_solves", "fallbacks", "non_optimal_steps")
#: Rows computed again by a later run: the worker died or the task was cancelled, so
#: nothing was learned about the scenario.
TRANSIENT_STATUSES = ("worker_crash", "cancelled")
#: Where a cache folder keeps its consolidated rows.
CONSOLIDATED = "rows.parquet"
#: Per-row files are folded into the consolidated file every so many rows, so that a
#: sweep of 10⁵ rows never leaves more than this many small files (shared filesystems).
CONSOLIDATE_EVERY = 1000


# -- the grid ---------------------------------------------------------------------------
#: The packages of the ``sweeps`` extra (``pip install "workbench[sweeps]"``): tasks on
#: Dask, rows in pandas, results in parquet. The paper's study needs none of them.
SWEEP_STACK = ("dask", "distributed", "pandas", "pyarrow")


def require_sweep_stack() -> None:
    """Raise an ImportError that names the ``sweeps`` extra if a package of it is missing."""
    missing = [name for name in SWEEP_STACK if importlib.util.find_spec(name) is None]
    if missing:
        raise ImportError(
            f"parameter sweeps need the 'sweeps' extra, which is not installed (missing: "
            f'{", ".join(missing)}); install it with: pip install "workbench[sweeps]"'
        )


def _plain(value):
    """numpy scalars to Python numbers, sequences to tuples (hashable, JSON-able)."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, list | tuple | np.ndarray):
        return tuple(_plain(v) for v in value)
    return value


def check_grid(grid: Mapping) -> dict[str, tuple]:
    """Validate a grid's field names and shape; return ``{field: values}``.

    Raises
    ------
    ValueError
        If ``grid`` is empty, names a field :class:`~workbench.scenario.Scenario` does not
        have (with the closest names: "did you mean"), or gives a field no values, a
        string instead of a sequence, or a value twice.
    TypeError
        If ``grid`` is not a mapping.
    """
    if not isinstance(grid, Mapping):
        raise TypeError(f"grid must be a mapping of field name to values, got {type(grid)}")
    if not grid:
        raise ValueError("grid must name at least one scenario field")
    known = [f.name for f in dataclasses.fields(Scenario)]
    out: dict[str, tuple] = {}
    for name, values in grid.items():
        if name not in known:
            close = difflib.get_close_matches(str(name), known, n=3, cutoff=0.5)
            hint = f"; did you mean {' or '.join(repr(c) for c in close)}?" if close else ""
            raise ValueError(f"grid: {name!r} is not a Scenario field{hint}")
        if isinstance(values, str | bytes) or not isinstance(values, Iterable | np.ndarray):
            raise ValueError(f"grid[{name!r}] must be a sequence of values, got {values!r}")
        vals = tuple(_plain(v) for v in values)
        if not vals:
            raise ValueError(f"grid[{name!r}] holds no values")
        if len(set(vals)) != len(vals):
            raise ValueError(f"grid[{name!r}] holds a value twice: {vals}")
        out[name] = vals
    return out


def grid_points(grid: Mapping) -> list[dict]:
    """The Cartesian product of the grid, in order (the last field varies fastest)."""
    grid = check_grid(grid)
    names = list(grid)
    return [dict(zip(names, combo, strict=True)) for combo in itertools.product(*grid.values())]


def _json_value(v):
    if isinstance(v, float) and not math.isfinite(v):
        return repr(v)
    if isinstance(v, tuple):
        return [_json_value(x) for x in v]
    return v


def row_key(fields: Mapping, policy: str, steps: int) -> str:
    """Hash of every scenario field, the policy and the steps: the row's identity."""
    data = {k: _json_value(_plain(v)) for k, v in sorted(fields.items())}
    text = json.dumps({"scenario": data, "policy": policy, "steps": steps}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:24]


@dataclasses.dataclass(frozen=True)
class Task:
    """One row to compute: a grid point, its scenario (None if invalid) and a policy."""

    point: dict
    policy: str
    steps: int
    key: str
    scenario: Scenario | None
    error: str = ""


def plan(base: Scenario, grid: Mapping, steps: int, policies: Iterable[str]) -> list[Task]:
    """Every (point, policy) of the sweep, with its scenario built and checked.

    A point whose values make no valid scenario (e.g. a start position that is not one of
    the positions) gets ``scenario=None`` and the error's text.
    """
    if not isinstance(base, Scenario):
        raise TypeError(f"base must be a Scenario, got {type(base).__name__}")
    steps = check.integer_at_least("steps", steps, 1)
    policies = tuple(policies)
    if not policies or any(p not in POLICIES for p in policies):
        raise ValueError(f"policies must be a non-empty subset of {POLICIES}, got {policies}")
    if len(set(policies)) != len(policies):
        raise ValueError(f"policies holds a policy twice: {policies}")
    tasks = []
    base_fields = {f.name: getattr(base, f.name) for f in dataclasses.fields(base)}
    for point in grid_points(grid):
        try:
            sc, error = dataclasses.replace(base, **point), ""
            fields = {f.name: getattr(sc, f.name) for f in dataclasses.fields(sc)}
        except (ValueError, TypeError) as err:
            sc, error, fields = None, str(err), {**base_fields, **point}
        for policy in policies:
            tasks.append(Task(point, policy, steps, row_key(fields, policy, steps), sc, error))
    return tasks


def plan_plate(
    base: PlateScenario, grid: Mapping, steps: int | None, policies: Iterable[str]
) -> list[Task]:
    """Every (point, policy) of a plate sweep, with its scenario built and checked.

    ``grid`` may hold ``aspect`` (:func:`~workbench.sweeps.plate.plate_variant`);
    ``steps`` defaults to the scenario's. A point whose scenario is refused raises the
    ValueError before any run (as :func:`~workbench.sweeps.plate.sweep_plate`).
    """
    grid = check_plate_grid(grid)
    steps = base.steps if steps is None else check.integer_at_least("steps", steps, 1)
    policies = tuple(policies)
    if not policies or any(p not in POLICIES for p in policies):
        raise ValueError(f"policies must be a non-empty subset of {POLICIES}, got {policies}")
    if len(set(policies)) != len(policies):
        raise ValueError(f"policies holds a policy twice: {policies}")
    points = [dict(zip(grid, values, strict=True)) for values in itertools.product(*grid.values())]
    variants = [plate_variant(base, **point) for point in points]  # every point checked first
    tasks = []
    for point, psc in zip(points, variants, strict=True):
        fields = {f.name: getattr(psc, f.name) for f in dataclasses.fields(psc)}
        for policy in policies:
            tasks.append(Task(point, policy, steps, row_key(fields, policy, steps), psc))
    return tasks


# -- rows on disk -------------------------------------------------------------------------
class RowStore:
    """A folder of finished rows: one JSON file per row, plus a consolidated parquet file."""

    def __init__(self, folder: str | Path) -> None:
        self.folder = Path(folder)
        if self.folder.exists() and not self.folder.is_dir():
            raise ValueError(f"cache: {self.folder} exists and is not a folder")
        self.pending = 0  # rows saved since the last consolidation

    def load(self) -> dict[str, dict]:
        """Every stored row by key (unreadable leftovers are ignored)."""
        import pandas as pd

        rows: dict[str, dict] = {}
        if not self.folder.is_dir():
            return rows
        consolidated = self.folder / CONSOLIDATED
        if consolidated.exists():
            for row in pd.read_parquet(consolidated).to_dict("records"):
                rows[row["key"]] = row
        for path in self.folder.glob("*.json"):
            try:
                row = json.loads(path.read_text(encoding="utf-8"))
            except (OSError, ValueError):
                continue  # a file another process is writing, or a torn leftover
            rows[row["key"]] = row
        return {k: r for k, r in rows.items() if r.get("status") not in TRANSIENT_STATUSES}

    def save(self, row: dict) -> None:
        """Write one finished row, whole or not at all."""
        self.folder.mkdir(parents=True, exist_ok=True)
        text = json.dumps(row, allow_nan=True)
        atomic_write(
            self.folder / f"{row['key']}.json",
            lambda tmp: Path(tmp).write_text(text, encoding="utf-8"),
        )
        self.pending += 1
        if self.pending >= CONSOLIDATE_EVERY:
            self.consolidate()

    def consolidate(self) -> None:
        """Fold the per-row files into ``rows.parquet``, then remove them."""
        import pandas as pd

        files = list(self.folder.glob("*.json"))
        if not files:  # nothing new: leave the folder as it is
            return
        rows = self.load()
        table = pd.DataFrame(list(rows.values()))
        atomic_write(self.folder / CONSOLIDATED, lambda tmp: table.to_parquet(tmp, index=False))
        for path in files:
            path.unlink(missing_ok=True)
        self.pending = 0


# -- running the tasks --------------------------------------------------------------------
@contextmanager
def local_client(workers: int | None = None):
    """A :class:`distributed.LocalCluster` of ``workers`` one-thread processes (default: cores).

    The scheduler lets a task kill a worker once (``allowed-failures = 1``): it is run
    again on another worker, and if that worker dies too the row records the crash.
    Worker processes start with one BLAS thread (Dask's ``pre-spawn-environ``).
    """
    import logging

    import dask
    from distributed import Client, LocalCluster

    if workers is None:
        n = os.cpu_count() or 1
    else:
        n = check.integer_at_least("workers", workers, 1)
    with dask.config.set({"distributed.scheduler.allowed-failures": 1}):
        cluster = LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=":0",  # a free port, never a clash
            silence_logs=logging.ERROR,
        )
        client = Client(cluster)
    try:
        yield client
    finally:
        client.close()
        cluster.close()


def _crash_row(err: BaseException) -> dict:
    from distributed import KilledWorker

    if isinstance(err, KilledWorker):
        status = "worker_crash"
    elif isinstance(err, CancelledError):
        status = "cancelled"
    else:
        status = "error"
    row = empty_result()
    row.update(wall_time=math.nan, built="", status=status, message=f"{type(err).__name__}: {err}")
    return row


def run_tasks(
    tasks: list[Task],
    client,
    on_row: Callable[[Task, dict], None],
    progress: bool = True,
    task_fn: Callable = run_task,
) -> None:
    """Compute ``tasks`` on ``client`` (or in this process if it is ``"synchronous"``).

    ``on_row(task, row)`` is called in this process as each row finishes, in completion
    order. Each task is submitted with ``retries=1``; a task whose worker died (Dask's
    ``KilledWorker``) or that could not run becomes a row with its status and message.
    """
    from tqdm.auto import tqdm

    bar = tqdm(total=len(tasks), desc="sweep", unit="run", disable=not progress)
    try:
        if isinstance(client, str) and client == "synchronous":
            for t in tasks:
                on_row(t, task_fn(t.scenario, t.policy, t.steps))
                bar.update()
            return
        from distributed import as_completed

        futures = {
            client.submit(
                task_fn, t.scenario, t.policy, t.steps, key=f"sweep-{t.key}", retries=1, pure=False
            ): t
            for t in tasks
        }
        try:
            for fut in as_completed(futures):
                try:
                    row = fut.result()
                except (Exception, CancelledError) as err:  # KilledWorker, cancelled, unpicklable
                    row = _crash_row(err)
                on_row(futures.pop(fut), row)
                bar.update()
        finally:
            if futures:  # interrupted: stop what is still queued
                client.cancel(list(futures))
    finally:
        bar.close()


@contextmanager
def _client_for(client, workers):
    """The client to run on: given, connected to an address, or a new local cluster."""
    if client is None:
        with local_client(workers) as c:
            yield c
    elif isinstance(client, str) and client != "synchronous":
        from distributed import Client

        with Client(client) as c:
            yield c
    else:
        yield client


# -- the public function ------------------------------------------------------------------
def sweep(
    base: Scenario,
    grid: Mapping,
    steps: int,
    policies: Iterable[str] = ("switching", "fixed"),
    client=None,
    cache: str | Path | None = None,
    *,
    workers: int | None = None,
    progress: bool = True,
):
    """Run the closed loop of every grid point and policy; one row each, as a DataFrame.

    Parameters
    ----------
    base : Scenario or PlateScenario
        The scenario the grid varies. A
        :class:`~workbench.scenario.plate.PlateScenario` runs its rows
        (:func:`~workbench.sweeps.plate.run_plate_task`) in the same way, with the same
        ``client``, ``cache`` and ``workers``; its grid may hold ``aspect``
        (:math:`L_2/L_1`), ``steps`` may be None (the scenario's), a point whose scenario
        is refused raises before any run, and its columns are the grid's fields, then
        :data:`~workbench.sweeps.plate.PLATE_COLUMNS` (the same numbers as
        :func:`~workbench.sweeps.plate.sweep_plate`'s rows).
    grid : mapping of str to sequence
        Scenario field name → values, e.g. ``{"eta": [1.4, 1.6631], "transfer_weight":
        [1e-5, 1e-4]}``. The sweep runs the Cartesian product.
    steps : int
        Closed-loop samples of every run.
    policies : sequence of {"switching", "fixed"}
        ``"fixed"`` holds the actuator at the scenario's start position.
    client : None, distributed.Client, str
        ``None``: a temporary local cluster of ``workers`` single-thread processes (not
        started if every row is in the cache). A ``Client``: run on its cluster. An address
        such as ``"tcp://host:8786"``: connect to that scheduler. ``"synchronous"``: run
        in this process, one row after another (debugging, tiny grids).
    cache : path, optional
        Folder of finished rows. Rows found there are not computed again; new rows are
        written there as they finish.
    workers : int, optional
        Worker processes of the local cluster (default: the number of cores).
    progress : bool
        Show a progress bar (text in a terminal, a widget in Jupyter).

    Returns
    -------
    pandas.DataFrame
        One row per grid point and policy, in grid order: the grid fields, then
        :data:`COLUMNS`. ``df.attrs`` holds ``computed`` and ``reused`` (row counts),
        ``steps``, ``grid`` and the ``base`` scenario as TOML.

    Raises
    ------
    ValueError, TypeError
        For an unknown field (with "did you mean"), an empty or malformed grid, bad
        ``steps`` or ``policies``. Invalid *values* do not raise: their rows have
        ``status="invalid"`` and the reason in ``message``.
    """
    require_sweep_stack()
    import pandas as pd

    if isinstance(base, PlateScenario):  # a plate: its own plan and task, the same machinery
        return _plate_frame(base, grid, steps, policies, client, cache, workers, progress)
    checked = check_grid(grid)
    tasks = plan(base, checked, steps, policies)
    done, reused = _compute(tasks, client, cache, workers, progress, run_task)
    records = []
    for t in tasks:
        row = done[t.key]
        records.append({**t.point, **{c: row.get(c) for c in COLUMNS}, "policy": t.policy})
    df = pd.DataFrame.from_records(records, columns=[*checked, *COLUMNS])
    for c in COUNT_COLUMNS:  # counts stay integers; a failed run's are missing (<NA>)
        df[c] = df[c].astype("Int64")
    df.attrs.update(
        computed=len(tasks) - reused,
        reused=reused,
        steps=int(steps),
        grid={k: list(v) for k, v in checked.items()},
        base=base.to_toml(),
    )
    return df


def _compute(tasks, client, cache, workers, progress, task_fn):
    """Every task's row by key: from the cache, or computed on ``client`` and saved.

    Returns ``(rows, reused)``. The client (a local cluster if None) is only started if
    some row is not in the cache.
    """
    store = RowStore(cache) if cache is not None else None
    done: dict[str, dict] = store.load() if store is not None else {}
    reused = sum(t.key in done for t in tasks)
    todo = []
    for t in tasks:
        if t.key in done:
            continue
        if t.scenario is None:
            row = empty_result()
            row.update(wall_time=0.0, built="", status="invalid", message=t.error)
            done[t.key] = _finish(t, row, store)
        else:
            todo.append(t)

    if todo:
        with _client_for(client, workers) as c:
            run_tasks(
                todo,
                c,
                lambda t, row: done.__setitem__(t.key, _finish(t, row, store)),
                progress=progress,
                task_fn=task_fn,
            )
    if store is not None:
        store.consolidate()
    return done, reused


#: The columns of a plate row that count things.
PLATE_COUNT_COLUMNS = ("moves", "non_optimal_steps")


def _plate_frame(base, grid, steps, policies, client, cache, workers, progress):
    """A plate sweep's rows (:func:`~workbench.sweeps.plate.run_plate_task`) as a DataFrame."""
    import pandas as pd

    tasks = plan_plate(base, grid, steps, policies)
    done, reused = _compute(tasks, client, cache, workers, progress, run_plate_task)
    fields = list(check_plate_grid(grid))
    records = []
    for t in tasks:
        row = done[t.key]
        records.append({**t.point, **{c: row.get(c) for c in PLATE_COLUMNS}, "policy": t.policy})
    df = pd.DataFrame.from_records(records, columns=[*fields, *PLATE_COLUMNS])
    for c in PLATE_COUNT_COLUMNS:  # counts stay integers; a failed run's are missing (<NA>)
        df[c] = df[c].astype("Int64")
    df.attrs.update(
        computed=len(tasks) - reused,
        reused=reused,
        steps=int(tasks[0].steps),
        grid={k: list(v) for k, v in grid.items()},
        base=base.to_toml(),
    )
    return df


def _finish(task: Task, row: dict, store: RowStore | None) -> dict:
    """Label a computed row with its key, policy and steps; save it if there is a store."""
    row = {**row, "key": task.key, "policy": task.policy, "steps": task.steps}
    if store is not None and row["status"] not in TRANSIENT_STATUSES:
        store.save(row)
    return row


def benefit_of_moving(df):
    r"""Per grid point: fixed cost, switching cost and the relative benefit of moving.

    .. math::

        b = \frac{J_{cl}^{fixed} - J_{cl}^{switching}}{J_{cl}^{fixed}},

    positive where moving pays. Both runs start from the same scenario (the fixed run
    holds the arm at the start position). NaN where either run failed.
    """
    fields = [c for c in df.columns if c not in COLUMNS]
    ok = df[df["status"] == "ok"]
    wide = ok.pivot_table(index=fields, columns="policy", values="cost", aggfunc="first")
    for p in POLICIES:
        if p not in wide:
            raise ValueError(f"benefit_of_moving needs both policies; {p!r} has no ok rows")
    wide = wide.reindex(
        df[fields].drop_duplicates().set_index(fields).index
    )  # every point, NaN where a run failed
    wide["benefit"] = (wide["fixed"] - wide["switching"]) / wide["fixed"]
    return wide.reset_index()
