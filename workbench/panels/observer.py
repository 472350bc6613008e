r"""The output-feedback panel of notebook 06: sensors, noise, n_modes and back-off → closed loop.

Built like the panels of :mod:`workbench.panels` (a :class:`~workbench.panels.Panel`:
controls, a readout, figures, and the default figure also as a static PNG). It holds no
model code: the runs come from :func:`workbench.simulate`, the filter from
:mod:`workbench.loop.observer`, the figures from :mod:`workbench.plots.observer`.

Programmatic use (what the tests do)::

    panel = output_feedback_panel(steps=60)
    panel.numbers["cost, output feedback"]
    panel.set(sensor_1=0.3, measurement_noise=1e-2)
    panel.run()
"""

from __future__ import annotations

import dataclasses

from workbench.panels.panel import Panel, float_slider, int_slider, log_slider
from workbench.plots import observer as observer_plots
from workbench.policy.switching import simulate, transfer_table
from workbench.report.output_feedback import study_with_table
from workbench.scenario.definition import Scenario, paper_scenario

#: The sensors of the issue's main job.
DEFAULT_SENSORS = (0.2, 0.45, 0.8)


def output_feedback_panel(
    scenario: Scenario | None = None, steps: int = 150, histories: dict | None = None
) -> Panel:
    r"""The switching closed loop under output feedback beside the full-state one (*Run*).

    Controls: the three sensor positions, the measurement noise :math:`\sigma_v`, the
    model's n_modes and the back-off factor k. Readout: the closed-loop cost and the
    worst violation of :math:`x(\zeta_c)` on the true plant of both loops, the largest
    and final estimation error, the filter's :math:`\sigma_c` and its slowest
    eigenvalue. A sensor set that cannot see an unstable mode (all three at 0.5) is
    refused in the readout.

    ``histories``, ``{"full state": History, "output feedback": History}`` of ``scenario``
    (with its sensors) for ``steps`` samples computed before, is shown as the default
    result instead of running the loops again.
    """
    sc0 = scenario if scenario is not None else paper_scenario()
    if not sc0.sensors:
        sc0 = dataclasses.replace(sc0, sensors=DEFAULT_SENSORS, measurement_noise=1e-3)
    s = list(sc0.sensors) + [0.5] * max(0, 3 - len(sc0.sensors))
    controls = {
        "sensor_1": float_slider("sensor 1", s[0], 0.0, 1.0, 0.01),
        "sensor_2": float_slider("sensor 2", s[1], 0.0, 1.0, 0.01),
        "sensor_3": float_slider("sensor 3", s[2], 0.0, 1.0, 0.01),
        "measurement_noise": log_slider("noise σ_v", max(sc0.measurement_noise, 1e-6), -6, -1),
        "n_modes": int_slider("n_modes", sc0.n_modes, 3, 40),
        "backoff": float_slider("back-off k", sc0.backoff, 0.0, 10.0, 0.5),
    }
    memo = {sc0: histories} if histories is not None else {}
    table = transfer_table(sc0)  # no control here changes the arm or the positions

    def compute(sensor_1, sensor_2, sensor_3, **values):
        sensors = tuple(dict.fromkeys((sensor_1, sensor_2, sensor_3)))  # drop repeats
        sc = dataclasses.replace(sc0, sensors=sensors, **values)
        study = study_with_table(sc, table)
        obs = study.observer  # raises (shown in the readout) for a blind sensor set
        full_sc = dataclasses.replace(sc, sensors=())
        runs = memo.pop(sc, None) or {
            "full state": simulate(full_sc, steps, study=study_with_table(full_sc, table)),
            "output feedback": simulate(sc, steps, study=study),
        }
        full, of = runs["full state"], runs["output feedback"]
        numbers = {
            "cost, full state": full.cost,
            "cost, output feedback": of.cost,
            "worst violation, full state": full.worst_violation(sc.x_bounds),
            "worst violation, output feedback": of.worst_violation(sc.x_bounds),
            "max estimation error": float(of.estimation_error.max()),
            "final estimation error": float(of.estimation_error[-1]),
            "σ_c of the filter": obs.point_std(sc.constraint_point),
            "slowest |observer eigenvalue|": float(abs(obs.eigenvalues[0])),
        }
        figs = [
            observer_plots.plot_feedback_comparison(runs, sc.x_bounds, sc.constraint_point),
            observer_plots.plot_estimate(of),
        ]
        return numbers, figs, runs

    return Panel("Output feedback: sensors, noise, n_modes, back-off", controls, compute, "Run")


__all__ = ["DEFAULT_SENSORS", "output_feedback_panel"]
