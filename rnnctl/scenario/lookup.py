"""Finding a scenario: the files shipped in ``rnnctl/scenarios/`` by name, or a file by path."""

from __future__ import annotations

import importlib.resources
import tomllib
from pathlib import Path

from rnnctl.exceptions import ScenarioError, UnknownScenario
from rnnctl.scenario.model import Scenario
from rnnctl.scenario.reader import parse_scenario


def scenarios_dir() -> Path:
    """Folder of the scenario files shipped with rnnctl."""
    return Path(str(importlib.resources.files("rnnctl.scenarios")))


def shipped_scenarios() -> dict[str, Path]:
    """Shipped scenarios by name (the ``name`` key of each file)."""
    out = {}
    for path in sorted(scenarios_dir().glob("*.toml")):
        try:
            name = tomllib.loads(path.read_text()).get("name", path.stem)
        except tomllib.TOMLDecodeError:
            name = path.stem
        out[str(name)] = path
    return out


def load_scenario(name_or_path: str | Path) -> Scenario:
    """A shipped scenario by name, or a scenario file by path.

    Raises:
        UnknownScenario: Neither a shipped name nor an existing file.
        ScenarioError: The file is not valid TOML or holds a bad key or value.
    """
    shipped = shipped_scenarios()
    key = str(name_or_path)
    path = shipped.get(key)
    if path is None:
        path = Path(name_or_path)
        if not path.is_file():
            raise UnknownScenario(key, shipped)
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(str(path), f"not valid TOML: {exc}") from exc
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(str(path), f"cannot read the file: {exc}") from exc
    return parse_scenario(data, str(path))
