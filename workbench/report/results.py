r"""The paper's simulation study as a reproducible report (the workbench's main job).

:func:`run_study` runs the switching policy and the actuator fixed at each prespecified
position on the same scenario, and, for the fair comparison, the switching policy from
every other start position too; :func:`summarize` turns a run into the numbers the
summary reports, with what went wrong in it (:mod:`workbench.report.problems`);
:func:`comparison` gathers them, and
:func:`workbench.report.summary_text.explain` writes the summary's text from them, so that no
sentence of ``summary.md`` can go stale; :func:`write_summary` writes the Markdown/JSON
summary. The figures are built and saved by :mod:`workbench.report.figures`.

Does moving pay? A fixed run at :math:`p` starts with the actuator already at
:math:`p`. So the fair question is, for every start position :math:`p`: the switching
policy starting at :math:`p` against the actuator staying at :math:`p`
(``summary["fair"]``). Comparing the switching run from 0.1 with the actuator fixed at
0.5 mixes two start positions.

With sensors (output feedback, :mod:`workbench.loop.output_feedback`) the study also runs
the switching policy with full-state feedback, and, when the scenario backs off the
point bounds, without the back-off, so that the summary's output-feedback section can
compare cost, the worst violation of :math:`x(\zeta_c)` on the true plant and the
estimation error.
"""

from __future__ import annotations

import dataclasses
import json
from concurrent.futures import as_completed
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from workbench.core.errors import SolveError
from workbench.core.outputs import atomic_write_text, file_entries, manifest_markdown
from workbench.core.parallel import WorkerPool, inherited
from workbench.core.threads import blas_threads
from workbench.loop.run import History
from workbench.policy.switching import Study, simulate
from workbench.report.output_feedback import study_with_table, summary_section
from workbench.report.problems import all_problems, run_problems
from workbench.report.summary_text import explain
from workbench.report.summary_text import markdown as _markdown
from workbench.scenario.definition import Scenario, paper_scenario


@dataclass(frozen=True)
class StudyResult:
    """The switching run, one fixed-actuator run per position, and the fair comparison.

    ``from_start[p]`` is the switching policy started at ``p`` (the scenario's own run
    ``switching`` under its ``start_position``); it is empty when the study was run with
    ``fair=False``.
    """

    scenario: Scenario
    steps: int
    switching: History
    fixed: dict[float, History]
    from_start: dict[float, History] = field(default_factory=dict)
    #: Output feedback only: fixed positions whose loop had no feasible MPC plan, with why.
    failed: dict[float, str] = field(default_factory=dict)
    #: Output feedback only: the switching runs it is compared with, by name.
    references: dict[str, History] = field(default_factory=dict)


def _study_at(base: Study, start: float) -> Study:
    """The study of ``base.scenario`` with the arm starting at ``start``.

    The model, the MPC, the plant and the transfer table do not depend on the start
    position, so the new study re-uses the ones ``base`` has built.
    """
    sc = dataclasses.replace(base.scenario, start_position=start)
    study = Study(sc)
    for name in ("model", "mpc", "plant", "table"):
        vars(study)[name] = getattr(base, name)  # fills the cached properties
    return study


def run_study(
    scenario: Scenario,
    steps: int = 250,
    progress: bool = False,
    fair: bool = True,
    jobs: int = 1,
    study: Study | None = None,
) -> StudyResult:
    """Run the switching policy and every fixed position for ``steps`` samples.

    With ``fair`` (the default) the switching policy also runs from every other
    prespecified position, so that each start position has its switching run and its
    fixed run (:attr:`StudyResult.from_start`). The runs are independent: ``jobs`` > 1
    runs them in that many forked workers (:mod:`workbench.core.parallel`). ``study`` is the
    scenario's :class:`~workbench.policy.Study` if one is built already.
    """
    study = Study(scenario) if study is None else study
    with WorkerPool(jobs, study=prepared(study)) as pool:
        futures = {run: pool.submit(study_run, run, steps) for run in study_runs(scenario, fair)}
        runs = collect(futures, progress)
    return assemble(scenario, steps, runs, fair)


