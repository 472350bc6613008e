"""The parser of ``python -m workbench``, and reading its command line.

:func:`build_parser` makes the parser: ``reproduce`` with an option per scenario field,
named by :func:`flag_of` and helped by :data:`~workbench.scenario.FIELD_HELP` with the
field's range (:func:`~workbench.scenario.ranges.field_range`), and ``sweep``
(:func:`workbench.cli.sweep.add_parser`). No option may be abbreviated.
:func:`normalize_argv` joins an option to a value that starts with "-", and
:func:`parse_args` has an unknown option refused by its subcommand, with a "did you mean".
"""

from __future__ import annotations

import argparse
import dataclasses
import difflib
import re

from workbench.core.parallel import MAX_JOBS_PER_CORE, max_jobs
from workbench.scenario import FIELD_HELP
from workbench.scenario.definition import Scenario, paper_scenario
from workbench.scenario.ranges import MAX_PRODUCT, field_range

#: Upper limit of --steps: 10^5 samples keep the recorded history below ~1 GiB.
MAX_STEPS = 100_000
#: Options that take no value.
_FLAGS = {"--no-progress", "--strict", "--debug", "-h", "--help"}
#: A value that starts with "-" but is a number or a list of numbers ("-9,9", "-inf,2").
_NEGATIVE_VALUE = re.compile(r"^-(\d|\.\d|inf|nan)", re.IGNORECASE)


def flag_of(field: str) -> str:
    """The command-line flag of a scenario field: ``u_bounds`` -> ``--u-bounds``."""
    return f"--{field.replace('_', '-')}"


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


def subparser(parser: argparse.ArgumentParser, name: str) -> argparse.ArgumentParser:
    """The parser of the subcommand ``name`` (``"reproduce"``, ``"sweep"``) of ``parser``."""
    return parser._subparsers._group_actions[0].choices[name]


def parse_args(parser: argparse.ArgumentParser, argv: list[str]) -> argparse.Namespace:
    """``parser.parse_args(argv)``, but an unknown option is refused by its subcommand.

    argparse leaves the options a subcommand does not know to the top-level parser,
    which prints its own usage; here the subcommand's parser refuses them, with its
    usage, exit code 2 and a "did you mean" (``--etaa 2``: ``--eta``).
    """
    args, unknown = parser.parse_known_args(argv)
    if not unknown:
        return args
    sub = subparser(parser, args.command)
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
