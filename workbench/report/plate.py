r"""What ``reproduce --scenario`` writes for a plate scenario (issue 25).

From a :class:`~workbench.scenario.plate.PlateScenario`:

* :func:`~workbench.sweeps.plate.plate_mpc`, :func:`~workbench.sweeps.plate.plate_study`,
  :func:`~workbench.sweeps.plate.plate_plant` (re-exported here) build the MPC on the
  plate, the :class:`~workbench.policy.plate.PlateStudy` (it warns for every candidate
  on a nodal line of an unstable mode, Remark 1) and the Q1 finite-element plant;
* :func:`run_plate` runs, from every candidate as the start, the policy (30) and the
  actuator held at that start, on the Q1 plant: a :class:`PlateResult`. A fixed actuator
  whose MPC is infeasible (on a nodal line, Remark 1) is recorded with the reason, never
  with a cost;
* :func:`plate_comparison` recomputes the summary's numbers from those histories ("does
  moving pay?" per start, the infeasible candidates and their reasons, the
  controllability per candidate), :func:`plate_markdown` writes it as Markdown,
  :func:`write_plate_summary` writes ``summary.md`` and ``summary.json``;
* :func:`render_plate_figure` draws each of :data:`PLATE_FIGURES`
  (:mod:`workbench.plots.plate`).
"""

from __future__ import annotations

import json
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from workbench.core.errors import InfeasibleError
from workbench.core.outputs import atomic_write_text, file_entries, manifest_markdown
from workbench.policy.nodes import NodalLineWarning, describe_blind
from workbench.policy.plate import simulate_plate
from workbench.report.figures import save_png
from workbench.report.problems import STABILIZED_FRACTION
from workbench.report.results import jsonable
from workbench.scenario.plate import PlateScenario
from workbench.sweeps.plate import plate_mpc, plate_plant, plate_study

#: The figures of a plate run, in the order they are written.
PLATE_FIGURES = (
    "plate_snapshots.png",
    "plate_input.png",
    "plate_arm.png",
    "plate_constraint.png",
    "plate_moving_pays.png",
)


@dataclass
class StartRuns:
    """The runs from one start position: the policy (30), and the actuator held there."""

    start: tuple[float, float]
    switching: object
    fixed: object | None
    fixed_reason: str = ""


@dataclass
class PlateResult:
    """Every run of a plate study, and what the study says of its candidates."""

    scenario: PlateScenario
    steps: int
    runs: dict = field(default_factory=dict)  # start -> StartRuns
    warnings: tuple[str, ...] = ()
    controllability: np.ndarray | None = None
    blind: dict = field(default_factory=dict)  # candidate -> Remark 1 reason

    @property
    def main(self) -> StartRuns:
        """The runs from the scenario's start position."""
        return self.runs[self.scenario.start_position]


def run_plate(psc: PlateScenario, steps: int | None = None, study=None) -> PlateResult:
    """From every candidate as the start: the policy (30) and a fixed actuator, Q1 plant."""
    steps = psc.steps if steps is None else steps
    if study is None:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", NodalLineWarning)
            study = plate_study(psc)
        for w in caught:  # shown once, as they were raised
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    plant = plate_plant(psc)
    table = study.table
    result = PlateResult(psc, steps, warnings=study.warnings)
    result.controllability = study.controllability()
    result.blind = {p: describe_blind(study.model, p) for p in psc.positions}
    for p in psc.positions:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", NodalLineWarning)
            st = plate_study(psc, study.mpc, p, table)
        sw = simulate_plate(st, plant, psc.initial_condition, steps)
        try:
            fixed, reason = simulate_plate(st, plant, psc.initial_condition, steps, "fixed"), ""
        except InfeasibleError as err:
            fixed = None
            blind = result.blind[p]
            reason = f"Remark 1: {blind}" if blind else " ".join(str(err).split())
        result.runs[p] = StartRuns(p, sw, fixed, reason)
    return result


def _point(p) -> str:
    return "(" + ", ".join(f"{float(c):g}" for c in p) + ")"


def _run_numbers(h, x_bounds) -> dict:
    bad = sum(1 for s in h.status if s != "optimal")
    return {
        "cost": float(h.cost),
        "final_l2": float(h.l2_norm[-1]),
        "initial_l2": float(h.l2_norm[0]),
        "max_abs_input": h.max_abs_input,
        "worst_violation": h.worst_violation(x_bounds),
        "not_optimal_solves": bad,
        "stabilized": bool(h.l2_norm[-1] < STABILIZED_FRACTION * h.l2_norm[0]),
    }


