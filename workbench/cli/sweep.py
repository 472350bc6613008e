"""``python -m workbench sweep``: a parameter sweep on Dask, written to a folder.

::

    python -m workbench sweep --grid transfer_weight=1e-7:1e-3:5:log --grid arm_mass=10,100,1000 \\
        --steps 125 --out sweeps/w_by_M [--workers 2 | --scheduler tcp://host:8786] \\
        [--policies switching,fixed] [--scenario base.toml]

writes into ``--out``:

* ``results.parquet``, ``results.csv``: one row per grid point and policy
  (:func:`workbench.sweeps.sweep`);
* ``sweep.toml`` (the base scenario) and ``sweep.json`` (grid, steps, policies, versions,
  the command line, row counts);
* ``cost.png`` (closed-loop cost per policy) and ``benefit.png`` (benefit of moving, when
  both policies run) over the first two grid fields;
* ``rows/``: the finished rows. Running the same command again computes only the rows
  that are missing (after Ctrl-C, a crash, or a grid that grew).

Every file is written to a temporary name in ``--out`` and renamed. Bad input stops the
command before it writes anything, with exit status 2 and one line on stderr.
"""

from __future__ import annotations

import argparse
import dataclasses
import errno
import json
import signal
import sys
from pathlib import Path

import numpy as np

from workbench import __version__
from workbench.core.outputs import DISK_ERRORS, atomic_write
from workbench.core.parallel import MAX_JOBS_PER_CORE, max_jobs
from workbench.policy.switching import POLICIES
from workbench.scenario.definition import Scenario, paper_scenario
from workbench.scenario.plate import (
    PlateScenario,
    is_plate_file,
    load_plate_scenario,
    read_scenario_file,
)
from workbench.scenario.toml import load_scenario
from workbench.sweeps.plate import ASPECT, check_plate_grid
from workbench.sweeps.runner import (
    RowStore,
    check_grid,
    plan,
    plan_plate,
    require_sweep_stack,
    sweep,
)

_PROTOCOLS = ("tcp://", "tls://", "inproc://", "ucx://", "ws://", "wss://")


def add_parser(sub) -> argparse.ArgumentParser:
    """Register the ``sweep`` subcommand on ``sub`` (the main parser's subparsers)."""
    p = sub.add_parser(
        "sweep",
        allow_abbrev=False,  # "--step" must not be taken as --steps
        help="run a parameter sweep of closed loops on Dask; write results and heat maps",
        description=(
            "Run the closed loop of every point of a Cartesian grid of scenario fields, for "
            "each policy, on a local Dask cluster or an existing one; write results.parquet/"
            ".csv, the scenario and versions, and heat maps of the cost and of the benefit "
            "of moving. Re-running the same command computes only the missing rows."
        ),
        epilog=(
            "GRID: FIELD=v1,v2,... or FIELD=start:stop:num (linspace) or "
            "FIELD=start:stop:num:log (geomspace). Tuple fields take entries joined by '/', "
            "e.g. u_bounds=-9/9,-5/5. Example: python -m workbench sweep --grid "
            "transfer_weight=1e-7:1e-3:5:log --grid arm_mass=10,100,1000 --steps 125 "
            "--out sweep_w_M"
        ),
    )
    p.add_argument("--grid", action="append", metavar="FIELD=VALUES", required=True)
    p.add_argument("--steps", type=int, default=125, help="closed-loop samples (default 125)")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument(
        "--workers",
        type=int,
        help=f"local worker processes, 1 to {MAX_JOBS_PER_CORE} x the cores (default: cores)",
    )
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run on an existing Dask scheduler (tcp://host:port), or 'synchronous' "
        "to run in this process",
    )
    p.add_argument("--policies", default="switching,fixed", help="default: switching,fixed")
    p.add_argument("--scenario", type=Path, help="base scenario TOML (default: the paper's)")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    return p


def _parse_one(name: str, text: str, default):
    if isinstance(default, tuple):
        return tuple(float(v) for v in text.split("/"))
    if isinstance(default, bool):
        if text.lower() not in ("true", "false", "1", "0"):
            raise ValueError(text)
        return text.lower() in ("true", "1")
    if isinstance(default, int):
        return int(text)
    if isinstance(default, float):
        return float(text)
    return text


