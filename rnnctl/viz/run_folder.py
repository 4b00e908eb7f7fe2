"""A run folder read back: metrics, trajectory, and the scenario copy that makes it replayable.

``rnnctl simulate`` writes ``metrics.json`` and ``trajectory.npz``; :func:`write_scenario_copy`
adds ``scenario.toml`` (the scenario file as run), so that ``rnnctl replay OUT_DIR`` can
rebuild the robot and the obstacle shapes without the original file.
"""

from __future__ import annotations

import json
import re
import tomllib
import zipfile
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from rnnctl.exceptions import RunFolderError
from rnnctl.robot.robot import Robot
from rnnctl.scenario import Scenario, load_scenario
from rnnctl.sim.simulator import Trajectory

#: The scenario copy in a run folder.
SCENARIO_FILE = "scenario.toml"
# Trajectory arrays that are empty when not measured (no pose task, no collision geometry).
OPTIONAL_ARRAYS = ("orientation_error", "geometry_clearance", "stopped", "clipped")


@dataclass
class RunFolder:
    """A run as read from its folder; has the attributes of a ``SimulationResult`` that figures use.

    Attributes:
        path: The folder.
        metrics: Contents of ``metrics.json``.
        trajectory: Contents of ``trajectory.npz``.
        scenario: Rebuilt from ``scenario.toml`` (duration and avoidance as run), or None.
        robot: The scenario's robot, or None.
    """

    path: Path
    metrics: dict
    trajectory: Trajectory
    scenario: Scenario | None = None
    robot: Robot | None = None


def robot_groups(robot: Robot) -> int:
    """Number of bodies (joints carrying critical spheres) of ``robot``: the log's body columns."""
    return len(set(robot.layout.ints[1:, 0].tolist()))


def _robot_line(text: str, robot: str) -> str:
    """``text`` with its top-level ``robot = "…"`` value replaced by ``robot``, or unchanged."""
    pattern = re.compile(r"""^(robot\s*=\s*)("[^"\n]*"|'[^'\n]*')""", re.MULTILINE)
    return pattern.sub(lambda m: m.group(1) + json.dumps(robot), text, count=1)


def write_scenario_copy(scenario: Scenario, folder: str | Path) -> Path | None:
    """Write the scenario file that ``scenario`` was read from as ``folder/scenario.toml``.

    A robot given as a path relative to the scenario file is rewritten as an absolute
    path, so that the copy loads the same robot from the run folder.

    Returns:
        The path written, or None if the scenario has no file (built in Python).
    """
    source = Path(scenario.source) if scenario.source else None
    if source is None or not source.is_file():
        return None
    text = source.read_text()
    beside = source.parent / scenario.robot
    if beside.is_file():
        absolute = str(beside.resolve())
        rewritten = _robot_line(text, absolute)
        if tomllib.loads(rewritten).get("robot") == absolute:
            text = rewritten
    out = Path(folder) / SCENARIO_FILE
    out.write_text(text)
    return out


def _read_metrics(folder: Path) -> dict:
    path = folder / "metrics.json"
    if not path.is_file():
        raise RunFolderError(folder, "not a run folder: no metrics.json (written by `rnnctl simulate`)")
    try:
        metrics = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise RunFolderError(path, f"cannot read it as JSON: {exc}") from exc
    if not isinstance(metrics, dict) or "scenario" not in metrics:
        raise RunFolderError(path, "is not the metrics of a run (no 'scenario' key)")
    return metrics


def _read_trajectory(folder: Path) -> Trajectory:
    path = folder / "trajectory.npz"
    if not path.is_file():
        raise RunFolderError(folder, "incomplete run folder: no trajectory.npz")
    names = [f.name for f in fields(Trajectory)]
    try:
        with np.load(path) as npz:
            missing = sorted(set(names) - set(npz.files) - set(OPTIONAL_ARRAYS))
            if missing:
                raise RunFolderError(path, f"lacks the arrays {', '.join(missing)}")
            arrays = {name: npz[name] if name in npz.files else np.zeros(0) for name in names}
    except (OSError, ValueError, zipfile.BadZipFile) as exc:
        raise RunFolderError(path, f"cannot read it as a NumPy .npz archive: {exc}") from exc
    ticks = len(arrays["t"])
    if ticks == 0 or any(
        len(a) != ticks and not (name in OPTIONAL_ARRAYS and len(a) == 0) for name, a in arrays.items()
    ):
        raise RunFolderError(path, "arrays of different lengths (or none): not a trajectory of one run")
    return Trajectory(**arrays)


def load_run(folder: str | Path, with_scenario: bool = True) -> RunFolder:
    """Read a run folder written by ``rnnctl simulate``.

    Args:
        folder: The run folder.
        with_scenario: Also rebuild the scenario and its robot from ``scenario.toml``.

    Raises:
        RunFolderError: Not a folder, a file missing or unreadable, or a trajectory that does
            not fit the scenario's robot.
        ScenarioError: ``scenario.toml`` is malformed.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise RunFolderError(folder, "no such folder")
    run = RunFolder(folder, _read_metrics(folder), _read_trajectory(folder))
    if not with_scenario:
        return run
    copy = folder / SCENARIO_FILE
    if not copy.is_file():
        raise RunFolderError(
            folder,
            f"no {SCENARIO_FILE} (runs written before the replay existed lack it): "
            "run `rnnctl simulate` again",
        )
    scenario = load_scenario(copy).with_overrides(
        duration=float(run.metrics.get("duration_s", 0.0)) or None,
        avoidance=run.metrics.get("avoidance"),
        self_collision=run.metrics.get("self_collision"),
    )
    robot = scenario.load_robot()
    traj = run.trajectory
    groups = robot_groups(robot)
    if traj.q.shape[1] != robot.nq or traj.body_clearance.shape[1] != groups:
        raise RunFolderError(
            folder,
            f"trajectory.npz (q of {traj.q.shape[1]} coordinates, {traj.body_clearance.shape[1]} bodies) does not "
            f"fit the robot {robot.name} of {SCENARIO_FILE} ({robot.nq} coordinates, {groups} bodies)",
        )
    run.scenario, run.robot = scenario, robot
    return run
