r"""The output-feedback section of ``reproduce``'s summary (the mechanism is
:mod:`workbench.loop.output_feedback`)."""

from __future__ import annotations

import numpy as np

from workbench.policy.switching import Study


def study_with_table(scenario, table):
    """A :class:`~workbench.policy.Study` of ``scenario`` that re-uses a DMOC transfer table.

    The table depends only on the arm, the positions, N_d, h and alpha, not on the sensors,
    the noise, the model's modes or the back-off; the comparison runs of output feedback
    share it instead of solving the same transfers again.
    """
    return Study(scenario).with_table(table)


# -- the summary of the main job ------------------------------------------------------------
def run_summary(hist, x_bounds) -> dict:
    """Cost, worst violation on the true plant and estimation error of one run."""
    err = hist.estimation_error
    return {
        "cost": hist.cost,
        "worst_violation": hist.worst_violation(x_bounds),
        "max_abs_input": hist.max_abs_input,
        "max_estimation_error": float(err.max()),
        "rms_estimation_error": float(np.sqrt(np.mean(err**2))),
        "final_estimation_error": float(err[-1]),
        "moves": [
            f"{d.current:g}→{d.choice:g} at t={d.time:.3g}" for d in hist.decisions if d.moves
        ],
    }


def summary_section(result) -> dict:
    r"""The output-feedback section of the main job's summary (a ``StudyResult`` with sensors).

    Compares the switching run under output feedback with the same run under full-state
    feedback (and without the back-off, when the scenario backs off): cost, worst
    violation of the point constraint by the true plant, and estimation error
    :math:`\|\hat x(i|i) - \mathcal P_n x_{plant}(t_i)\|`.
    """
    sc = result.scenario
    study = Study(sc)
    obs = study.observer
    sigma_c = obs.point_std(sc.constraint_point)
    name = "output feedback" + (f", back-off k = {sc.backoff:g}" if sc.backoff > 0 else "")
    runs = {n: run_summary(h, sc.x_bounds) for n, h in result.references.items()}
    runs[name] = run_summary(result.switching, sc.x_bounds)
    full, of = runs["full state"], runs[name]
    lines = [
        f"With {len(sc.sensors)} point sensors at {', '.join(f'{z:g}' for z in sc.sensors)} "
        f"(sigma_v = {sc.measurement_noise:g}) the switching run costs {of['cost']:.4g}, "
        f"{100 * (of['cost'] / full['cost'] - 1):+.3g} % against full-state feedback "
        f"({full['cost']:.4g}); the true plant violates x({sc.constraint_point:g}) by at most "
        f"{of['worst_violation']:.3g} (full state: {full['worst_violation']:.3g}), and the "
        f"estimation error falls from {of['max_estimation_error']:.3g} to "
        f"{of['final_estimation_error']:.3g}."
    ]
    if sc.backoff > 0:
        plain = runs["output feedback, no back-off"]
        if plain["worst_violation"] == 0.0:
            effect = "had nothing to stop: the run without it kept the bounds too"
        elif of["worst_violation"] == 0.0:
            effect = (
                "stops the violations on the true plant (without it: "
                f"{plain['worst_violation']:.3g})"
            )
        else:
            effect = (
                f"does not stop the violations: {of['worst_violation']:.3g} left, "
                f"{plain['worst_violation']:.3g} without it"
            )
        lines.append(
            f"The back-off of {sc.backoff:g} sigma_c = {sc.backoff * sigma_c:.3g} {effect}; "
            f"it costs {100 * (of['cost'] / plain['cost'] - 1):+.3g} % ({plain['cost']:.4g} → "
            f"{of['cost']:.4g})."
        )
        low, high = study.x_bounds
        if not low <= 0.0 <= high:
            lines.append(
                "The tightened bounds exclude the equilibrium x = 0 that the MPC regulates "
                "to, so the loop must fight them: lower the back-off or the noise."
            )
    else:
        lines.append(
            "No back-off was applied (--backoff K tightens the point bounds by K sigma_c, "
            f"sigma_c = {sigma_c:.3g})"
            + (
                "; the true plant kept the bounds without it."
                if of["worst_violation"] == 0.0
                else "; try it: the true plant left the bounds."
            )
        )
    return {
        "sensors": list(sc.sensors),
        "measurement_noise": sc.measurement_noise,
        "process_noise": sc.process_noise,
        "noise_seed": sc.noise_seed,
        "initial_estimate": sc.initial_estimate,
        "backoff": sc.backoff,
        "sigma_c": sigma_c,
        "enforced_x_bounds": list(study.x_bounds),
        "slowest_observer_eigenvalue": float(np.abs(obs.eigenvalues[0])),
        "fixed_without_plan": {f"{p:g}": msg for p, msg in result.failed.items()},
        "runs": runs,
        "verdict": " ".join(lines),
    }


def markdown_section(section: dict) -> list[str]:
    """The output-feedback section as Markdown lines."""
    lines = [
        "## Output feedback against full-state feedback",
        "",
        f"Sensors at {', '.join(f'{z:g}' for z in section['sensors'])}, "
        f"sigma_v = {section['measurement_noise']:g}, sigma_w = {section['process_noise']:g}, "
        f"seed {section['noise_seed']}, initial estimate {section['initial_estimate']}; "
        f"filter's sigma at zeta_c = {section['sigma_c']:.3g}, slowest observer eigenvalue "
        f"|{section['slowest_observer_eigenvalue']:.4g}|; the MPC enforced "
        f"{section['enforced_x_bounds'][0]:.4g} <= x(zeta_c) <= "
        f"{section['enforced_x_bounds'][1]:.4g} on the estimate.",
        "",
        "| switching run | cost | worst violation (true plant) | max est. error | "
        "RMS est. error | final est. error | moves |",
        "|---|---:|---:|---:|---:|---:|---|",
    ]
    for name, r in section["runs"].items():
        lines.append(
            f"| {name} | {r['cost']:.6g} | {r['worst_violation']:.3g} | "
            f"{r['max_estimation_error']:.3g} | {r['rms_estimation_error']:.3g} | "
            f"{r['final_estimation_error']:.3g} | {', '.join(r['moves']) or '—'} |"
        )
    lines += ["", section["verdict"], ""]
    return lines


__all__ = ["markdown_section", "run_summary", "study_with_table", "summary_section"]