def plate_comparison(result: PlateResult) -> dict:
    """The summary's numbers, each recomputed from the histories of ``result``."""
    psc = result.scenario
    starts = []
    for p, runs in result.runs.items():
        sw = runs.switching
        row = {
            "start": list(p),
            "switching": _run_numbers(sw, psc.x_bounds),
            "moves": bool(np.any(np.any(sw.position != np.asarray(p), axis=1))),
            "end_position": [float(v) for v in sw.position[-1]],
            "fixed": None if runs.fixed is None else _run_numbers(runs.fixed, psc.x_bounds),
            "fixed_reason": runs.fixed_reason,
        }
        if runs.fixed is not None:
            row["ratio"] = float(sw.cost / runs.fixed.cost)
            row["moving_pays"] = bool(sw.cost < runs.fixed.cost)
        else:
            row["ratio"] = None
            row["moving_pays"] = True  # staying is infeasible
        starts.append(row)
    main = result.main.switching
    first = main.decisions[0] if main.decisions else None
    first_candidates = []
    if first is not None:
        for c in first.candidates:
            first_candidates.append(
                {
                    "position": list(c.position),
                    "feasible": bool(c.feasible),
                    "score": float(c.score) if c.feasible else None,
                    "reason": getattr(c, "reason", "") or "",
                }
            )
    candidates = [
        {
            "position": list(p),
            "controllability": float(g),
            "blind": result.blind[p],
        }
        for p, g in zip(psc.positions, result.controllability, strict=True)
    ]
    problems = []
    for row in starts:
        for kind in ("switching", "fixed"):
            nums = row[kind]
            if nums is None:
                continue
            if not nums["stabilized"]:
                problems.append(f"{kind} from {_point(row['start'])} did not stabilize")
            if nums["not_optimal_solves"]:
                problems.append(
                    f"{kind} from {_point(row['start'])}: {nums['not_optimal_solves']} "
                    "sample(s) whose MPC solve was not optimal (the loop applied the rest "
                    "of its last plan there)"
                )
    return {
        "domain": "rectangle",
        "scenario": psc.to_dict(),
        "steps": result.steps,
        "start_position": list(psc.start_position),
        "starts": starts,
        "candidates": candidates,
        "first_decision": first_candidates,
        "decisions": len(main.decisions),
        "warnings": list(result.warnings),
        "problems": problems,
    }


def _cost(v) -> str:
    return f"{v:,.1f}"


