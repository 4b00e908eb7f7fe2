"""Scenes as scenario files: :func:`write_scene` writes what ``rnnctl simulate`` reads.

The scenario writer (:mod:`rnnctl.scenario.writer`) writes every target and obstacle kind
its reader reads (each kind its own table), floats in their shortest round-trip form, so a
scene read back with :func:`rnnctl.scenario.load_scenario` is the same scene, bit for bit.
"""

from __future__ import annotations

from pathlib import Path

from rnnctl.scenario import Scenario, scenario_to_toml, write_scenario

__all__ = ["scenario_to_toml", "write_scene"]


def write_scene(scenario: Scenario, path: str | Path) -> Path:
    """Write the scenario file of ``scenario`` to ``path`` atomically; return the path."""
    return write_scenario(scenario, path)
