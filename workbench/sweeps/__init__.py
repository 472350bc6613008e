"""Parameter sweeps of the study: a grid of scenarios on Dask, rows in parquet.

* :mod:`~workbench.sweeps.runner` — :func:`sweep`, the plan, the row store;
* :mod:`~workbench.sweeps.worker` — one task on a worker, with its cache of built objects;
* :mod:`~workbench.sweeps.plate` — a plate study built from its
  :class:`~workbench.scenario.plate.PlateScenario`, :func:`sweep_plate` (in this
  process) and the task that ``sweep`` with a plate scenario runs on its workers.

It imports :mod:`workbench.policy` and the subpackages below it.
"""

from workbench.sweeps.plate import sweep_plate
from workbench.sweeps.runner import COLUMNS, benefit_of_moving, check_grid, plan, sweep

__all__ = ["COLUMNS", "benefit_of_moving", "check_grid", "plan", "sweep", "sweep_plate"]