def parse_grid_option(option: str, base=None) -> tuple[str, list]:
    """``FIELD=v1,v2`` or ``FIELD=start:stop:num[:log]`` → (field, values).

    With a :class:`~workbench.scenario.plate.PlateScenario` ``base`` the fields are the
    plate's, and ``aspect`` (:math:`L_2/L_1`, a float).
    """
    if "=" not in option:
        raise ValueError(f"--grid {option!r}: expected FIELD=VALUES")
    name, spec = (s.strip() for s in option.split("=", 1))
    if isinstance(base, PlateScenario):
        check_plate_grid({name: [0]})
        default = 1.0 if name == ASPECT else getattr(base, name)
    else:
        check_grid({name: [0]})  # the field name, with "did you mean"
        default = getattr(paper_scenario(), name)
    try:
        if ":" in spec and not isinstance(default, str):
            parts = spec.split(":")
            if len(parts) not in (3, 4) or (len(parts) == 4 and parts[3] != "log"):
                raise ValueError
            start, stop, num = float(parts[0]), float(parts[1]), int(parts[2])
            if num < 1:
                raise ValueError
            space = np.geomspace if len(parts) == 4 else np.linspace
            # 12 significant digits: geomspace(1e-7, 1e-3, 5) gives 1e-06, not
            # 1.0000000000000002e-06, so a value typed by hand is the same grid point (row key)
            values = [float(f"{v:.12g}") for v in space(start, stop, num)]
            if isinstance(default, int) and not isinstance(default, bool):
                if any(v != round(v) for v in values):
                    raise ValueError
                values = [int(round(v)) for v in values]
            elif not isinstance(default, float):
                raise ValueError
        else:
            items = [v.strip() for v in spec.split(",")]
            if not all(items):
                raise ValueError(f"--grid {option!r}: an item of {name} is empty")
            values = [_parse_one(name, v, default) for v in items]
    except ValueError as err:
        if "is empty" in str(err):
            raise
        kind = type(default).__name__
        raise ValueError(
            f"--grid {option!r}: cannot read the values of {name} ({kind}); use "
            "v1,v2,... or start:stop:num[:log]"
        ) from None
    return name, values


def _fail(message: str) -> int:
    print(f"python -m workbench sweep: error: {message}", file=sys.stderr)
    return 2


def _is_plate_file(path) -> bool:
    """Whether ``path`` is a plate scenario file (else the bar's reading names its problem)."""
    try:
        return is_plate_file(read_scenario_file(path))
    except (ValueError, TypeError):
        return False


def _check(args):
    """Everything the run needs, checked before the first file is written."""
    plate = args.scenario is not None and _is_plate_file(args.scenario)
    base = load_plate_scenario(args.scenario) if plate else None
    grid: dict[str, list] = {}
    for option in args.grid:
        name, values = parse_grid_option(option, base)
        if name in grid:
            raise ValueError(f"--grid {name} is given twice")
        grid[name] = values
    policies = tuple(p.strip() for p in args.policies.split(",") if p.strip())
    if plate:  # steps, policies, and every point's scenario
        plan_plate(base, grid, args.steps, policies)
    else:
        check_grid(grid)
        base = load_scenario(args.scenario) if args.scenario else paper_scenario()
        plan(base, grid, args.steps, policies)  # steps, policies, and every point's scenario
    if args.workers is not None and not 1 <= args.workers <= max_jobs():
        raise ValueError(
            f"--workers must be from 1 to {max_jobs()} ({MAX_JOBS_PER_CORE} x the cores), "
            f"got {args.workers}"
        )
    if args.scheduler is not None and args.workers is not None:
        raise ValueError("--workers is for the local cluster; do not give it with --scheduler")
    s = args.scheduler
    if s is not None and s != "synchronous" and not s.startswith(_PROTOCOLS):
        raise ValueError(f"--scheduler {s!r}: expected an address like tcp://host:8786")
    if args.out.exists() and not args.out.is_dir():
        raise ValueError(f"--out {args.out} exists and is not a folder")
    return base, grid, policies


def _write_text(path: Path, text: str) -> Path:
    return atomic_write(path, lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))


def _write_figure(path: Path, fig) -> Path:
    return atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", dpi=120))


def _metadata(base: Scenario, grid, policies, args, df=None) -> str:
    import dask
    import distributed

    data = {
        "workbench": __version__,
        "dask": dask.__version__,
        "distributed": distributed.__version__,
        "grid": grid,
        "steps": args.steps,
        "policies": list(policies),
        "scheduler": args.scheduler or f"LocalCluster({args.workers or 'cores'} workers)",
        "command": ["python", "-m", "workbench", *sys.argv[1:]],
        "scenario": {f.name: getattr(base, f.name) for f in dataclasses.fields(base)},
    }
    if df is not None:
        data["rows"] = {
            "total": len(df),
            "computed": df.attrs["computed"],
            "reused": df.attrs["reused"],
            "by_status": {k: int(v) for k, v in df["status"].value_counts().items()},
        }
    return json.dumps(data, indent=2, default=str) + "\n"


