"""The checks of ``reproduce`` before the first file is written.

:func:`read_options` reads the scenario (the paper's or ``--scenario``'s, with the
options of its fields applied, :func:`scenario_from_args`), ``--steps`` and ``--jobs``;
:func:`check_run` checks every path the run writes, that the QP solvers are installed
(:func:`check_solvers`) and that the MPC is feasible from the start
(:func:`check_feasible_start`). A refused option is a :class:`BadInput` whose message
names the flag (:func:`flag_message`); nothing is written.
"""

from __future__ import annotations

import argparse
import dataclasses
import re

from workbench.cli.parser import MAX_STEPS, flag_of
from workbench.core.errors import SolveError
from workbench.core.parallel import MAX_JOBS_PER_CORE, max_jobs
from workbench.scenario.definition import Scenario, paper_scenario
from workbench.scenario.toml import load_scenario, scenario_from_dict


class BadInput(ValueError):
    """A refused option; the message names the flag."""


def _parse_value(text: str, default):
    if isinstance(default, tuple):
        if not text.strip():
            return []  # "--sensors ''": none
        items = text.replace(" ", "").split(",")
        empty = [i + 1 for i, v in enumerate(items) if not v]
        if empty:
            raise ValueError(f"item {empty[0]} is empty")
        return [float(v) for v in items]
    if isinstance(default, bool):
        return text.lower() in ("1", "true", "yes")
    if isinstance(default, int):
        return int(text)
    if isinstance(default, float):
        return float(text)
    return text


def flag_message(message: str) -> str:
    """Name the flag, not the field: 'u_bounds must ...' -> '--u-bounds must ...'."""
    for f in sorted(dataclasses.fields(Scenario), key=lambda f: -len(f.name)):
        if re.match(rf"{re.escape(f.name)}\b", message):
            return flag_of(f.name) + message[len(f.name) :]
    return message


def scenario_from_args(args: argparse.Namespace) -> Scenario:
    """The paper scenario, or the TOML file's, with the command-line overrides applied."""
    if args.scenario is not None:
        try:
            sc = load_scenario(args.scenario)
        except ValueError as err:
            raise BadInput(f"--scenario: {err}") from None
    else:
        sc = paper_scenario()
    overrides = {}
    for f in dataclasses.fields(Scenario):
        text = getattr(args, f"field_{f.name}")
        if text is None:
            continue
        try:
            overrides[f.name] = _parse_value(text, getattr(sc, f.name))
        except ValueError as err:
            why = f" ({err})" if "is empty" in str(err) else ""
            raise BadInput(f"{flag_of(f.name)}: cannot read {text!r}{why}") from None
    if not overrides:
        return sc
    try:
        return scenario_from_dict({**dataclasses.asdict(sc), **overrides})
    except ValueError as err:
        message = flag_message(str(err))
        if message.startswith("--start-position must be one of positions") and (
            "positions" in overrides and "start_position" not in overrides
        ):  # --positions without --start-position: the paper's 0.1 is no longer one
            message += (
                f"; give --start-position too, e.g. --start-position {overrides['positions'][0]:g}"
            )
        raise BadInput(message) from None


def read_steps(text: str) -> int:
    try:
        steps = int(text)
    except (TypeError, ValueError):
        raise BadInput(f"--steps must be an integer in [1, {MAX_STEPS}], got {text!r}") from None
    if not 1 <= steps <= MAX_STEPS:
        raise BadInput(f"--steps must be an integer in [1, {MAX_STEPS}], got {steps}")
    return steps


def check_solvers(sc: Scenario) -> None:
    """Refuse a run whose QP solvers are not installed."""
    import cvxpy as cp

    installed = set(cp.installed_solvers())
    if sc.mpc_solver.upper() not in installed:
        raise BadInput(
            f"--mpc-solver {sc.mpc_solver} is not installed; installed QP solvers: "
            + ", ".join(sorted(installed))
        )
    if "CLARABEL" not in installed:
        raise BadInput("DMOC needs the CLARABEL solver, which is not installed")


def read_jobs(text: str | None) -> int:
    from workbench.core.parallel import default_jobs

    if text is None:
        return default_jobs()
    try:
        jobs = int(text)
    except ValueError:
        jobs = 0
    if not 1 <= jobs <= max_jobs():
        raise BadInput(
            f"--jobs must be a whole number from 1 to {max_jobs()} ({MAX_JOBS_PER_CORE} x "
            f"the cores), got {text!r}"
        )
    return jobs


def check_feasible_start(sc: Scenario):
    """Solve the first MPC once, with the arm at its start; refuse an infeasible start.

    Returns the scenario's :class:`~workbench.policy.Study`, which the run re-uses.
    """
    from workbench.policy.switching import Study

    study = Study(sc)
    try:
        x = study.plant.modal_coordinates(
            study.plant.initial_state(sc.initial_condition), sc.n_modes
        )
        sol = study.mpc.solve(x, sc.start_position, fast=study.fast)
    except SolveError as err:
        raise BadInput(f"infeasible from the start: {err}") from None
    except ValueError as err:
        raise BadInput(flag_message(str(err))) from None
    if not sol.ok:
        raise BadInput(
            f"infeasible from the start: the MPC at --start-position {sc.start_position:g} "
            f"has no solution (status: {sol.status}). Hint: widen --u-bounds or "
            "--x-bounds, lengthen --horizon, soften the constraint (--slack-weight), or "
            "start where the actuator reaches every unstable mode (Remark 1)"
        )
    return study


def read_options(args: argparse.Namespace) -> tuple[Scenario, int, int]:
    """The scenario, the steps and the worker processes the options ask for, checked."""
    return scenario_from_args(args), read_steps(args.steps), read_jobs(args.jobs)


def check_run(args: argparse.Namespace, sc: Scenario):
    """The rest of the checks: every path the run writes, the solvers, a feasible start.

    Returns the built :class:`~workbench.policy.Study`. Writes nothing.
    """
    from workbench.core.outputs import check_output_file, check_output_folder

    try:
        check_output_folder(args.out, "--out")
        if args.save_scenario is not None:
            check_output_file(args.save_scenario, "--save-scenario", out=args.out)
    except ValueError as err:
        raise BadInput(str(err)) from None
    check_solvers(sc)
    return check_feasible_start(sc)


def preflight(args: argparse.Namespace) -> tuple:
    """Everything the run needs, checked before the first file is written.

    Returns the scenario, the steps, the worker processes and the built study.
    """
    sc, steps, jobs = read_options(args)
    return sc, steps, jobs, check_run(args, sc)
