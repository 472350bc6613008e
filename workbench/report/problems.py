r"""What went wrong in a closed loop: the criteria of the run's problems.

:func:`run_problems` names what went wrong in one closed loop (it does not stabilize,
ends with a growing norm, has non-optimal MPC solves or fallbacks, or violates the
point constraint beyond its slack), each test relative to the run's own scale
(:data:`STABILIZED_FRACTION`, :data:`GROWTH_WINDOW`, :data:`GROWTH_TOLERANCE`,
:data:`GROWTH_FLOOR`, :data:`VIOLATION_TOLERANCE`); :func:`all_problems` gathers those
of every run of a summary, by run. The summary names them at its top
(:func:`workbench.report.summary_text.problems_paragraph`), and ``reproduce --strict``
exits with 3 on any.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from workbench.loop.run import History
    from workbench.scenario.definition import Scenario

#: A closed loop has stabilized when its final L2 norm is below this fraction of the
#: initial one (at least halved); see :func:`run_problems`.
STABILIZED_FRACTION = 0.5
#: Samples at the end of a run over which a growing norm is looked for (fewer in a
#: shorter run), and the relative growth over them that counts as growing.
GROWTH_WINDOW = 10
GROWTH_TOLERANCE = 1e-3
#: Below this fraction of the initial norm the state is at the solvers' noise level and
#: a rise of it is not called growth.
GROWTH_FLOOR = 1e-6
#: A plant violation beyond the run's largest slack by more than this fraction of the
#: width of the admissible interval of x(ζ_c) is named: the truncated modal model the
#: MPC plans with misses the plant's x(ζ_c) by less than that in the paper's study
#: (0.012 for the actuator fixed at 0.1, against a width of 3).
VIOLATION_TOLERANCE = 0.02


def run_problems(hist: History, scenario: Scenario) -> list[dict]:
    r"""What went wrong in a closed loop, each as ``{"kind", "message"}``; empty if nothing.

    With :math:`\nu_i = \|x(\cdot, t_i)\|_{L^2}` over the samples :math:`i = 0..T`:

    * ``not_stabilized``: :math:`\nu_T \ge` :data:`STABILIZED_FRACTION` :math:`\nu_0`,
      the loop has not (yet) at least halved the norm it started from;
    * ``growing``: the norm rises over the last :math:`k = \min(`:data:`GROWTH_WINDOW`
      :math:`, T)` samples,

      .. math::

         \nu_T > (1 + \epsilon_g)\, \nu_{T-k} \quad\text{and}\quad
         \nu_T > \epsilon_f\, \nu_0

      with :math:`\epsilon_g` = :data:`GROWTH_TOLERANCE` and :math:`\epsilon_f` =
      :data:`GROWTH_FLOOR`;
    * ``non_optimal``: MPC solves whose status is not "optimal" (the loop applied the
      previous plan's next input instead);
    * ``fallbacks``: solves whose fast-path answer was not certified optimal and that
      the certified solver decided instead (:attr:`History.fallbacks`);
    * ``violation``: the plant's :math:`x(\zeta_c)` leaves the bounds by more than the
      largest slack the MPC planned, plus :data:`VIOLATION_TOLERANCE` times the width of
      the bounds.

    Every test is relative (to the initial norm, to the bounds' width), so it holds at
    every scale.
    """
    nu = np.asarray(hist.l2_norm, dtype=float)
    T = nu.size - 1
    problems = []
    start, end = float(nu[0]), float(nu[-1])
    k = min(GROWTH_WINDOW, T)
    growing = k > 0 and end > (1 + GROWTH_TOLERANCE) * nu[-1 - k] and end > GROWTH_FLOOR * start
    if not end < STABILIZED_FRACTION * start:
        falling = k > 0 and end < nu[-1 - k]
        problems.append(
            {
                "kind": "not_stabilized",
                "message": f"does not stabilize in its {T} samples: its L2 norm ends at "
                f"{end:.3g}, not below {STABILIZED_FRACTION:g} x the start's {start:.3g}"
                + (" (it is falling at the end: a longer run may get there)" if falling else ""),
            }
        )
    if growing:
        problems.append(
            {
                "kind": "growing",
                "message": f"ends with a growing norm: {float(nu[-1 - k]):.3g} → {end:.3g} "
                f"over its last {k} samples",
            }
        )
    non_optimal = [s for s in hist.status if s != "optimal"]
    if non_optimal:
        kinds = ", ".join(sorted(set(non_optimal)))
        problems.append(
            {
                "kind": "non_optimal",
                "message": f"{len(non_optimal)} of its {len(hist.status)} MPC solves were "
                f"not optimal ({kinds})",
            }
        )
    if hist.fallbacks:
        problems.append(
            {
                "kind": "fallbacks",
                "message": f"{hist.fallbacks} MPC solves fell back from the fast path to the "
                "certified solver",
            }
        )
    low, high = scenario.x_bounds
    violation = hist.worst_violation(scenario.x_bounds)
    slack = float(np.max(hist.slack)) if hist.slack.size else 0.0
    if violation > slack + VIOLATION_TOLERANCE * (high - low):
        problems.append(
            {
                "kind": "violation",
                "message": f"the plant's x(ζ_c) leaves [{low:g}, {high:g}] by {violation:.3g}, "
                f"beyond the largest slack its MPC planned ({slack:.3g})",
            }
        )
    return problems


def all_problems(summary: dict) -> list[dict]:
    """The problems of every run of a :func:`~workbench.report.comparison`, by run name.

    The runs of ``summary["runs"]``, then the fair comparison's switching runs from the
    other start positions (``"switching from p"``).
    """
    p0 = summary["scenario"]["start_position"]
    named = [(name, r.get("problems", [])) for name, r in summary["runs"].items()]
    named += [
        (f"switching from {r['start']:g}", r.get("problems", []))
        for r in summary.get("fair") or []
        if r["start"] != p0
    ]
    return [{"run": name, **p} for name, problems in named for p in problems]
