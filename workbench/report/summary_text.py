"""The text of the main job's summary, written from the run's own numbers.

:func:`explain` turns the summary of :func:`workbench.report.comparison` into the
paragraphs of ``summary.md`` and :func:`markdown` into the whole Markdown page. Every
number, position and mode count in the text comes from the summary, so no sentence can
go stale when the scenario changes (``tests/test_report.py`` changes ``--n-modes`` and
``--positions`` and checks that the text follows).
"""

from __future__ import annotations

import numpy as np

from workbench.report.output_feedback import markdown_section

#: Relative difference below which a predicted cost "matches" the closed-loop cost.
PREDICTION_TOLERANCE = 0.01


def _path(path) -> str:
    return " → ".join(f"{p:g}" for p in path)


def _fmt(x: float) -> str:
    return f"{x:.4g}"


def explain(summary: dict) -> str:
    """The summary's text, written from the numbers in ``summary`` alone.

    Four paragraphs: does moving pay (the fair comparison); the best fixed run and the
    start-position effect; how well the policy's predicted costs matched the closed
    loop; Remark 1, if a prespecified position sits on a node of an unstable mode.
    """
    sc = summary["scenario"]
    n_modes, p0 = sc["n_modes"], sc["start_position"]
    runs, best_p = summary["runs"], summary["best_fixed_position"]
    sw = runs["switching"]["cost"]
    stay = runs[f"fixed {p0:g}"]["cost"]
    best = runs[f"fixed {best_p:g}"]["cost"]
    paragraphs = []

    fair = summary.get("fair") or []
    if fair:
        pays = [r for r in fair if r["switching_cost"] < r["fixed_cost"] * (1 - 1e-9)]
        worse = [r for r in fair if r["switching_cost"] > r["fixed_cost"] * (1 + 1e-9)]
        still = [r for r in fair if not r["moves"] and r not in pays and r not in worse]
        text = [
            "**Does moving pay?** For each start position, the switching policy "
            "against the actuator staying there."
        ]
        if pays:
            lo, hi = min(r["ratio"] for r in pays), max(r["ratio"] for r in pays)
            starts = ", ".join(f"{r['start']:g}" for r in pays)
            text.append(
                f"Moving pays from {len(pays)} of {len(fair)} start positions ({starts}): "
                + (
                    f"the cost is {lo:.3g} times lower"
                    if len(pays) == 1
                    else f"the cost is {lo:.3g} to {hi:.3g} times lower"
                )
                + " than staying."
            )
        if still:
            starts = ", ".join(f"{r['start']:g}" for r in still)
            text.append(f"From {starts} the policy never moves, so its run is the fixed one.")
        for r in worse:
            text.append(
                f"From {r['start']:g} moving does not pay: the policy's path "
                f"{_path(r['path'])} costs {_fmt(r['switching_cost'])}, "
                f"{100 * (r['switching_cost'] / r['fixed_cost'] - 1):.2g} % more than "
                f"staying ({_fmt(r['fixed_cost'])})."
            )
        paragraphs.append(" ".join(text))
    else:
        paragraphs.append(
            f"Against never moving from the start position {p0:g} (cost {_fmt(stay)}), the "
            f"switching policy's closed-loop cost {_fmt(sw)} is "
            + (f"{stay / sw:.3g} times lower." if sw < stay else "not lower.")
        )

    first = next((q for q in summary.get("predictions", []) if q["from"] == p0), None)
    if best_p != p0 and best < sw:
        text = [
            f"**The start position.** The cheapest run of all is the actuator fixed at "
            f"{best_p:g} ({_fmt(best)}), below the switching run from {p0:g} ({_fmt(sw)}). "
            f"That compares two start positions: the fixed run starts with the actuator "
            f"already at {best_p:g}, the switching run starts at {p0:g}."
        ]
        if first is not None and first["time"] == 0:
            going = first["candidates"].get(best_p)
            if going is not None and np.isfinite(going):
                text.append(
                    f"At its first decision the policy predicted that going from {p0:g} to "
                    f"{best_p:g} would cost {_fmt(going)}, against {_fmt(first['predicted'])} "
                    f"for {first['to']:g}, its choice: "
                    + (
                        "so it was right not to go there."
                        if going > first["predicted"]
                        else "yet it chose otherwise (the transfer cost decided)."
                    )
                )
            elif going is not None:
                text.append(
                    f"At its first decision the MPC along the transfer from {p0:g} to "
                    f"{best_p:g} was infeasible."
                )
        paragraphs.append(" ".join(text))
    elif best_p != p0 or sw <= best:
        paragraphs.append(
            f"**The start position.** The switching run from {p0:g} ({_fmt(sw)}) is at or "
            f"below every fixed position (the best: {best_p:g}, {_fmt(best)})."
        )

    preds = [q for q in summary.get("predictions", []) if q["time"] == 0 and not q["later_moves"]]
    if preds:
        worst = max(abs(q["relative_difference"]) for q in preds)
        items = ", ".join(
            f"{_fmt(q['predicted'])} → {_fmt(q['closed_loop'])} "
            + (
                f"({q['from']:g} to {q['to']:g})"
                if q["to"] != q["from"]
                else f"(staying at {q['from']:g})"
            )
            for q in preds
        )
        text = (
            f"**Predicted against closed-loop costs.** The policy (30) scores each candidate "
            f"by the cost the {n_modes}-mode MPC predicts from where the arm is, over its "
            f"horizon and the dual-mode tail after it. For the choice of each first decision "
            f"the prediction and the closed loop on the high-fidelity plant, over "
            f"{summary['steps']} samples: {items}"
        )
        if worst <= PREDICTION_TOLERANCE:
            text += (
                f". They agree to {100 * worst:.2g} %. So the greedy one-horizon scoring "
                "predicts what a choice will cost: it is not what makes a switching run "
                "cost more than a fixed one."
            )
        else:
            text += (
                f". They differ by up to {100 * worst:.2g} %, so here the predictions are not "
                "the closed-loop costs: a short run stops counting at its last sample while "
                "a prediction counts the whole tail; or the model's error, or slack the plan "
                "paid for, shows."
            )
        paragraphs.append(text)

    for row in summary.get("unstable_nodes", []):
        p, n = row["position"], row["mode"]
        text = (
            f"**Remark 1.** At {p:g} the actuator sits on a node of the unstable mode "
            f"φ{_sub(n)} (φ{_sub(n)}({p:g}) = 0), so it cannot steer that mode."
        )
        if abs(row["content"]) < 1e-9:
            text += (
                f" The initial profile ({sc['initial_profile']}) has no φ{_sub(n)} content, so "
                f"a run that starts at {p:g} never needs to steer it: {p:g} is a cheap place "
                "to start. An arm that travels there from elsewhere excites "
                f"φ{_sub(n)} on the way and must cancel it before it arrives."
            )
        else:
            text += (
                f" The initial profile has φ{_sub(n)} content ({row['content']:.3g} of its "
                "norm), which an actuator held there leaves to grow."
            )
        paragraphs.append(text)

    failed = summary.get("failed") or {}
    if failed:
        paragraphs.append(
            "**Output feedback at a node.** The actuator fixed at "
            + ", ".join(f"{float(p):g}" for p in failed)
            + " found no feasible MPC plan: it sits on a node of an unstable mode, which the "
            "estimate never puts at exactly zero, so (29f) cannot hold (Remark 1)."
        )
    return "\n\n".join(paragraphs)