def prepared(study: Study) -> Study:
    """``study`` with its model, MPC, plant and transfer table built (before a fork)."""
    with blas_threads():  # small dense work: extra BLAS threads only contend
        for name in ("model", "mpc", "plant", "table"):
            getattr(study, name)
    return study


def study_runs(scenario: Scenario, fair: bool = True) -> list[tuple]:
    """The closed loops of a study: ``("switching",)``, ``("fixed", p)``, ``("from", p)``
    for the fair comparison and, with sensors, ``("reference", name)``."""
    p0 = scenario.start_position
    runs = [("switching",), *(("fixed", p) for p in scenario.positions)]
    if fair:
        runs += [("from", p) for p in scenario.positions if p != p0]
    if scenario.sensors:
        runs += [("reference", name) for name in reference_scenarios(scenario)]
    return runs


def study_run(run: tuple, steps: int) -> History | str:
    """One run of :func:`study_runs` on the :func:`~workbench.core.parallel.inherited` study.

    A fixed run under output feedback that has no feasible MPC plan returns why, as a
    string: from an estimate, a mode the actuator cannot reach is never exactly zero, so
    the terminal equality (29f) may fail at every step (Remark 1 meets noise).
    """
    study = inherited("study")
    sc = study.scenario
    kind = run[0]
    if kind == "switching":
        return simulate(sc, steps, "switching", study=study)
    if kind == "from":
        s = _study_at(study, run[1])
        return simulate(s.scenario, steps, "switching", study=s)
    if kind == "reference":
        ref_sc = reference_scenarios(sc)[run[1]]
        ref = study_with_table(ref_sc, study.table)  # the same DMOC transfers
        return simulate(ref_sc, steps, "switching", study=ref)
    try:
        return simulate(sc, steps, "fixed", position=run[1], study=study)
    except SolveError as err:
        if not sc.sensors:
            raise
        return str(err)


def collect(futures: dict, progress: bool) -> dict:
    """The results of ``futures`` (a dict of futures), with a progress bar."""
    bar = tqdm(total=len(futures), desc="paper study", disable=not progress)
    with bar:
        for future in as_completed(futures.values()):
            future.result()  # a failed run raises here, at once
            bar.update()
    return {key: future.result() for key, future in futures.items()}


def assemble(scenario: Scenario, steps: int, runs: dict, fair: bool = True) -> StudyResult:
    """The :class:`StudyResult` of the runs of :func:`study_runs`, by run."""
    switching = runs[("switching",)]
    fixed, failed, from_start, references = {}, {}, {}, {}
    for run, hist in runs.items():
        if run[0] == "fixed" and isinstance(hist, str):
            failed[run[1]] = hist
        elif run[0] == "fixed":
            fixed[run[1]] = hist
        elif run[0] == "from":
            from_start[run[1]] = hist
        elif run[0] == "reference":
            references[run[1]] = hist
    if fair:
        from_start[scenario.start_position] = switching
        from_start = {p: from_start[p] for p in scenario.positions}
    return StudyResult(scenario, steps, switching, fixed, from_start, failed, references)


def reference_scenarios(scenario: Scenario) -> dict[str, Scenario]:
    """The switching runs an output-feedback study is compared with, by name."""
    refs = {"full state": dataclasses.replace(scenario, sensors=())}
    if scenario.backoff > 0:
        refs["output feedback, no back-off"] = dataclasses.replace(scenario, backoff=0.0)
    return refs


