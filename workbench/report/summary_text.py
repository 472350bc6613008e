"""The text of the main job's summary, written from the run's own numbers.

:func:`explain` turns the summary of :func:`workbench.report.comparison` into the
paragraphs of ``summary.md`` and :func:`markdown` into the whole Markdown page. Every
number, position and mode count in the text comes from the summary, so no sentence can
go stale when the scenario changes (``tests/test_report.py`` changes ``--n-modes`` and
``--positions`` and checks that the text follows).

The page opens with :func:`problems_paragraph`: every closed loop that went wrong
(``problems.run_problems``: not stabilized, a growing norm, non-optimal solves,
fallbacks, a violation beyond the slack), or the statement that none did; the header
then names every scenario field that differs from the paper's (:func:`scenario_line`).
A gap between a prediction and its closed loop is a percentage below a factor of
:data:`FACTOR_FROM` and a factor from there on.
"""

from __future__ import annotations

import numpy as np

from workbench.report.output_feedback import markdown_section

#: Relative difference below which a predicted cost "matches" the closed-loop cost.
PREDICTION_TOLERANCE = 0.01
#: From this factor between a prediction and its closed loop on, the text gives the
#: factor, not a percentage (a closed loop at 518 x its prediction is not "+51700 %").
FACTOR_FROM = 2.0


def _path(path) -> str:
    return " → ".join(f"{p:g}" for p in path)


def _fmt(x: float) -> str:
    return f"{x:.4g}"


