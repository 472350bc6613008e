r"""The paper's simulation study as a reproducible report (the workbench's main job).

:func:`run_study` runs the switching policy and the actuator fixed at each prespecified
position on the same scenario, and, for the fair comparison, the switching policy from
every other start position too; :func:`summarize` turns a run into the numbers the
summary reports; :func:`comparison` gathers them, and
:func:`workbench.summary_text.explain` writes the summary's text from them, so that no
sentence of ``summary.md`` can go stale; :func:`write_summary` writes the Markdown/JSON
summary.

Does moving pay? A fixed run at :math:`p` starts with the actuator already at
:math:`p`. So the fair question is, for every start position :math:`p`: the switching
policy starting at :math:`p` against the actuator staying at :math:`p`
(``summary["fair"]``). Comparing the switching run from 0.1 with the actuator fixed at
0.5 mixes two start positions.

With sensors (output feedback, :mod:`workbench.output_feedback`) the study also runs
the switching policy with full-state feedback, and, when the scenario backs off the
point bounds, without the back-off, so that the summary's output-feedback section can
compare cost, the worst violation of :math:`x(\zeta_c)` on the true plant and the
estimation error.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from .closed_loop import History
from .dmoc import Arm, build_dmoc, energy, integrate
from .errors import SolveError
from .policy import Study, simulate
from .reference.arm import euler, min_energy_transfer
from .scenario import Scenario
from .summary_text import explain
from .summary_text import markdown as _markdown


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
    scenario: Scenario, steps: int = 250, progress: bool = False, fair: bool = True
) -> StudyResult:
    """Run the switching policy and every fixed position for ``steps`` samples.

    With ``fair`` (the default) the switching policy also runs from every other
    prespecified position, so that each start position has its switching run and its
    fixed run (:attr:`StudyResult.from_start`).
    """
    study = Study(scenario)
    p0 = scenario.start_position
    others = [p for p in scenario.positions if p != p0] if fair else []
    runs = ["switching", *scenario.positions, *(("from", p) for p in others)]
    bar = tqdm(runs, desc="paper study", disable=not progress)
    switching, fixed, from_start, failed = None, {}, {}, {}
    for run in bar:
        if run == "switching":
            bar.set_postfix_str(f"switching from {p0:g}")
            switching = simulate(scenario, steps, "switching", study=study)
        elif isinstance(run, tuple):
            bar.set_postfix_str(f"switching from {run[1]:g}")
            s = _study_at(study, run[1])
            from_start[run[1]] = simulate(s.scenario, steps, "switching", study=s)
        elif not scenario.sensors:
            bar.set_postfix_str(f"fixed at {run:g}")
            fixed[run] = simulate(scenario, steps, "fixed", position=run, study=study)
        else:
            bar.set_postfix_str(f"fixed at {run:g}")
            # From an estimate, a mode the actuator cannot reach is never exactly zero, so
            # the terminal equality (29f) may fail at every step (Remark 1 meets noise).
            try:
                fixed[run] = simulate(scenario, steps, "fixed", position=run, study=study)
            except SolveError as err:
                failed[run] = str(err)
    if fair:
        from_start[p0] = switching
        from_start = {p: from_start[p] for p in scenario.positions}
    references = {}
    if scenario.sensors:
        from .output_feedback import study_with_table

        for name, sc in reference_scenarios(scenario).items():
            ref = study_with_table(sc, study.table)  # the same DMOC transfers
            references[name] = simulate(sc, steps, "switching", study=ref)
    return StudyResult(scenario, steps, switching, fixed, from_start, failed, references)


def reference_scenarios(scenario: Scenario) -> dict[str, Scenario]:
    """The switching runs an output-feedback study is compared with, by name."""
    refs = {"full state": dataclasses.replace(scenario, sensors=())}
    if scenario.backoff > 0:
        refs["output feedback, no back-off"] = dataclasses.replace(scenario, backoff=0.0)
    return refs


def summarize(hist: History, scenario: Scenario) -> dict:
    """Closed-loop cost, max |u|, worst constraint violation, final ‖x‖ and the moves."""
    moves = [
        {"time": d.time, "from": d.current, "to": d.choice} for d in hist.decisions if d.moves
    ]
    return {
        "cost": hist.cost,
        "max_abs_input": hist.max_abs_input,
        "input_bound": max(abs(b) for b in scenario.u_bounds),
        "worst_violation": hist.worst_violation(scenario.x_bounds),
        "max_slack": float(np.max(hist.slack)) if hist.slack.size else 0.0,
        "final_l2_norm": float(hist.l2_norm[-1]),
        "decisions": len(hist.decisions),
        "moves": moves,
        "non_optimal_steps": int(sum(s != "optimal" for s in hist.status)),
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
        "relative_difference": (hist.cost - chosen.mpc_cost) / hist.cost,
        "later_moves": later,
        "candidates": {
            c.position: c.mpc_cost if c.feasible else float("inf") for c in d.candidates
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
    summary["verdict"] = explain(summary)
    if sc.sensors:
        from .output_feedback import summary_section

        summary["output_feedback"] = summary_section(result)
    return summary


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


def study_figures(result: StudyResult, summary: dict, log: bool = True) -> dict:
    """Figs. 3–5, the constraint and the comparison of a study, by their file names."""
    from .plots import study as plots

    sc, h = result.scenario, result.switching
    binding = binding_run(result)
    return {
        "fig3_profile.png": plots.plot_profile(h),
        "fig4_input.png": plots.plot_input(h, sc.u_bounds),
        "fig5_arm.png": plots.plot_arm(h, sc.positions),
        "constraint.png": plots.plot_constraint(
            h,
            sc.x_bounds,
            sc.constraint_point,
            label=f"switching policy from {sc.start_position:g}",
            binding=binding[1] if binding else None,
            binding_label=binding[0] if binding else "",
        ),
        "comparison.png": plots.plot_comparison(summary, log=log),
    }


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


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, float) and not np.isfinite(obj):
        return str(obj)
    if isinstance(obj, np.floating | np.integer):
        return obj.item()
    return obj


def write_summary(summary: dict, out: Path) -> tuple[Path, Path]:
    """Write ``summary.md`` and ``summary.json`` into ``out``, each atomically.

    If ``summary["run"]`` holds the run's manifest (:mod:`workbench.outputs`), the
    Markdown lists its files with their SHA-256 and the JSON adds ``summary.md`` to them.
    """
    from .outputs import atomic_write_text, file_entries, manifest_markdown

    md, js = out / "summary.md", out / "summary.json"
    atomic_write_text(md, _markdown(summary) + manifest_markdown(summary.get("run")))
    if summary.get("run"):
        run = summary["run"]
        summary = {**summary, "run": {**run, "files": [*run["files"], *file_entries([md])]}}
    atomic_write_text(js, json.dumps(_jsonable(summary), indent=2))
    return md, js


def fig2_transfer(scenario: Scenario):
    """Fig. 2: a DMOC transfer of the scenario's arm between its first two positions.

    From ``positions[0]`` to ``positions[1]`` (0.1 → 0.3 in the paper's study; a single
    position is held), rest to rest in :math:`N_d h`, with the continuous minimum-energy
    optimum (:mod:`workbench.reference.arm`) overlaid.
    """
    from .plots import dmoc as plots

    sc = scenario
    arm = Arm(mass=sc.arm_mass, damping=sc.arm_damping, stiffness=sc.arm_stiffness)
    start, end = transfer_positions(sc)
    sol = build_dmoc(arm, start, end, steps=sc.dmoc_steps, dt=sc.dt, alpha=sc.alpha).solve()
    exact = min_energy_transfer(arm, start, 0.0, end, 0.0, sc.transfer_time)
    t = np.linspace(0.0, sc.transfer_time, 101)
    x = exact.state(t)
    reference = {"t": t, "q": x[:, 0], "v": x[:, 1], "u": exact.control(t)}
    title = (
        f"Fig. 2: DMOC transfer {start:g} → {end:g}, $N_d$ = {sc.dmoc_steps}, "
        f"h = {sc.dt:g}, α = {sc.alpha:g}\narm M = {arm.mass:g}, C = {arm.damping:g}, "
        f"K = {arm.stiffness:g}"
    )
    return plots.plot_transfer(sol, reference=reference, title=title)


def transfer_positions(scenario: Scenario) -> tuple[float, float]:
    """The transfer Fig. 2 shows: the scenario's first position to its second."""
    p = scenario.positions
    return (p[0], p[1]) if len(p) > 1 else (p[0], p[0])