def summarize(hist: History, scenario: Scenario) -> dict:
    """Closed-loop cost, max :math:`|u|`, worst violation, the L2 norms, the moves, the problems.

    ``stabilized`` and ``problems`` are those of :func:`run_problems`.
    """
    moves = [
        {"time": d.time, "from": d.current, "to": d.choice} for d in hist.decisions if d.moves
    ]
    problems = run_problems(hist, scenario)
    return {
        "cost": hist.cost,
        "max_abs_input": hist.max_abs_input,
        "input_bound": max(abs(b) for b in scenario.u_bounds),
        "worst_violation": hist.worst_violation(scenario.x_bounds),
        "max_slack": float(np.max(hist.slack)) if hist.slack.size else 0.0,
        "initial_l2_norm": float(hist.l2_norm[0]),
        "final_l2_norm": float(hist.l2_norm[-1]),
        "decisions": len(hist.decisions),
        "moves": moves,
        "non_optimal_steps": int(sum(s != "optimal" for s in hist.status)),
        "fallbacks": int(hist.fallbacks),
        "stabilized": not any(p["kind"] in ("not_stabilized", "growing") for p in problems),
        "problems": problems,
    }


def first_prediction(hist: History) -> dict | None:
    """The first decision's prediction for its choice, against the closed loop.

    ``predicted`` is :math:`J_{mmpc}` of the chosen candidate (the MPC's optimal value,
    the dual-mode infinite tail included); ``closed_loop`` is the run's cost. They
    compare when the decision is at t = 0 and no later move follows (``later_moves``).
    """
    if not hist.decisions:
        return None
    d = hist.decisions[0]
    chosen = next(c for c in d.candidates if c.position == d.choice)
    later = sum(1 for e in hist.decisions[1:] if e.moves)
    return {
        "time": d.time,
        "from": d.current,
        "to": d.choice,
        "predicted": chosen.mpc_cost,
        "closed_loop": hist.cost,
        # relative to the prediction, uncapped: 90.74 -> 47019 is 517 (a factor of 518)
        "relative_difference": (
            hist.cost / chosen.mpc_cost - 1 if chosen.mpc_cost > 0 else float("inf")
        ),
        "later_moves": later,
        "candidates": {
            c.position: c.mpc_cost if c.feasible else float("inf") for c in d.candidates
        },
        # w J_dmoc of each candidate's transfer, so the text can say what decided
        "transfer_costs": {
            c.position: c.score - c.mpc_cost if c.feasible else float("inf") for c in d.candidates
        },
    }


def unstable_nodes(scenario: Scenario, study: Study | None = None) -> list[dict]:
    """Prespecified positions on a node of an unstable mode (Remark 1 of the paper).

    One row per position :math:`p` and unstable mode :math:`n` with
    :math:`\\phi_n(p) = 0`: the actuator at :math:`p` cannot steer that mode. ``content``
    is the initial profile's coordinate in that mode, relative to its norm.
    """
    study = study if study is not None else Study(scenario)
    model = study.model
    x0 = model.project(scenario.initial_condition)
    scale = float(np.linalg.norm(x0)) or 1.0
    rows = []
    slow = np.arange(model.n_modes)[model.slow]
    for p in scenario.positions:
        b = model.input_vector(p)
        for n in slow:
            if abs(b[n]) < 1e-9:
                rows.append({"position": p, "mode": int(n), "content": float(x0[n] / scale)})
    return rows


def comparison(result: StudyResult) -> dict:
    """Every run's numbers, the fair comparison, the predictions, and the summary text."""
    sc = result.scenario
    runs = {"switching": summarize(result.switching, sc)}
    for p, h in result.fixed.items():
        runs[f"fixed {p:g}"] = summarize(h, sc)
    best_p = min(result.fixed, key=lambda p: result.fixed[p].cost)
    fair = []
    for p, h in result.from_start.items():
        if p not in result.fixed:  # output feedback: the fixed loop had no plan there
            continue
        s = summarize(h, dataclasses.replace(sc, start_position=p))
        fair.append(
            {
                "start": p,
                "switching_cost": h.cost,
                "fixed_cost": result.fixed[p].cost,
                "ratio": result.fixed[p].cost / h.cost,
                "path": [p] + [m["to"] for m in s["moves"]],
                "moves": s["moves"],
                "stabilized": s["stabilized"],
                "problems": s["problems"],
            }
        )
    predictions = []
    runs_by_start = result.from_start or {sc.start_position: result.switching}
    for h in runs_by_start.values():
        pred = first_prediction(h)
        if pred is not None:
            predictions.append(pred)
    summary = {
        "scenario": asdict(sc),
        "differs_from_paper": differs_from_paper(sc),
        "first_decision_by_weight": first_decision_by_weight(result.switching),
        "steps": result.steps,
        "time": result.steps * sc.dt,
        "runs": runs,
        "best_fixed_position": best_p,
        "fair": fair,
        "predictions": predictions,
        "unstable_nodes": unstable_nodes(sc),
    }
    if result.failed:
        summary["failed"] = dict(result.failed)
    summary["problems"] = all_problems(summary)
    summary["verdict"] = explain(summary)
    if sc.sensors:
        summary["output_feedback"] = summary_section(result)
    return summary