#: the signals received during this sweep (SIGTERM stops it as Ctrl-C does)
_SIGNALLED: list[int] = []


def _stop(signum, frame):
    _SIGNALLED.append(signum)
    if len(_SIGNALLED) == 1:  # once: the sweep is stopping already
        raise KeyboardInterrupt(f"signal {signum}")


def main(args: argparse.Namespace) -> int:
    """Run the ``sweep`` subcommand; return the exit status.

    SIGINT and SIGTERM stop it with 130 or 143 and one line; the finished rows stay in
    ``rows/``. A write the machine refuses (:data:`~workbench.core.outputs.DISK_ERRORS`: a
    full disk, a quota, a read-only file system) ends with exit status 1 and one line
    naming the file and the cause.
    """
    _SIGNALLED.clear()
    previous = signal.signal(signal.SIGTERM, _stop)
    previous_int = signal.getsignal(signal.SIGINT)
    catch_int = previous_int not in (signal.SIG_IGN, None)
    if catch_int:
        signal.signal(signal.SIGINT, _stop)
    try:
        return _checked(args)
    except KeyboardInterrupt:  # outside the computation of the rows
        print("python -m workbench sweep: interrupted", file=sys.stderr)
        return 128 + (_SIGNALLED[0] if _SIGNALLED else signal.SIGINT)
    finally:
        signal.signal(signal.SIGTERM, previous)
        if catch_int:
            signal.signal(signal.SIGINT, previous_int)


def _checked(args: argparse.Namespace) -> int:
    try:
        return _run(args)
    except OSError as err:
        if err.errno not in DISK_ERRORS:
            raise
        name = errno.errorcode.get(err.errno, str(err.errno))
        print(
            f"python -m workbench sweep: error: cannot write {err.filename or str(args.out)!r}: "
            f"{err.strerror} ({name}); run the same command again to finish",
            file=sys.stderr,
        )
        return 1


def _run(args: argparse.Namespace) -> int:
    try:
        require_sweep_stack()
        base, grid, policies = _check(args)
    except (ValueError, TypeError, ImportError) as err:
        return _fail(str(err))
    client = args.scheduler  # None: a local cluster of --workers processes
    if client is not None and client != "synchronous":
        from distributed import Client

        try:
            client = Client(client, timeout="10s")
        except OSError as err:
            return _fail(f"--scheduler {args.scheduler}: cannot connect ({err})")
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    rows = out / "rows"
    _write_text(out / "sweep.toml", base.to_toml())
    _write_text(out / "sweep.json", _metadata(base, grid, policies, args))
    try:
        df = sweep(
            base,
            grid,
            args.steps,
            policies,
            client=client,
            cache=rows,
            workers=args.workers,
            progress=not args.no_progress,
        )
    except KeyboardInterrupt:
        saved = len(RowStore(rows).load())
        print(
            f"interrupted: {saved} finished rows are saved in {rows}; run the same command "
            "again to compute only the missing ones",
            file=sys.stderr,
        )
        return 128 + (_SIGNALLED[0] if _SIGNALLED else signal.SIGINT)  # 130 or 143
    finally:
        if client is not None and not isinstance(client, str):
            client.close()
    written = [
        atomic_write(out / "results.parquet", lambda tmp: df.to_parquet(tmp, index=False)),
        atomic_write(out / "results.csv", lambda tmp: df.to_csv(tmp, index=False)),
        _write_text(out / "sweep.json", _metadata(base, grid, policies, args, df)),
        out / "sweep.toml",
    ]
    from workbench.plots import sweep as plots

    if (df["status"] == "ok").any():
        written.append(_write_figure(out / "cost.png", plots.plot_cost_map(df)))
        ok = df[df["status"] == "ok"]
        if set(POLICIES) <= set(ok["policy"]):  # not e.g. from a start on a nodal line
            written.append(_write_figure(out / "benefit.png", plots.plot_benefit_map(df)))
    for path in written:
        print(path)
    counts = ", ".join(f"{k}: {v}" for k, v in df["status"].value_counts().items())
    print(
        f"{len(df)} rows ({counts}); computed {df.attrs['computed']}, "
        f"reused {df.attrs['reused']} from {rows}"
    )
    return 0
