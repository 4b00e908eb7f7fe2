"""Scenario files (TOML): robot, start, target path, obstacles and controller settings.

Three jobs, one module each: :mod:`~rnnctl.scenario.model` (the :class:`Scenario` and its
robot-fit checks), :mod:`~rnnctl.scenario.reader` and :mod:`~rnnctl.scenario.writer` side
by side (read → write → read gives the same scenario), :mod:`~rnnctl.scenario.lookup`
(shipped scenarios by name). See the README for the keys.
"""

from rnnctl.scenario.lookup import load_scenario, scenarios_dir, shipped_scenarios
from rnnctl.scenario.model import Scenario
from rnnctl.scenario.reader import TARGET_KINDS, TASK_KINDS, parse_scenario, rpy_matrix
from rnnctl.scenario.writer import scenario_document, scenario_to_toml, write_scenario

__all__ = [
    "TARGET_KINDS",
    "TASK_KINDS",
    "Scenario",
    "load_scenario",
    "parse_scenario",
    "rpy_matrix",
    "scenario_document",
    "scenario_to_toml",
    "scenarios_dir",
    "shipped_scenarios",
    "write_scenario",
]