def differs_from_paper(scenario: Scenario) -> dict[str, dict]:
    """Every field of ``scenario`` that differs from :func:`paper_scenario`'s, with both."""
    ours, paper = asdict(scenario), asdict(paper_scenario())
    return {
        name: {"value": value, "paper": paper[name]}
        for name, value in ours.items()
        if value != paper[name]
    }


def binding_run(result: StudyResult) -> tuple[str, History] | None:
    """A fixed run in which the point constraint binds (its slack is active).

    The actuator left at the start position if the constraint binds there (in the
    paper's study: fixed at 0.1, whose x(0.41) reaches -1.08), else the fixed run with
    the largest slack; ``None`` if no fixed run needs slack. The constraint figure shows
    it beside the switching run.
    """
    p0 = result.scenario.start_position
    if p0 in result.fixed and np.max(result.fixed[p0].slack) > 0:
        return f"actuator fixed at {p0:g} (never moving)", result.fixed[p0]
    p = max(result.fixed, key=lambda p: float(np.max(result.fixed[p].slack)))
    h = result.fixed[p]
    return (f"actuator fixed at {p:g}", h) if np.max(h.slack) > 0 else None


#: Transfer-cost weights for the "what if" table of the first decision.
WEIGHT_SWEEP = (0.0, 1e-6, 1e-5, 1e-4, 1e-3, 1e-2)


def first_decision_by_weight(hist: History, weights=WEIGHT_SWEEP) -> list[dict]:
    """Where the first decision (30) would send the arm for other transfer weights w.

    Re-scores the recorded candidates, :math:`J_{mmpc}(p_i) + w J_{dmoc}(p_j \\to p_i)`;
    no problem is re-solved. Only the first decision is re-scored, since every later
    one depends on where the earlier ones put the arm.
    """
    if not hist.decisions:
        return []
    d = hist.decisions[0]
    rows = []
    for w in weights:
        scores = [c.mpc_cost + w * c.dmoc_cost if c.feasible else np.inf for c in d.candidates]
        best = int(np.argmin(scores))
        current = [c.position for c in d.candidates].index(d.current)
        if not scores[best] < scores[current]:
            best = current
        rows.append({"weight": w, "choice": d.candidates[best].position})
    return rows


def jsonable(obj):
    """``obj`` with its keys as strings, tuples as lists, NumPy scalars as Python ones and
    non-finite floats as their text ("inf", "nan"), for ``summary.json``."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [jsonable(v) for v in obj]
    if isinstance(obj, float) and not np.isfinite(obj):
        return str(obj)
    if isinstance(obj, np.floating | np.integer | np.bool_):
        return obj.item()
    return obj


def write_summary(summary: dict, out: Path) -> tuple[Path, Path]:
    """Write ``summary.md`` and ``summary.json`` into ``out``, each atomically.

    If ``summary["run"]`` holds the run's manifest (:mod:`workbench.core.outputs`), the
    Markdown lists its files with their SHA-256 and the JSON adds ``summary.md`` to them.
    """
    md, js = out / "summary.md", out / "summary.json"
    atomic_write_text(md, _markdown(summary) + manifest_markdown(summary.get("run")))
    if summary.get("run"):
        run = summary["run"]
        summary = {**summary, "run": {**run, "files": [*run["files"], *file_entries([md])]}}
    atomic_write_text(js, json.dumps(jsonable(summary), indent=2))
    return md, js
