"""``reproduce --scenario FILE`` for a plate scenario (``domain = "rectangle"``, issue 25).

:func:`is_plate_run` tells from the file whether the run is the plate's; the bar's
scenario files and every bar code path stay as they were. :func:`reproduce_plate`
follows the bar's job: every check first (the file, the options, the paths it writes,
the solvers, a feasible start), then the runs, then the files, which appear together
with the summary last (:class:`~workbench.core.outputs.RunFolder`).

The options of the bar's scenario fields (``--kappa`` ...) do not apply to a plate
scenario and are refused, naming the option: a plate's numbers are set in its file.
``--steps`` overrides the file's ``steps``; the runs are done in this process.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import sys
import warnings
from pathlib import Path

from workbench.cli.parser import flag_of
from workbench.cli.preflight import BadInput, read_jobs, read_steps
from workbench.scenario.definition import Scenario
from workbench.scenario.plate import (
    PlateScenario,
    is_plate_file,
    load_plate_scenario,
    read_scenario_file,
)

PROG = "python -m workbench reproduce"


def is_plate_run(args) -> bool:
    """Whether ``--scenario`` names a plate scenario file (else the bar's path decides)."""
    if getattr(args, "scenario", None) is None:
        return False
    try:
        return is_plate_file(read_scenario_file(args.scenario))
    except (ValueError, TypeError):
        return False  # the bar's reading names the file's problem, as before


def _steps_given(argv: list[str]) -> bool:
    return any(a == "--steps" or a.startswith("--steps=") for a in argv)


def read_plate_options(args, argv: list[str]) -> tuple[PlateScenario, int]:
    """The plate scenario and the steps; a bar field's option is refused, named."""
    for f in dataclasses.fields(Scenario):
        if getattr(args, f"field_{f.name}", None) is not None:
            raise BadInput(
                f"{flag_of(f.name)} does not apply to a plate scenario (--scenario "
                f"{args.scenario}); set the plate's numbers in its file"
            )
    try:
        psc = load_plate_scenario(args.scenario)
    except ValueError as err:
        raise BadInput(f"--scenario: {err}") from None
    steps = read_steps(args.steps) if _steps_given(argv) else psc.steps
    read_jobs(args.jobs)  # checked as for the bar; the plate's runs share one process
    return psc, steps


def check_plate_run(args, psc: PlateScenario):
    """The paths, the solvers and a feasible start; returns the built PlateStudy."""
    import cvxpy as cp
    import numpy as np

    from workbench.core.outputs import check_output_file, check_output_folder
    from workbench.policy.nodes import NodalLineWarning
    from workbench.report.plate import plate_study

    try:
        check_output_folder(args.out, "--out")
        if args.save_scenario is not None:
            check_output_file(args.save_scenario, "--save-scenario", out=args.out)
    except ValueError as err:
        raise BadInput(str(err)) from None
    installed = set(cp.installed_solvers())
    for solver, what in ((psc.mpc_solver.upper(), "mpc_solver"), ("CLARABEL", "DMOC")):
        if solver not in installed:
            raise BadInput(
                f"--scenario: {what} needs the {solver} solver, which is not installed; "
                "installed: " + ", ".join(sorted(installed))
            )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NodalLineWarning)  # named below, one line each
        study = plate_study(psc)
    for text in study.warnings:
        print(f"{PROG}: warning: {' '.join(text.split())}", file=sys.stderr)
    x = study.model.project(psc.initial_condition)
    feasible = [
        p
        for p in psc.positions
        if study.mpc.solve(x, np.tile(p, (psc.horizon, 1)), fast=study.fast).ok
    ]
    if not feasible:
        raise BadInput(
            "--scenario: infeasible from the start: the MPC has no solution with the "
            "actuator at any candidate. Hint: widen u_bounds or x_bounds, lengthen the "
            "horizon, or move the candidates off the unstable modes' nodal lines (Remark 1)"
        )
    return study


def reproduce_plate(args, argv: list[str], refuse, on_commit=None) -> int:
    """The plate's job; ``refuse(message)`` ends it as a bad option (exit 2)."""
    from workbench import __version__
    from workbench.core.outputs import RunFolder, file_entries
    from workbench.core.threads import blas_threads
    from workbench.report.plate import (
        PLATE_FIGURES,
        plate_comparison,
        render_plate_figure,
        run_plate,
        write_plate_summary,
    )

    try:
        psc, steps = read_plate_options(args, argv)
        with blas_threads():
            study = check_plate_run(args, psc)
    except BadInput as err:
        refuse(" ".join(str(err).split()))
    result = run_plate(psc, steps, study)
    summary = plate_comparison(result)
    with RunFolder(Path(args.out)) as run:
        for name in PLATE_FIGURES:
            render_plate_figure(name, run.staged(name), result, summary)
        summary["run"] = {
            "version": __version__,
            "time": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
            "steps": steps,
            "files": file_entries(run.staged_files()),
        }
        write_plate_summary(summary, run.staging)
        placed = run.commit(on_commit=on_commit)
    if args.save_scenario is not None:
        psc.save(args.save_scenario)
    for path in placed:
        print(path)
    for p in summary["problems"]:
        print(f"{PROG}: warning: {p}", file=sys.stderr)
    return 3 if summary["problems"] and args.strict else 0


__all__ = ["check_plate_run", "is_plate_run", "read_plate_options", "reproduce_plate"]
