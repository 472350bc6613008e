r"""The notebooks' panels of the policy (30): one decision, the closed loop, the study.

Notebooks 04 and 05 use them.

Built on :class:`workbench.panels.Panel`; see :mod:`workbench.panels`.
"""

from __future__ import annotations

import dataclasses
import math

import ipywidgets as W
import numpy as np
from matplotlib.figure import Figure

from workbench.panels.panel import Panel, float_slider, int_slider, log_slider
from workbench.plots import study as study_plots
from workbench.policy.switching import Study, SwitchingPolicy, simulate
from workbench.report.figures import study_figures
from workbench.report.results import comparison, run_study, summarize
from workbench.scenario.definition import SCORE_FIELDS, Scenario, paper_scenario


# -- 04: the activation policy -------------------------------------------------------------
def plot_decision(decision, transfer_weight: float, title: str | None = None) -> Figure:
    r"""The terms of (30) for every candidate of one decision, on a logarithmic axis.

    Per candidate :math:`p_i`: :math:`J_{mmpc}(p_i)` (blue), :math:`w\,J_{dmoc}(p_j \to
    p_i)` (orange) and their sum, the score (black diamond); the choice :math:`p^*` is
    marked, an infeasible candidate labelled. Staying (:math:`p_i = p_j`) has no transfer
    cost, and no orange bar: a logarithmic axis has no zero.
    """
    fig = Figure(figsize=(8.5, 3.4), layout="constrained")
    ax = fig.add_subplot()
    k = np.arange(len(decision.candidates))
    mpc = np.array([c.mpc_cost for c in decision.candidates])
    dmoc = np.array([transfer_weight * c.dmoc_cost for c in decision.candidates])
    score = np.array([c.score for c in decision.candidates])
    ok = np.isfinite(score)
    ax.bar(k[ok] - 0.2, mpc[ok], width=0.4, color="C0", label=r"$J_{mmpc}(p_i)$")
    moving = dmoc > 0  # staying costs no transfer: no bar (a log axis has no 0)
    ax.bar(
        k[moving] + 0.2,
        dmoc[moving],
        width=0.4,
        color="C1",
        label=r"$w\,J_{dmoc}(p_j \to p_i)$",
    )
    ax.plot(k[ok], score[ok], "kD", label="score (30)")
    ax.set_yscale("log")
    for i, c in enumerate(decision.candidates):
        if not c.feasible:
            ax.annotate(
                "infeasible", (i, 0.5), xycoords=("data", "axes fraction"), ha="center", color="r"
            )
        if c.position == decision.choice:
            ax.annotate(
                "p*",
                (i, c.score),
                textcoords="offset points",
                xytext=(0, 8),
                ha="center",
                weight="bold",
            )
    ax.set_xticks(k, [f"{c.position:g}" for c in decision.candidates])
    ax.set(
        xlabel=f"candidate position $p_i$ (arm at $p_j$ = {decision.current:g})",
        ylabel="cost (dimensionless)",
        title=title or f"Decision (30) at t = {decision.time:g}",
    )
    # beside the axes: inside, it would cover the bars and the p* label
    ax.legend(fontsize="small", loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return fig


def _scenario_from(sc: Scenario, **values) -> Scenario:
    return dataclasses.replace(sc, **values)


def decision_panel(scenario: Scenario | None = None) -> Panel:
    r"""The first decision (30) of the activation policy, from the initial profile.

    Controls: the transfer-cost weight w, the arm mass, α, the start position p_j and Q.
    The decision is the one :class:`~workbench.policy.SwitchingPolicy` takes at t = 0
    from the plant's initial state.

    Readout: the chosen p*, each candidate's MPC cost and DMOC cost, and the margin
    between the best and the second-best score.
    """
    sc0 = scenario if scenario is not None else paper_scenario()
    controls = {
        "transfer_weight": log_slider("transfer weight w", sc0.transfer_weight, -9, 0, 0.25),
        "arm_mass": log_slider("arm mass M", sc0.arm_mass, 0, 5),
        "alpha": float_slider("α", sc0.alpha, 0.0, 1.0, 0.05),
        "start_position": W.Dropdown(
            options=list(sc0.positions), value=sc0.start_position, description="start p_j"
        ),
        "Q": log_slider("Q", sc0.Q, -1, 4),
    }
    studies: dict[Scenario, Study] = {}

    def compute(**values):
        sc = _scenario_from(sc0, **values)
        # the transfer weight enters only the scores: share the built objects across it
        key = dataclasses.replace(sc, **{f: getattr(sc0, f) for f in SCORE_FIELDS})
        study = studies.get(key)
        if study is None:
            studies.clear()
            study = studies[key] = Study(key)
        policy = SwitchingPolicy(sc, study.mpc, study.table)
        plant = study.plant
        x0 = plant.modal_coordinates(plant.initial_state(sc.initial_condition), sc.n_modes)
        policy(0, x0, 0.0)
        d = policy.decisions[0]
        scores = sorted(c.score for c in d.candidates)
        numbers = {"choice p*": d.choice, "moves": d.moves}
        for c in d.candidates:
            numbers[f"J_mmpc({c.position:g})"] = c.mpc_cost
        for c in d.candidates:
            numbers[f"J_dmoc({d.current:g}→{c.position:g})"] = c.dmoc_cost
        numbers["margin to 2nd"] = scores[1] - scores[0] if len(scores) > 1 else math.nan
        fig = plot_decision(
            d, sc.transfer_weight, title=f"Decision (30) at t = 0, w = {sc.transfer_weight:.3g}"
        )
        return numbers, [fig], d

    return Panel("Actuator activation policy (30): the first decision", controls, compute)


def closed_loop_panel(scenario: Scenario | None = None, steps: int = 120, history=None) -> Panel:
    r"""The switching closed loop (§III) on the high-fidelity plant, behind a Run button.

    Controls: the transfer weight w, the arm mass, κ, η and the number of samples.
    Readout: closed-loop cost, :math:`\max|u|`, worst violation at :math:`\zeta_c`, final
    :math:`\|x\|`, the number of decisions and of moves.

    ``history``, a :class:`~workbench.loop.run.History` of the switching policy on
    ``scenario`` for ``steps`` samples computed before (e.g. by
    :func:`~workbench.report.run_study`), is shown as the default result instead of
    running the loop again.
    """
    sc0 = scenario if scenario is not None else paper_scenario()
    controls = {
        "transfer_weight": log_slider("transfer weight w", sc0.transfer_weight, -9, 0, 0.25),
        "arm_mass": log_slider("arm mass M", sc0.arm_mass, 0, 5),
        "kappa": float_slider("κ", sc0.kappa, 0.05, 0.5, 0.005, ".4"),
        "eta": float_slider("η", sc0.eta, 0.0, 4.0, 1e-4, ".5"),
        "steps": int_slider("steps", steps, 10, 500, 10),
    }

    memo = {(sc0, steps): history} if history is not None else {}

    def compute(steps, **values):
        sc = _scenario_from(sc0, **values)
        hist = memo.pop((sc, steps), None) or simulate(sc, steps, "switching")
        s = summarize(hist, sc)
        numbers = {
            "closed-loop cost": s["cost"],
            "max |u|": s["max_abs_input"],
            "worst violation": s["worst_violation"],
            "final ||x||": s["final_l2_norm"],
            "decisions": s["decisions"],
            "moves": len(s["moves"]),
            "path": " → ".join([f"{sc.start_position:g}"] + [f"{m['to']:g}" for m in s["moves"]]),
        }
        figs = [
            study_plots.plot_arm(hist, sc.positions),
            study_plots.plot_input(hist, sc.u_bounds),
        ]
        return numbers, figs, hist

    return Panel("Switching closed loop", controls, compute, button="Run")


# -- 05: the paper study --------------------------------------------------------------------
def study_panel(scenario: Scenario | None = None, steps: int = 250, result=None) -> Panel:
    r"""The whole paper study (switching and every fixed position), behind a Run button.

    Controls: κ, η, the transfer weight w, Q, R, n_modes and the number of samples.
    Readout: each run's closed-loop cost, the best fixed position, the switching
    policy's moves and, for every start position, the fixed run's cost over the
    switching run's (does moving pay?). Figures: the comparison, Figs. 3–5 and the
    constraint at :math:`\zeta_c`.

    ``result``, a :class:`~workbench.report.StudyResult` of ``scenario`` for ``steps``
    samples computed before, is shown as the default instead of running the study again.
    """
    sc0 = scenario if scenario is not None else paper_scenario()
    controls = {
        "kappa": float_slider("κ", sc0.kappa, 0.05, 0.5, 0.005, ".4"),
        "eta": float_slider("η", sc0.eta, 0.0, 4.0, 1e-4, ".5"),
        "transfer_weight": log_slider("transfer weight w", sc0.transfer_weight, -9, 0, 0.25),
        "Q": log_slider("Q", sc0.Q, -1, 4),
        "R": log_slider("R", sc0.R, -4, 1),
        "n_modes": int_slider("n_modes", sc0.n_modes, 2, 40),
        "steps": int_slider("steps", steps, 10, 500, 10),
    }

    memo = {(sc0, steps): result} if result is not None else {}

    def compute(steps, **values):
        sc = _scenario_from(sc0, **values)
        result = memo.pop((sc, steps), None) or run_study(sc, steps)
        summary = comparison(result)
        numbers = {name: run["cost"] for name, run in summary["runs"].items()}
        numbers["best fixed"] = summary["best_fixed_position"]
        moves = summary["runs"]["switching"]["moves"]
        numbers["switching path"] = " → ".join(
            [f"{sc.start_position:g}"] + [f"{m['to']:g}" for m in moves]
        )
        for row in summary.get("fair", []):
            numbers[f"from {row['start']:g}: fixed / switching"] = row["ratio"]
        figs = study_figures(result, summary)
        order = ("comparison.png", "fig3_profile.png", "fig4_input.png", "fig5_arm.png")
        figs = [figs[name] for name in order] + [figs["constraint.png"]]
        return numbers, figs, (result, summary)

    return Panel("The paper study (§III)", controls, compute, button="Run study")
