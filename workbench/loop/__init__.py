"""The closed loop, the observer and output feedback (the paper's future work).

* :mod:`~workbench.loop.run` — the closed loop of an MPC and a plant, :class:`History`;
* :mod:`~workbench.loop.observer` — point sensors and a modal Kalman filter;
* :mod:`~workbench.loop.output_feedback` — the MPC fed by the observer, with backed-off
  bounds, and the spillover study.

It imports :mod:`workbench.plant`, :mod:`workbench.modal` and :mod:`workbench.core`.
"""

from workbench.loop.observer import Observer, build_observer, gramian_scan
from workbench.loop.output_feedback import (
    DEFAULT_BACKOFF,
    DisturbedModalPlant,
    OutputFeedback,
    backed_off_bounds,
    innovations,
    spillover_study,
)
from workbench.loop.run import History, closed_loop, simulate_fixed

__all__ = [
    "DEFAULT_BACKOFF",
    "DisturbedModalPlant",
    "History",
    "Observer",
    "OutputFeedback",
    "backed_off_bounds",
    "build_observer",
    "closed_loop",
    "gramian_scan",
    "innovations",
    "simulate_fixed",
    "spillover_study",
]
