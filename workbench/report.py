r"""The paper's simulation study as a reproducible report (the workbench's main job).

:func:`run_study` runs the switching policy and the actuator fixed at each prespecified
position on the same scenario; :func:`summarize` turns a run into the numbers the
summary reports; :func:`write_report` writes the figures and the Markdown/JSON summary.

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

#: Fig. 2's transfer: the first two prespecified positions, at rest at both ends.
FIG2_TRANSFER = (0.1, 0.3)


@dataclass(frozen=True)
class StudyResult:
    """The switching run and one fixed-actuator run per prespecified position."""

    scenario: Scenario
    steps: int
    switching: History
    fixed: dict[float, History]
    #: Output feedback only: fixed positions whose loop had no feasible MPC plan, with why.
    failed: dict[float, str] = field(default_factory=dict)
    #: Output feedback only: the switching runs it is compared with, by name.
    references: dict[str, History] = field(default_factory=dict)


def run_study(scenario: Scenario, steps: int = 250, progress: bool = False) -> StudyResult:
    """Run the switching policy and every fixed position for ``steps`` samples."""
    study = Study(scenario)
    runs = ["switching", *scenario.positions]
    bar = tqdm(runs, desc="paper study", disable=not progress)
    switching, fixed, failed = None, {}, {}
    for run in bar:
        bar.set_postfix_str("switching" if run == "switching" else f"fixed at {run:g}")
        if run == "switching":
            switching = simulate(scenario, steps, "switching", study=study)
        elif not scenario.sensors:
            fixed[run] = simulate(scenario, steps, "fixed", position=run, study=study)
        else:
            # From an estimate, a mode the actuator cannot reach is never exactly zero, so
            # the terminal equality (29f) may fail at every step (Remark 1 meets noise).
            try:
                fixed[run] = simulate(scenario, steps, "fixed", position=run, study=study)
            except SolveError as err:
                failed[run] = str(err)
    references = {}
    if scenario.sensors:
        from .output_feedback import study_with_table

        for name, sc in reference_scenarios(scenario).items():
            ref = study_with_table(sc, study.table)  # the same DMOC transfers
            references[name] = simulate(sc, steps, "switching", study=ref)
    return StudyResult(scenario, steps, switching, fixed, failed, references)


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
        "final_l2_norm": float(hist.l2_norm[-1]),
        "decisions": len(hist.decisions),
        "moves": moves,
        "non_optimal_steps": int(sum(s != "optimal" for s in hist.status)),
    }


def comparison(result: StudyResult) -> dict:
    """Summaries of every run, the best fixed position, and why switching wins or not."""
    sc = result.scenario
    runs = {"switching": summarize(result.switching, sc)}
    for p, h in result.fixed.items():
        runs[f"fixed {p:g}"] = summarize(h, sc)
    best_p = min(result.fixed, key=lambda p: result.fixed[p].cost)
    best, sw = result.fixed[best_p].cost, result.switching.cost
    p0 = sc.start_position
    stay = result.fixed[p0].cost
    lines = [
        f"Against never moving from the start position {p0:g} (cost {stay:.4g}), the "
        f"switching policy's closed-loop cost {sw:.4g} is "
        + (f"{stay / sw:.3g} times lower." if sw < stay else "not lower.")
    ]
    if sw < best:
        lines.append(
            f"It is also below the best fixed position ({best_p:g}: {best:.4g}), by "
            f"{100 * (best - sw) / best:.2g} %."
        )
    else:
        lines.append(
            f"It is not below the best fixed position ({best_p:g}: {best:.4g}). A fixed "
            f"run starts with the actuator already at its position, while the switching "
            f"run starts at {p0:g} and must get there: its cost counts the samples in "
            "transit, and the policy (30) is greedy, scoring each candidate by the MPC cost "
            "the 15-mode model predicts over one horizon from where the arm is, plus the "
            "transfer cost. "
            + (
                f"At {best_p:g} the actuator sits on a node of an unstable mode "
                "(Remark 1); the symmetric initial profile has no content in that mode, so "
                "a run that starts there never needs to reach it, but an arm that travels "
                "there excites it on the way and must cancel it before it arrives."
                if _on_unstable_node(sc, best_p)
                else ""
            )
        )
    if result.failed:
        lines.append(
            "Under output feedback the actuator fixed at "
            + ", ".join(f"{p:g}" for p in result.failed)
            + " found no feasible MPC plan: it sits on a node of an unstable mode, which the "
            "estimate never puts at exactly zero, so (29f) cannot hold (Remark 1)."
        )
    verdict = " ".join(lines)
    out = {
        "scenario": asdict(sc),
        "first_decision_by_weight": first_decision_by_weight(result.switching),
        "steps": result.steps,
        "time": result.steps * sc.dt,
        "runs": runs,
        "best_fixed_position": best_p,
        "verdict": verdict,
    }
    if sc.sensors:
        from .output_feedback import summary_section

        out["output_feedback"] = summary_section(result)
    return out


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


def _on_unstable_node(sc: Scenario, p: float) -> bool:
    """Whether some unstable mode's eigenfunction vanishes at ``p`` (Remark 1)."""
    model = Study(sc).model
    return bool(np.any(np.abs(model.input_vector(p)[model.slow]) < 1e-9))