def explain(summary: dict) -> str:
    """The summary's text, written from the numbers in ``summary`` alone.

    A warning first if a closed loop went wrong (``summary["problems"]``); then four
    paragraphs: does moving pay (the fair comparison); the best fixed run and the
    start-position effect; how well the policy's predicted costs matched the closed
    loop; Remark 1, if a prespecified position sits on a node of an unstable mode.
    """
    sc = summary["scenario"]
    p0 = sc["start_position"]
    runs, best_p = summary["runs"], summary["best_fixed_position"]
    sw = runs["switching"]["cost"]
    stay = runs[f"fixed {p0:g}"]["cost"]
    best = runs[f"fixed {best_p:g}"]["cost"]
    paragraphs = []
    problems = summary.get("problems") or []
    if problems:  # the verdict is read on its own too (notebook 04): it says so first
        failed = _failed_runs(summary)
        others = [r for r in dict.fromkeys(p["run"] for p in problems) if r not in failed]
        text = "**Read with care.**"
        if failed:
            many = len(failed) > 1
            text += (
                f" {len(failed)} closed loop{'s' if many else ''} did not stabilize "
                f"({', '.join(failed)}): {'their costs are' if many else 'its cost is'} not "
                "that of a stabilized plant."
            )
        if others:
            text += f" Problems in {', '.join(others)} too (see `problems`)."
        paragraphs.append(text)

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
            factor = r["switching_cost"] / r["fixed_cost"]
            more = (
                f"{factor:.3g} times what staying costs"
                if factor >= FACTOR_FROM
                else f"{100 * (factor - 1):.2g} % more than staying"
            )
            text.append(
                f"From {r['start']:g} moving does not pay: the policy's path "
                f"{_path(r['path'])} costs {_fmt(r['switching_cost'])}, {more} "
                f"({_fmt(r['fixed_cost'])})."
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
            text.append(_first_decision(first, p0, best_p))
        text = [t for t in text if t]
        paragraphs.append(" ".join(text))
    elif best_p != p0 or sw <= best:
        paragraphs.append(
            f"**The start position.** The switching run from {p0:g} ({_fmt(sw)}) is at or "
            f"below every fixed position (the best: {best_p:g}, {_fmt(best)})."
        )

    preds = [q for q in summary.get("predictions", []) if q["time"] == 0 and not q["later_moves"]]
    if preds:
        paragraphs.append(_predictions(preds, summary))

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


def _first_decision(first: dict, p0: float, best_p: float) -> str:
    """What the first decision predicted for going to ``best_p``, and why it did not."""
    going = first["candidates"].get(best_p)
    chosen = first["predicted"]
    to = first["to"]
    if going is None:
        return ""
    if not np.isfinite(going):
        return (
            f"At its first decision the MPC along the transfer from {p0:g} to {best_p:g} "
            "was infeasible."
        )
    if to == best_p:
        return (
            f"At its first decision the policy did choose {best_p:g} (predicted cost "
            f"{_fmt(chosen)}); the switching run costs more because its arm starts at "
            f"{p0:g} and must travel."
        )
    what = "staying at" if to == p0 else "going to"
    head = (
        f"At its first decision the policy predicted that going from {p0:g} to {best_p:g} "
        f"would cost {_fmt(going)}, against {_fmt(chosen)} for {what} {to:g}, the position "
        "it chose"
    )
    if going > chosen * (1 + 1e-9):
        return head + ": so the MPC's own prediction kept it from going there."
    transfer = first.get("transfer_costs", {})
    w_going, w_chosen = transfer.get(best_p), transfer.get(to)
    why = "the transfer cost w J_dmoc decided"
    if w_going is not None and w_chosen is not None:
        why += f" ({_fmt(w_going)} to go to {best_p:g}, {_fmt(w_chosen)} for its choice)"
    level = "the same" if going >= chosen * (1 - 1e-9) else "a lower"
    return head + f": {best_p:g} had {level} predicted MPC cost, and {why}."


def _predictions(preds: list[dict], summary: dict) -> str:
    """The paragraph that sets each first decision's prediction against its closed loop."""
    n_modes = summary["scenario"]["n_modes"]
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
    worst = max(abs(q["relative_difference"]) for q in preds)
    if worst <= PREDICTION_TOLERANCE:
        return text + (
            f". They agree to {100 * worst:.2g} %. So the greedy one-horizon scoring "
            "predicts what a choice will cost: it is not what makes a switching run "
            "cost more than a fixed one."
        )
    # closed loop / prediction, or its inverse: the factor between the two, >= 1
    factors = [
        max(r, 1 / r) if 0 < r < np.inf else np.inf
        for r in (q["relative_difference"] + 1 for q in preds)
    ]
    if max(factors) >= FACTOR_FROM:
        text += f". They differ by a factor of up to {max(factors):.3g}"
    else:
        text += f". They differ by up to {100 * worst:.2g} %"
    failed = set(_failed_runs(summary))
    p0 = summary["scenario"]["start_position"]
    above = [
        f"{q['from']:g}"
        for q in preds
        if q["closed_loop"] > q["predicted"]
        and ("switching" if q["from"] == p0 else f"switching from {q['from']:g}") in failed
    ]
    if above:
        return text + (
            f": the closed loop from {', '.join(above)} did not stabilize and cost more than "
            "predicted, while each prediction is the cost of a plan that stabilizes the "
            "MPC's model (the plant has what the model leaves out)."
        )
    return text + (
        ", so here the predictions are not the closed-loop costs: a short run stops "
        "counting at its last sample while a prediction counts the whole tail; or the "
        "model's error, or slack the plan paid for, shows."
    )


def _failed_runs(summary: dict) -> list[str]:
    """The runs that did not stabilize, by name (see ``problems.run_problems``)."""
    kinds = ("not_stabilized", "growing")
    return list(dict.fromkeys(p["run"] for p in summary.get("problems", []) if p["kind"] in kinds))


def problems_paragraph(summary: dict) -> str:
    """The summary's first lines: every run that went wrong and how, or that none did."""
    problems = summary.get("problems")
    if problems is None:
        return ""
    if not problems:
        return (
            "**Every closed loop stabilized**, with optimal MPC solves and the plant's "
            "x(ζ_c) within the bounds plus the slack its MPC planned (to 2 % of the "
            "bounds' width: the model's error at ζ_c)."
        )
    runs = list(dict.fromkeys(p["run"] for p in problems))
    failed = _failed_runs(summary)
    total = len(summary["runs"]) + sum(
        1 for r in summary.get("fair") or [] if r["start"] != summary["scenario"]["start_position"]
    )
    head = (
        f"**Problems: {len(failed)} of the {total} closed loops did not stabilize.**"
        if failed
        else f"**Problems in {len(runs)} closed loop{'s' if len(runs) > 1 else ''}.**"
    )
    lines = [head + " Read the comparisons below with this in mind.", ""]
    lines += [  # one line per run
        f"- {run}: " + "; ".join(p["message"] for p in problems if p["run"] == run) for run in runs
    ]
    return "\n".join(lines)


def scenario_line(summary: dict) -> str:
    """The header's line naming every scenario field that differs from the paper's."""
    diff = summary.get("differs_from_paper")
    if diff is None:
        return ""
    if not diff:
        return "Scenario: the paper's (§III), every field."
    return (
        "Scenario: the paper's (§III) except "
        + ", ".join(
            f"{name} = {_value(d['value'])} (paper: {_value(d['paper'])})"
            for name, d in diff.items()
        )
        + "."
    )


def _value(v) -> str:
    if isinstance(v, list | tuple):
        return "(" + ", ".join(_value(x) for x in v) + ")"
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


def _sub(n: int) -> str:
    return str(n).translate(str.maketrans("0123456789", "₀₁₂₃₄₅₆₇₈₉"))


def markdown(summary: dict) -> str:
    """The whole ``summary.md``: the problems first, the scenario, the fair comparison,
    every run, the text, the w table."""
    sc = summary["scenario"]
    lines = ["# Paper study: does moving the actuator pay?", ""]
    first = problems_paragraph(summary)
    if first:
        lines += [first, ""]
    lines += [
        f"{summary['steps']} samples ({summary['time']:g} time units), a "
        f"{sc['n_modes']}-mode MPC on the high-fidelity plant ({sc['plant']}, "
        f"{sc['plant_resolution']}), positions "
        + ", ".join(f"{p:g}" for p in sc["positions"])
        + f", transfer weight w = {sc['transfer_weight']:g}. Cost is "
        "Σ Q‖x‖²_L2 + R u² on the plant's state.",
        "",
    ]
    if scenario_line(summary):
        lines += [scenario_line(summary), ""]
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