def _sub(n: int) -> str:
    return str(n).translate(str.maketrans("0123456789", "₀₁₂₃₄₅₆₇₈₉"))


def markdown(summary: dict) -> str:
    """The whole ``summary.md``: the fair comparison, every run, the text, the w table."""
    sc = summary["scenario"]
    lines = [
        "# Paper study: does moving the actuator pay?",
        "",
        f"{summary['steps']} samples ({summary['time']:g} time units), a "
        f"{sc['n_modes']}-mode MPC on the high-fidelity plant ({sc['plant']}, "
        f"{sc['plant_resolution']}), positions "
        + ", ".join(f"{p:g}" for p in sc["positions"])
        + f", transfer weight w = {sc['transfer_weight']:g}. Cost is "
        "Σ Q‖x‖²_L2 + R u² on the plant's state.",
        "",
    ]
    fair = summary.get("fair") or []
    if fair:
        lines += [
            "| start p | switching policy from p | its cost | fixed at p | fixed / switching |",
            "|---:|---|---:|---:|---:|",
        ]
        for r in fair:
            lines.append(
                f"| {r['start']:g} | {_path(r['path'])} | {r['switching_cost']:.6g} | "
                f"{r['fixed_cost']:.6g} | {r['ratio']:.3g} |"
            )
        lines.append("")
    lines += [
        f"Every run of the scenario (the switching run starts at {sc['start_position']:g}):",
        "",
        "| run | cost | max abs u | worst violation | max slack | final L2 norm "
        "| non-optimal MPC | moves |",
        "|---|---:|---:|---:|---:|---:|---:|---|",
    ]
    for name, r in summary["runs"].items():
        moves = ", ".join(f"{m['from']:g}→{m['to']:g} at t={m['time']:.3g}" for m in r["moves"])
        lines.append(
            f"| {name} | {r['cost']:.6g} | {r['max_abs_input']:.4g} | "
            f"{r['worst_violation']:.3g} | {r.get('max_slack', 0.0):.3g} | "
            f"{r['final_l2_norm']:.3g} | {r['non_optimal_steps']} | {moves or '—'} |"
        )
    lines += ["", summary["verdict"], ""]
    if "output_feedback" in summary:
        lines += markdown_section(summary["output_feedback"])
    sweep = summary.get("first_decision_by_weight") or []
    if sweep:
        w0 = sc["transfer_weight"]
        lines += [
            f"First decision for other transfer weights w (the run used w = {w0:g}):",
            "",
            "| w | " + " | ".join(f"{r['weight']:g}" for r in sweep) + " |",
            "|---|" + "---:|" * len(sweep),
            "| arm goes to | " + " | ".join(f"{r['choice']:g}" for r in sweep) + " |",
            "",
        ]
    return "\n".join(lines)
