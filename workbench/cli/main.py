"""Command line: ``python -m workbench reproduce --out DIR`` reproduces the paper's study.

Every scenario field can be overridden by an option of the same name
(``--kappa 0.2``, ``--positions 0.2,0.5,0.8``, ``--u-bounds -9,9``), or a whole scenario
loaded from a TOML file (``--scenario my.toml``); options given after it override the
file.

Before the first file is written the job checks everything the run needs: the scenario
file, the options and their limits (every number has a documented range,
:data:`~workbench.scenario.FIELD_LIMITS`, and the products of fields that feed the
solvers stay below :data:`~workbench.scenario.MAX_PRODUCT`), that the QP solvers are
installed, that the MPC is feasible from the start, and that every path the run writes
(``--out``, ``--save-scenario``) can be written. Bad input ends with exit code 2 and one
line naming the option. A write the system refuses (a full disk, a quota, a read-only
file system) ends with exit code 1 and one line naming the folder and the cause; an
unexpected internal error prints one line and exit code 1 (``--debug`` shows the
traceback). The files appear together, with the summary last (:mod:`workbench.core.outputs`).

A closed loop that went wrong (:func:`workbench.report.run_problems`: it does not
stabilize, ends with a growing norm, has non-optimal MPC solves or fallbacks, or
violates the constraint beyond its slack) is named on stderr, as well as at the top of
``summary.md`` and in ``summary.json``. The run did what was asked, so it exits with 0;
``--strict`` makes it exit with 3. No option may be abbreviated, and an unknown one is
refused by its subcommand with a "did you mean" (exit code 2).

SIGINT and SIGTERM stop the job at any moment with exit code 130 or 143 and no
traceback, leaving the output folder as it was; once the new run is committed (its files
renamed into place), the job ends with 0 whatever signal follows.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime as _dt
import difflib
import errno
import re
import signal
import sys
import traceback
from pathlib import Path

from workbench.cli.startup import defer_scipy_stats

# python -m workbench calls exit_on_signals (workbench/__main__.py) before this import

defer_scipy_stats()  # before anything imports CVXPY: saves a second of every run

from workbench.core.errors import SolveError  # noqa: E402
from workbench.core.outputs import DISK_ERRORS  # noqa: E402
from workbench.core.parallel import MAX_JOBS_PER_CORE, WorkerPool, max_jobs  # noqa: E402
from workbench.core.threads import blas_threads  # noqa: E402
from workbench.scenario import FIELD_HELP  # noqa: E402
from workbench.scenario.definition import (  # noqa: E402
    MAX_PRODUCT,
    Scenario,
    field_range,
    load_scenario,
    paper_scenario,
    scenario_from_dict,
)

#: Upper limit of --steps: 10^5 samples keep the recorded history below ~1 GiB.
MAX_STEPS = 100_000
#: Options that take no value.
_FLAGS = {"--no-progress", "--strict", "--debug", "-h", "--help"}
#: A value that starts with "-" but is a number or a list of numbers ("-9,9", "-inf,2").
_NEGATIVE_VALUE = re.compile(r"^-(\d|\.\d|inf|nan)", re.IGNORECASE)


class BadInput(ValueError):
    """A refused option; the message names the flag."""


def flag_of(field: str) -> str:
    """The command-line flag of a scenario field: ``u_bounds`` -> ``--u-bounds``."""
    return f"--{field.replace('_', '-')}"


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


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m workbench",
        allow_abbrev=False,  # "--step 100" must not be taken as --steps
        description="DMOC + modal MPC workbench: reproduce the paper's simulation study.",
        epilog=(
            "Every option of the main job, including one per scenario field, is listed by "
            "'python -m workbench reproduce --help'. Example: python -m workbench reproduce "
            "--out figures --eta 2.0 --positions 0.2,0.5,0.8 --start-position 0.2"
        ),
    )
    sub = parser.add_subparsers(dest="command", required=True)
    rep = sub.add_parser(
        "reproduce",
        allow_abbrev=False,
        usage="python -m workbench reproduce [--out DIR] [--steps N] [--scenario FILE] "
        "[--FIELD VALUE ...] (see --help)",
        help="run the paper study and write Figs. 2-5, the constraint history and a summary",
        description=(
            "Run the switching policy (30) and the actuator fixed at each prespecified "
            "position, then write Fig. 2 (DMOC transfer), the energy behaviour of the "
            "variational integrator, Figs. 3-5, the constraint at ζ_c and summary.md/.json."
        ),
        epilog=(
            "Limits: every scenario number has the range its option shows; besides, each "
            "product of fields that feeds a solver (Q S^2, R U^2, du_weight (2U)^2, "
            "slack_weight S, slack_quadratic_weight S^2 with S and U the state's and the "
            "input's scales; the slowest mode's growth exp(lambda_0 dt horizon) over the "
            "horizon; the arm's force scale F = M l/T^2 + C l/T + K l with T = dmoc_steps "
            f"dt, and transfer_weight F^2 T) must be at most {MAX_PRODUCT:g}. Bad input "
            "exits with 2 and one line naming the option, before anything is written; a "
            "refused write (full disk, quota, read-only) exits with 1 and one line naming "
            "the folder and the cause; SIGINT and SIGTERM exit with 130 and 143; "
            "--strict exits with 3 if a closed loop went wrong."
        ),
    )
    rep.add_argument("--out", default="figures", help="output folder (default: figures)")
    rep.add_argument(
        "--steps",
        default="250",
        help=f"closed-loop samples, 1 to {MAX_STEPS} (default 250 = 4 time units)",
    )
    rep.add_argument("--scenario", help="load the scenario from a TOML file")
    rep.add_argument(
        "--save-scenario",
        help="also write the scenario used as TOML, after the run (its folder must exist, "
        "or be --out)",
    )
    rep.add_argument(
        "--jobs",
        default=None,
        help="worker processes for the closed loops and the figures, 1 to "
        f"{MAX_JOBS_PER_CORE} x the cores ({max_jobs()} here) (default: the cores this "
        "process may use; 1 runs everything in this process)",
    )
    rep.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    rep.add_argument(
        "--strict",
        action="store_true",
        help="exit with 3 if a closed loop went wrong (did not stabilize, ended with a "
        "growing norm, had non-optimal MPC solves or fallbacks, or violated the "
        "constraint beyond its slack); without it such a run still exits with 0, and "
        "names the problems in summary.md, summary.json and on stderr",
    )
    rep.add_argument(
        "--debug", action="store_true", help="show the traceback of an internal error"
    )
    group = rep.add_argument_group(
        "scenario fields (each default is the paper's value or the workbench's choice, as said)"
    )
    paper = paper_scenario()
    for f in dataclasses.fields(Scenario):
        default = getattr(paper, f.name)
        shown = ",".join(f"{v:g}" for v in default) if isinstance(default, tuple) else default
        limits = field_range(f.name)
        group.add_argument(
            flag_of(f.name),
            dest=f"field_{f.name}",
            metavar=type(default).__name__.upper(),
            help=f"{FIELD_HELP[f.name]}{'; ' + limits if limits else ''} (default {shown})",
        )
    from workbench.cli import (
        sweep as sweep_cli,  # python -m workbench sweep: parameter sweeps on Dask
    )

    sweep_cli.add_parser(sub)
    return parser


def _subparser(parser: argparse.ArgumentParser, name: str) -> argparse.ArgumentParser:
    return parser._subparsers._group_actions[0].choices[name]


def _reproduce_parser(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    return _subparser(parser, "reproduce")


def parse_args(parser: argparse.ArgumentParser, argv: list[str]) -> argparse.Namespace:
    """``parser.parse_args(argv)``, but an unknown option is refused by its subcommand.

    argparse leaves the options a subcommand does not know to the top-level parser,
    which prints its own usage; here the subcommand's parser refuses them, with its
    usage, exit code 2 and a "did you mean" (``--etaa 2``: ``--eta``).
    """
    args, unknown = parser.parse_known_args(argv)
    if not unknown:
        return args
    sub = _subparser(parser, args.command)
    message = "unrecognized arguments: " + " ".join(unknown)
    options = [o for a in sub._actions for o in a.option_strings if o.startswith("--")]
    for token in unknown:
        if token.startswith("-"):
            close = difflib.get_close_matches(token.split("=", 1)[0], options, n=1)
            if close:
                message += f" (did you mean {close[0]}?)"
            break
    sub.error(message)


def normalize_argv(argv: list[str]) -> list[str]:
    """Join an option and a value that starts with "-": ``--u-bounds -9,9`` -> ``--u-bounds=-9,9``.

    argparse reads "-9,9" as an option of its own; the help shows ``--u-bounds -9,9``.
    """
    out, i = [], 0
    while i < len(argv):
        token = argv[i]
        nxt = argv[i + 1] if i + 1 < len(argv) else None
        if (
            token.startswith("--")
            and "=" not in token
            and token not in _FLAGS
            and nxt is not None
            and _NEGATIVE_VALUE.match(nxt)
        ):
            out.append(f"{token}={nxt}")
            i += 2
            continue
        out.append(token)
        i += 1
    return out


def _flag_message(message: str) -> str:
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
        message = _flag_message(str(err))
        if message.startswith("--start-position must be one of positions") and (
            "positions" in overrides and "start_position" not in overrides
        ):  # --positions without --start-position: the paper's 0.1 is no longer one
            message += (
                f"; give --start-position too, e.g. --start-position {overrides['positions'][0]:g}"
            )
        raise BadInput(message) from None


def _steps(text: str) -> int:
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


def _jobs(text: str | None) -> int:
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
        raise BadInput(_flag_message(str(err))) from None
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
    return scenario_from_args(args), _steps(args.steps), _jobs(args.jobs)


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


def reproduce(
    sc: Scenario,
    out: Path,
    steps: int,
    progress: bool = True,
    jobs: int = 1,
    study=None,
    dmoc: dict | None = None,
    on_summary=None,
) -> list[Path]:
    """Run the study for ``sc`` and write every figure and the summary into ``out``.

    The closed loops and the figures are independent pieces of work: ``jobs`` forked
    workers do them (:mod:`workbench.core.parallel`); the DMOC figures while the loops run,
    the study's figures once the loops are done. ``study`` is the scenario's
    :class:`~workbench.policy.Study` if :func:`preflight` built it. ``dmoc`` maps the
    names of :data:`~workbench.report.DMOC_FIGURES` to futures of their PNG bytes when
    they are rendered already (:func:`main` starts them before its checks).
    ``on_summary``, if given, is called with the summary once the files are in place.

    The files are rendered into a staging folder inside ``out`` and appear together at
    the end (:class:`~workbench.core.outputs.RunFolder`), the summary last. The summary lists
    every file with its SHA-256, the scenario, the workbench version and the time.
    """
    from workbench import __version__, report
    from workbench.core.outputs import RunFolder, atomic_write_bytes, file_entries
    from workbench.policy.switching import Study

    study = report.prepared(Study(sc) if study is None else study)
    with RunFolder(out) as run, WorkerPool(jobs, study=study) as pool:
        stage = run.staging
        figures = []
        if dmoc is None:
            figures = [
                pool.submit(report.render_dmoc_figure, name, run.staged(name), sc)
                for name in report.DMOC_FIGURES
            ]
        _raise_failed(figures)  # a figure that could not be written (a full disk): stop now
        loops = {r: pool.submit(report.study_run, r, steps) for r in report.study_runs(sc)}
        result = report.assemble(sc, steps, report.collect(loops, progress))
        _stop_if_signalled()
        summary = report.comparison(result)
        figures += [
            pool.submit(report.render_study_figure, name, run.staged(name), result, summary)
            for name in report.STUDY_FIGURES
        ]
        for name in dmoc or ():  # rendered meanwhile in the background: write them now
            atomic_write_bytes(run.staged(name), dmoc[name].result())
        for future in figures:
            future.result()
        summary["run"] = {
            "version": __version__,
            "time": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
            "steps": steps,
            "files": file_entries(run.staged_files()),
        }
        report.write_summary(summary, stage)
        _stop_if_signalled()
        placed = run.commit(on_commit=_committed)
    if on_summary is not None:
        on_summary(summary)
    return placed


#: Exit status of ``reproduce --strict`` when a closed loop went wrong.
EXIT_PROBLEMS = 3


def report_problems(problems: list[dict], strict: bool) -> int:
    """Name every problem of the run's closed loops on stderr; return the exit status.

    The run did what was asked, so it exits with 0 whatever its loops did, unless
    ``strict`` (``--strict``): then a problem makes it :data:`EXIT_PROBLEMS`.
    """
    for p in problems:
        print(
            f"python -m workbench reproduce: warning: {p['run']} {p['message']}",
            file=sys.stderr,
        )
    if problems:
        runs = len({p["run"] for p in problems})
        print(
            f"python -m workbench reproduce: {runs} closed loop{'s' if runs > 1 else ''} "
            "went wrong (see the top of summary.md)"
            + (f"; exit status {EXIT_PROBLEMS} (--strict)" if strict else ""),
            file=sys.stderr,
        )
    return EXIT_PROBLEMS if problems and strict else 0


def _raise_failed(futures) -> None:
    """Raise the error of the first of ``futures`` that has failed already; never wait."""
    for future in futures:
        if future.done() and future.exception() is not None:
            raise future.exception()


#: the signals received during this run (see :func:`_terminate`)
_SIGNALLED: list[int] = []
#: "committed": the run's files are in place; "ending": main is reporting how it ended.
#: In either state a signal is remembered but no longer stops anything.
_STATE: set[str] = set()


def _committed() -> None:
    _STATE.add("committed")


def _terminate(signum, frame):
    """Stop the run (SIGINT, SIGTERM): raise KeyboardInterrupt, and remember the signal.

    Once the run is committed, or once :func:`main` reports how it ended, the signal is
    only remembered: the job ends as it was going to (exit 0 after a commit).

    Python drops an exception raised in an at-fork hook ("Exception ignored in ..."),
    and that is where this handler runs when the signal arrives while a pool forks its
    workers. So the run also checks :data:`_SIGNALLED` (:func:`_stop_if_signalled`)
    after its loops and before it places its files.
    """
    _SIGNALLED.append(signum)
    if not _STATE:
        raise KeyboardInterrupt(f"signal {signum}")


def _stop_if_signalled() -> None:
    if _SIGNALLED:
        raise KeyboardInterrupt(f"signal {_SIGNALLED[0]}")


def _folder_of(err: OSError, out: Path) -> Path:
    """The folder a refused write was for: the output folder for its staging folder."""
    if not err.filename:
        return out
    folder = Path(err.filename).parent
    while folder.name.startswith(".staging-"):
        folder = folder.parent
    return folder


def _internal_error(err: BaseException, debug: bool) -> int:
    if debug:
        traceback.print_exception(err)
    print(
        f"python -m workbench reproduce: internal error: {type(err).__name__}: "
        f"{' '.join(str(err).split())} (run again with --debug for the traceback)",
        file=sys.stderr,
    )
    return 1


def main(argv: list[str] | None = None, *, restore_signals: bool = True) -> int:
    """Run the command line; return the exit status.

    ``restore_signals=False`` (``python -m workbench``) leaves SIGINT and SIGTERM ignored
    on return instead of restoring the caller's handlers: the status is decided, and a
    signal between the return and the process's exit must not change it.
    """
    parser = build_parser()
    argv = normalize_argv(list(sys.argv[1:] if argv is None else argv))
    args = parse_args(parser, argv)
    if args.command == "sweep":
        from workbench.cli import sweep as sweep_cli

        try:
            return sweep_cli.main(args)  # it handles SIGINT and SIGTERM itself
        finally:
            if not restore_signals:
                signal.signal(signal.SIGTERM, signal.SIG_IGN)
                signal.signal(signal.SIGINT, signal.SIG_IGN)

    rep = _reproduce_parser(parser)
    _SIGNALLED.clear()
    _STATE.clear()
    previous = signal.signal(signal.SIGTERM, _terminate)
    previous_int = signal.getsignal(signal.SIGINT)
    # a job started with & ignores Ctrl-C; None: a handler not set from Python, left alone
    catch_int = previous_int not in (signal.SIG_IGN, None)
    if catch_int:
        signal.signal(signal.SIGINT, _terminate)
    try:
        try:
            sc, steps, jobs = read_options(args)
        except BadInput as err:
            rep.error(" ".join(str(err).split()))
        # With workers, the DMOC transfer table and figures need only the scenario: a
        # worker solves and renders them (in memory) while this process checks the run and
        # builds the rest of the study, on the core that would be idle. Matplotlib is
        # imported first, once, for every worker forked from here.
        from workbench import report
        from workbench.policy.switching import transfer_table

        if jobs > 1:
            report.import_plotting()
        with WorkerPool(1, background=jobs > 1) as side:
            table = dmoc = None
            if side.parallel:  # the study's transfer table first: the loops wait for it
                table = side.submit(transfer_table, sc)
                dmoc = {n: side.submit(report.dmoc_png, n, sc) for n in report.DMOC_FIGURES}
            try:
                with blas_threads():  # the checks build the MPC: small dense work
                    study = check_run(args, sc)
            except BadInput as err:
                rep.error(" ".join(str(err).split()))
            if table is not None:
                study.with_table(table.result())
            summaries: list[dict] = []
            written = reproduce(
                sc,
                Path(args.out),
                steps,
                not args.no_progress,
                jobs,
                study,
                dmoc,
                on_summary=summaries.append,
            )
        if args.save_scenario is not None:
            sc.save(args.save_scenario)
        _STATE.add("ending")
        for path in written:
            print(path)
        return report_problems(summaries[0]["problems"], args.strict)
    except KeyboardInterrupt:
        _STATE.add("ending")
        if "committed" in _STATE:  # a KeyboardInterrupt of another origin, after the commit
            return 0
        print(
            "python -m workbench reproduce: interrupted; the output folder holds the earlier "
            "run, as it was",
            file=sys.stderr,
        )
        return 128 + (_SIGNALLED[0] if _SIGNALLED else signal.SIGINT)
    except (ValueError, SolveError) as err:
        _STATE.add("ending")
        message = " ".join(_flag_message(str(err)).split())  # one line
        print(f"python -m workbench reproduce: error: {message}", file=sys.stderr)
        return 2
    except OSError as err:
        _STATE.add("ending")
        if err.errno not in DISK_ERRORS:
            return _internal_error(err, args.debug)
        name = errno.errorcode.get(err.errno, str(err.errno))
        if "committed" in _STATE:
            kept = "the run's files are in place, only this one is missing"
        else:
            kept = "the output folder holds the earlier run, as it was"
        print(
            f"python -m workbench reproduce: error: cannot write into "
            f"{str(_folder_of(err, Path(args.out)))!r}: {err.strerror} ({name}); {kept}",
            file=sys.stderr,
        )
        return 1
    except Exception as err:  # noqa: BLE001 (one line, not a traceback, for a user)
        _STATE.add("ending")
        return _internal_error(err, args.debug)
    finally:
        _STATE.add("ending")
        if restore_signals:
            signal.signal(signal.SIGTERM, previous)
            if catch_int:
                signal.signal(signal.SIGINT, previous_int)
        else:
            signal.signal(signal.SIGTERM, signal.SIG_IGN)
            signal.signal(signal.SIGINT, signal.SIG_IGN)


if __name__ == "__main__":
    sys.exit(main(restore_signals=False))