def plate_markdown(summary: dict) -> str:
    """The plate's ``summary.md`` (without the manifest), from :func:`plate_comparison`."""
    sc = summary["scenario"]
    plate, model, mpc = sc["plate"], sc["model"], sc["mpc"]
    lines = [
        "# A plate study: the policy (30) on a rectangle, with a gantry",
        "",
        f"The plate [0, {plate['length_1']:g}] x [0, {plate['length_2']:g}] "
        f"({plate['boundary_1']}, {plate['boundary_2']}), kappa = {plate['kappa']:g}, "
        f"eta = {plate['eta']:g}; {model['n_modes']} modes, h = {model['dt']:g}, "
        f"horizon N = {mpc['horizon']}; a {model['actuator']} actuator; the Q1 plant on "
        f"{sc['plant']['plant_nodes'][0]} x {sc['plant']['plant_nodes'][1]} nodes; "
        f"{summary['steps']} samples per run. Start of the main run: "
        f"{_point(summary['start_position'])}.",
        "",
    ]
    if summary["problems"]:
        lines += ["## Problems", ""] + [f"- {p}" for p in summary["problems"]] + [""]
    lines += [
        "## Does moving pay?",
        "",
        "From each candidate as the start: the closed-loop cost J_cl of the policy (30) "
        "(moving) and of the actuator held at the start (fixed). Ratio = moving / fixed.",
        "",
        "| start | moving J_cl | fixed J_cl | ratio | moving pays? | arm ends at |",
        "|---|---:|---:|---:|---|---|",
    ]
    for row in summary["starts"]:
        fixed = "infeasible" if row["fixed"] is None else _cost(row["fixed"]["cost"])
        ratio = "-" if row["ratio"] is None else f"{row['ratio']:.3f}"
        pays = "yes" if row["moving_pays"] else "no"
        if row["fixed"] is None:
            pays += " (staying is infeasible)"
        lines.append(
            f"| {_point(row['start'])} | {_cost(row['switching']['cost'])} | {fixed} | "
            f"{ratio} | {pays} | {_point(row['end_position'])} |"
        )
    infeasible = [r for r in summary["starts"] if r["fixed"] is None]
    lines += ["", "## Infeasible candidates", ""]
    if infeasible:
        lines += [
            "A fixed actuator at these candidates cannot meet the MPC's terminal equality "
            "(29f); the policy records them as infeasible, never as a cost:",
            "",
        ]
        lines += [f"- {_point(r['start'])}: {r['fixed_reason']}" for r in infeasible]
    else:
        lines.append("None: a fixed actuator is feasible at every candidate.")
    lines += [
        "",
        "## Controllability per candidate",
        "",
        "The smallest eigenvalue of the unstable modes' controllability Gramian over the "
        "horizon (0 on a nodal line of an unstable mode, Remark 1).",
        "",
        "| candidate | lambda_min(W_c) | Remark 1 |",
        "|---|---:|---|",
    ]
    for c in summary["candidates"]:
        lines.append(
            f"| {_point(c['position'])} | {c['controllability']:.4g} | {c['blind'] or '-'} |"
        )
    if summary["first_decision"]:
        lines += [
            "",
            f"## The first decision of the main run ({summary['decisions']} decisions in all)",
            "",
            "| candidate | score J_mmpc + w J_dmoc | reason if infeasible |",
            "|---|---:|---|",
        ]
        for c in summary["first_decision"]:
            score = _cost(c["score"]) if c["feasible"] else "infeasible"
            lines.append(f"| {_point(c['position'])} | {score} | {c['reason'] or '-'} |")
    return "\n".join(lines) + "\n"


def write_plate_summary(summary: dict, out: Path) -> tuple[Path, Path]:
    """Write ``summary.md`` and ``summary.json`` into ``out``, each atomically."""
    md, js = out / "summary.md", out / "summary.json"
    atomic_write_text(md, plate_markdown(summary) + manifest_markdown(summary.get("run")))
    if summary.get("run"):
        run = summary["run"]
        summary = {**summary, "run": {**run, "files": [*run["files"], *file_entries([md])]}}
    atomic_write_text(js, json.dumps(jsonable(summary), indent=2))
    return md, js


def plate_figure(name: str, result: PlateResult, summary: dict):
    """The figure ``name`` of :data:`PLATE_FIGURES`."""
    from workbench.plots import plate as plots

    psc, main = result.scenario, result.main
    runs = {"policy (30), moving": main.switching}
    if main.fixed is not None:
        runs["fixed at the start"] = main.fixed
    if name == "plate_snapshots.png":
        return plots.plot_plate_snapshots(
            main.switching,
            psc.positions,
            psc.constraint_point,
            title=f"State over the plate from {_point(psc.start_position)}, with the arm's path",
        )
    if name == "plate_input.png":
        return plots.plot_plate_input(runs)
    if name == "plate_arm.png":
        return plots.plot_plate_arm(main.switching, psc.positions)
    if name == "plate_constraint.png":
        return plots.plot_plate_constraint(runs, psc.x_bounds)
    if name == "plate_moving_pays.png":
        rows = summary["starts"]
        return plots.plot_moving_pays(
            [_point(r["start"]) for r in rows],
            [r["switching"]["cost"] for r in rows],
            [None if r["fixed"] is None else r["fixed"]["cost"] for r in rows],
        )
    raise ValueError(f"name must be one of {PLATE_FIGURES}, got {name!r}")


def render_plate_figure(name: str, path: Path, result: PlateResult, summary: dict) -> Path:
    """Draw the figure ``name`` and write it to ``path`` atomically."""
    return save_png(plate_figure(name, result, summary), path)


__all__ = [
    "PLATE_FIGURES",
    "PlateResult",
    "StartRuns",
    "plate_comparison",
    "plate_figure",
    "plate_markdown",
    "plate_mpc",
    "plate_plant",
    "plate_study",
    "render_plate_figure",
    "run_plate",
    "write_plate_summary",
]
