"""Command line: ``python -m workbench reproduce --out DIR`` reproduces the paper's study.

Every scenario field can be overridden by an option of the same name
(``--kappa 0.2``, ``--positions 0.2,0.5,0.8``, ``--u-bounds -9,9``), or a whole scenario
loaded from a TOML file (``--scenario my.toml``); options given after it override the
file.

Before the first file is written the job checks everything the run needs: the scenario
file, the options and their limits (every number has a documented range,
:data:`~workbench.scenario.ranges.FIELD_LIMITS`, and the products of fields that feed the
solvers stay below :data:`~workbench.scenario.ranges.MAX_PRODUCT`), that the QP solvers
are installed, that the MPC is feasible from the start, and that every path the run
writes (``--out``, ``--save-scenario``) can be written (:mod:`workbench.cli.preflight`;
the parser is :mod:`workbench.cli.parser`). Bad input ends with exit code 2 and one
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

import datetime as _dt
import errno
import signal
import sys
import traceback
from pathlib import Path

from workbench.cli.startup import defer_scipy_stats

# python -m workbench calls exit_on_signals (workbench/__main__.py) before this import

defer_scipy_stats()  # before anything imports CVXPY: saves a second of every run

from workbench.cli import plate as plate_cli  # noqa: E402
from workbench.cli.parser import build_parser, normalize_argv, parse_args, subparser  # noqa: E402
from workbench.cli.preflight import BadInput, check_run, flag_message, read_options  # noqa: E402
from workbench.core.errors import SolveError  # noqa: E402
from workbench.core.outputs import DISK_ERRORS  # noqa: E402
from workbench.core.parallel import WorkerPool  # noqa: E402
from workbench.core.threads import blas_threads  # noqa: E402
from workbench.scenario.definition import Scenario  # noqa: E402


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
    :class:`~workbench.policy.Study` if :func:`~workbench.cli.preflight.preflight` built
    it. ``dmoc`` maps the names of :data:`~workbench.report.DMOC_FIGURES` to futures of
    their PNG bytes when they are rendered already (:func:`main` starts them before its
    checks).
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

    rep = subparser(parser, "reproduce")
    _SIGNALLED.clear()
    _STATE.clear()
    previous = signal.signal(signal.SIGTERM, _terminate)
    previous_int = signal.getsignal(signal.SIGINT)
    # a job started with & ignores Ctrl-C; None: a handler not set from Python, left alone
    catch_int = previous_int not in (signal.SIG_IGN, None)
    if catch_int:
        signal.signal(signal.SIGINT, _terminate)
    try:
        if plate_cli.is_plate_run(args):  # a plate scenario file (domain = "rectangle")
            return plate_cli.reproduce_plate(args, argv, rep.error, on_commit=_committed)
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
        message = " ".join(flag_message(str(err)).split())  # one line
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
