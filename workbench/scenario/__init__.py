"""The study's inputs: the :class:`Scenario`, its TOML file and its command-line help (§III).

* :mod:`~workbench.scenario.definition` — :class:`Scenario`, :func:`paper_scenario`,
  and which fields feed which built object (:data:`IGNORED_BY`);
* :mod:`~workbench.scenario.ranges` — the documented range of every number, and the
  limit of the products of fields that feed the solvers;
* :mod:`~workbench.scenario.toml` — :func:`load_scenario` and :func:`scenario_from_dict`,
  a scenario read from a TOML file or a mapping;
* :mod:`~workbench.scenario.help` — each field's help text;
* :mod:`~workbench.scenario.plate` — :class:`PlateScenario`, a study on a rectangle with a
  gantry (issue 25), read by :func:`load_plate_scenario` from a file with
  ``domain = "rectangle"``.

It imports the constants of :mod:`workbench.mpc`, :mod:`workbench.loop`,
:mod:`workbench.plant`, :mod:`workbench.modal` and :mod:`workbench.core`.
"""

from workbench.scenario.definition import IGNORED_BY, SCORE_FIELDS, Scenario, paper_scenario
from workbench.scenario.help import FIELD_HELP
from workbench.scenario.plate import PlateScenario, load_plate_scenario
from workbench.scenario.toml import load_scenario, scenario_from_dict

__all__ = [
    "IGNORED_BY",
    "SCORE_FIELDS",
    "FIELD_HELP",
    "PlateScenario",
    "Scenario",
    "load_plate_scenario",
    "load_scenario",
    "paper_scenario",
    "scenario_from_dict",
]
