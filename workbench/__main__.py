"""Command line: ``python -m workbench reproduce --out DIR`` reproduces the paper's study.

Every scenario field can be overridden by an option of the same name
(``--kappa 0.2``, ``--positions 0.2,0.5,0.8``), or a whole scenario loaded from a TOML
file (``--scenario my.toml``); options given after it override the file.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

from .scenario import FIELD_HELP, Scenario, load_scenario, paper_scenario, scenario_from_dict


def _parse_value(text: str, default):
    if isinstance(default, tuple):
        return [float(v) for v in text.replace(" ", "").split(",") if v]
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
        help="run the paper study and write Figs. 2-5, the constraint history and a summary",
        description=(
            "Run the switching policy (30) and the actuator fixed at each prespecified "
            "position, then write Fig. 2 (DMOC transfer), the energy behaviour of the "
            "variational integrator, Figs. 3-5, the constraint at ζ_c and summary.md/.json."
        ),
    )
    rep.add_argument("--out", type=Path, default=Path("figures"), help="output folder")
    rep.add_argument(
        "--steps", type=int, default=250, help="closed-loop samples (default 250 = 4 time units)"
    )
    rep.add_argument("--scenario", type=Path, help="load the scenario from a TOML file")
    rep.add_argument("--save-scenario", type=Path, help="also write the scenario used as TOML")
    rep.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    group = rep.add_argument_group("scenario fields (override the paper's values)")
    paper = paper_scenario()
    for f in dataclasses.fields(Scenario):
        default = getattr(paper, f.name)
        shown = ",".join(f"{v:g}" for v in default) if isinstance(default, tuple) else default
        group.add_argument(
            f"--{f.name.replace('_', '-')}",
            dest=f"field_{f.name}",
            metavar=type(default).__name__.upper(),
            help=f"{FIELD_HELP[f.name]} (paper: {shown})",
        )
    from . import sweep_cli  # python -m workbench sweep: parameter sweeps on Dask

    sweep_cli.add_parser(sub)
    return parser


def scenario_from_args(args: argparse.Namespace) -> Scenario:
    """The paper scenario, or the TOML file's, with the command-line overrides applied."""
    sc = load_scenario(args.scenario) if args.scenario else paper_scenario()
    overrides = {}
    for f in dataclasses.fields(Scenario):
        text = getattr(args, f"field_{f.name}")
        if text is None:
            continue
        try:
            overrides[f.name] = _parse_value(text, getattr(sc, f.name))
        except ValueError:
            raise ValueError(f"--{f.name.replace('_', '-')}: cannot read {text!r}") from None
    if not overrides:
        return sc
    return scenario_from_dict({**dataclasses.asdict(sc), **overrides})


def reproduce(sc: Scenario, out: Path, steps: int, progress: bool = True) -> list[Path]:
    """Run the study for ``sc`` and write every figure and the summary into ``out``."""
    from . import report
    from .plots import study as plots

    out.mkdir(parents=True, exist_ok=True)
    written = report.write_dmoc_figures(sc, out)
    result = report.run_study(sc, steps=steps, progress=progress)
    summary = report.comparison(result)
    h = result.switching
    figures = {
        "fig3_profile.png": plots.plot_profile(h),
        "fig4_input.png": plots.plot_input(h, sc.u_bounds),
        "fig5_arm.png": plots.plot_arm(h, sc.positions),
        "constraint.png": plots.plot_constraint(h, sc.x_bounds, sc.constraint_point),
        "comparison.png": plots.plot_comparison(summary),
    }
    for name, fig in figures.items():
        fig.savefig(out / name, dpi=120)
        written.append(out / name)
    written.extend(report.write_summary(summary, out))
    return written


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command == "sweep":
        from . import sweep_cli

        return sweep_cli.main(args)
    try:
        sc = scenario_from_args(args)
    except ValueError as err:
        parser.error(str(err))
    if args.steps < 1:
        parser.error("--steps must be >= 1")
    if args.save_scenario:
        sc.save(args.save_scenario)
    written = reproduce(sc, args.out, args.steps, progress=not args.no_progress)
    for path in written:
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