def _markdown(summary: dict) -> str:
    lines = [
        "# Paper study: switching policy versus a fixed actuator",
        "",
        f"{summary['steps']} samples ({summary['time']:g} time units). Cost is "
        "Σ Q‖x‖²_L2 + R u² on the high-fidelity plant's state.",
        "",
        "| run | cost | max abs u | worst violation | final L2 norm | non-optimal MPC | moves |",
        "|---|---:|---:|---:|---:|---:|---|",
    ]
    for name, r in summary["runs"].items():
        moves = ", ".join(f"{m['from']:g}→{m['to']:g} at t={m['time']:.3g}" for m in r["moves"])
        lines.append(
            f"| {name} | {r['cost']:.6g} | {r['max_abs_input']:.4g} | "
            f"{r['worst_violation']:.3g} | {r['final_l2_norm']:.3g} | "
            f"{r['non_optimal_steps']} | {moves or '—'} |"
        )
    lines += ["", summary["verdict"], ""]
    if "output_feedback" in summary:
        from .output_feedback import markdown_section

        lines += markdown_section(summary["output_feedback"])
    sweep = summary.get("first_decision_by_weight") or []
    if sweep:
        w0 = summary["scenario"]["transfer_weight"]
        lines += [
            f"First decision for other transfer weights w (the run used w = {w0:g}):",
            "",
            "| w | " + " | ".join(f"{r['weight']:g}" for r in sweep) + " |",
            "|---|" + "---:|" * len(sweep),
            "| arm goes to | " + " | ".join(f"{r['choice']:g}" for r in sweep) + " |",
            "",
        ]
    return "\n".join(lines)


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
    """Write ``summary.md`` and ``summary.json`` into ``out``."""
    md, js = out / "summary.md", out / "summary.json"
    md.write_text(_markdown(summary), encoding="utf-8")
    js.write_text(json.dumps(_jsonable(summary), indent=2), encoding="utf-8")
    return md, js


def fig2_transfer(scenario: Scenario):
    """Fig. 2: the DMOC transfer 0.1 → 0.3 of the scenario's arm, with the continuous
    minimum-energy optimum (:mod:`workbench.reference.arm`) overlaid."""
    from .plots import dmoc as plots

    sc = scenario
    arm = Arm(mass=sc.arm_mass, damping=sc.arm_damping, stiffness=sc.arm_stiffness)
    start, end = FIG2_TRANSFER
    sol = build_dmoc(arm, start, end, steps=sc.dmoc_steps, dt=sc.dt, alpha=sc.alpha).solve()
    exact = min_energy_transfer(arm, start, 0.0, end, 0.0, sc.transfer_time)
    t = np.linspace(0.0, sc.transfer_time, 201)
    x = exact.state(t)
    reference = {"t": t, "q": x[:, 0], "v": x[:, 1], "u": exact.control(t)}
    title = (
        f"Fig. 2: DMOC transfer {start:g} → {end:g}, N_d = {sc.dmoc_steps}, h = {sc.dt:g}, "
        f"α = {sc.alpha:g}\narm M = {arm.mass:g}, C = {arm.damping:g}, K = {arm.stiffness:g}"
    )
    return plots.plot_transfer(sol, reference=reference, title=title)


def energy_figure():
    """Why DMOC: the energy of the free flow of a unit oscillator (ω = 2π, ωh = 0.0314)
    over 10⁴ steps (50 periods), variational integrators against explicit Euler."""
    from .plots import dmoc as plots

    osc, h, n = Arm(mass=1.0, stiffness=(2 * np.pi) ** 2), 0.005, 10_000
    t_free, q_vi, v_vi = integrate(osc, 1.0, 0.0, h, n, alpha=0.5)
    _, q_se, v_se = integrate(osc, 1.0, 0.0, h, n, alpha=0.0)
    _, q_eu, v_eu = euler(osc, 1.0, 0.0, h, n)
    energies = {
        "variational, α = ½": energy(osc, q_vi, v_vi),
        "variational, α = 0": energy(osc, q_se, v_se),
        "explicit Euler": energy(osc, q_eu, v_eu),
    }
    return plots.plot_energy(t_free, energies, title="Why DMOC: energy of the free flow")


def write_dmoc_figures(scenario: Scenario, out: Path) -> list[Path]:
    """Write :func:`fig2_transfer` and :func:`energy_figure` as PNGs into ``out``."""
    paths = [out / "fig2_dmoc_transfer.png", out / "dmoc_energy.png"]
    for fig, path in zip((fig2_transfer(scenario), energy_figure()), paths, strict=True):
        fig.savefig(path, dpi=120)
    return paths