#: The oscillator of :func:`energy_figure`: unit mass, ω = 2π, undamped; step and steps.
ENERGY_OSCILLATOR = {"mass": 1.0, "stiffness": (2 * np.pi) ** 2, "dt": 0.005, "steps": 10_000}


def energy_figure():
    """Why DMOC: the energy error of the free flow of a unit oscillator.

    Not the actuator arm (whose ωT ≈ 0.06 shows nothing in a transfer): a unit mass with
    K = (2π)², so ω = 2π, undamped, h = 0.005 (ωh = 0.031), 10⁴ steps (50 periods);
    variational integrators against explicit Euler.
    """
    from .plots import dmoc as plots

    o = ENERGY_OSCILLATOR
    osc, h, n = Arm(mass=o["mass"], stiffness=o["stiffness"]), o["dt"], o["steps"]
    t_free, q_vi, v_vi = integrate(osc, 1.0, 0.0, h, n, alpha=0.5)
    _, q_se, v_se = integrate(osc, 1.0, 0.0, h, n, alpha=0.0)
    _, q_eu, v_eu = euler(osc, 1.0, 0.0, h, n)
    energies = {
        "variational, α = ½": energy(osc, q_vi, v_vi),
        "variational, α = 0": energy(osc, q_se, v_se),
        "explicit Euler": energy(osc, q_eu, v_eu),
    }
    omega = np.sqrt(osc.stiffness / osc.mass)
    title = (
        "Why DMOC: energy error of the free flow of a unit oscillator, not the arm\n"
        f"M = 1, K = (2π)², ω = 2π, undamped; h = {h:g}, ωh = {omega * h:.3f}, {n:,} steps"
    )
    return plots.plot_energy(t_free, energies, title=title)


def write_dmoc_figures(scenario: Scenario, out: Path) -> list[Path]:
    """Write :func:`fig2_transfer` and :func:`energy_figure` as PNGs into ``out``, atomically."""
    from .outputs import save_figure

    paths = [out / "fig2_dmoc_transfer.png", out / "dmoc_energy.png"]
    for fig, path in zip((fig2_transfer(scenario), energy_figure()), paths, strict=True):
        save_figure(fig, path, dpi=120)
    return paths
