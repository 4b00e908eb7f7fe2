"""A run folder, written and read back in one place: ``metrics.json``, ``trajectory.npz``,
``scenario.toml`` (the scenario file as run, which makes the folder replayable).

A run folder is staged beside its target and swapped in whole
(:class:`rnnctl.atomic.StagedFolder`): a failed, interrupted or killed run leaves the
previous folder as it was, and a run never mixes with an earlier run's files. An existing
folder is replaced only if it is an rnnctl run folder (:func:`is_run_folder`).

The figures of a run are drawn by :mod:`rnnctl.viz` (above this layer) into the staged
folder: :func:`write_run_files` takes them as ``extras``
(:func:`rnnctl.viz.figures.write_figures`), so nothing here imports the viewers, and
``rnnctl replay`` and ``rnnctl.viz.compare`` read folders back with :func:`load_run`.
"""

from __future__ import annotations

import json
import math
import re
import tomllib
import zipfile
from collections.abc import Callable
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from rnnctl.atomic import StagedFolder, atomic_write
from rnnctl.exceptions import RunFolderError
from rnnctl.robot.robot import Robot
from rnnctl.scenario import Scenario, load_scenario
from rnnctl.sim.simulator import Trajectory

#: The file whose presence marks a complete run folder; written last.
METRICS_FILE = "metrics.json"
TRAJECTORY_FILE = "trajectory.npz"
#: The scenario copy in a run folder.
SCENARIO_FILE = "scenario.toml"
# Trajectory arrays that are empty when not measured (no pose task, no collision geometry).
OPTIONAL_ARRAYS = ("orientation_error", "geometry_clearance", "stopped", "clipped")
#: What draws a run's extra files (its figures) into a folder: ``extras(result, folder)``.
Extras = Callable[[object, Path], object]


def _jsonable(value):
    """``value`` with numpy scalars as Python numbers and non-finite floats as ``None``.

    JSON has no inf or NaN: a value that is undefined (no steady window) or infinite (the
    clearance of a run without obstacles) is written as ``null``.
    """
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, np.generic):
        return _jsonable(value.item())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def metrics_json(metrics: dict) -> str:
    """The text of ``metrics.json`` (strict JSON: no NaN or Infinity tokens)."""
    return json.dumps(_jsonable(metrics), indent=2, allow_nan=False) + "\n"


def is_run_folder(path: str | Path) -> bool:
    """Whether ``path`` holds an rnnctl run: a ``metrics.json`` object naming scenario and solver."""
    f = Path(path) / METRICS_FILE
    try:
        if not f.is_file() or f.stat().st_size > 1 << 20:
            return False
        data = json.loads(f.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return isinstance(data, dict) and "scenario" in data and "solver" in data


def open_run_folder(out_dir: str | Path) -> StagedFolder:
    """Check ``out_dir`` and create the staging folder a run is written into.

    Call this before the simulation, so a bad ``out_dir`` fails before any work is done;
    write with :func:`write_run_files` into ``stage.path``, then ``stage.commit()`` (or
    use the stage as a context manager).

    Raises:
        OutputError: ``out_dir`` is a file, a non-empty folder that is not a run folder,
            or its parent cannot be created or written.
    """
    return StagedFolder(out_dir, replaceable=is_run_folder, what="an rnnctl run folder (no metrics.json)")


def write_run_files(result, folder: str | Path, extras: Extras | None = None) -> list[str]:
    """Write ``result``'s files into ``folder`` (a staging folder); return their names.

    ``extras(result, folder)`` (the figures: :func:`rnnctl.viz.figures.write_figures`) runs
    before ``metrics.json``, which is written last.
    """
    folder = Path(folder)
    np.savez_compressed(folder / TRAJECTORY_FILE, **result.trajectory.arrays())
    write_scenario_copy(result.scenario, folder)  # a replayable folder: read back by `rnnctl replay`
    if extras is not None:
        extras(result, folder)
    atomic_write(folder / METRICS_FILE, metrics_json(result.metrics.to_dict()))
    return sorted(p.name for p in folder.iterdir())


def write_run(result, out_dir: str | Path, extras: Extras | None = None) -> list[Path]:
    """Write ``result`` into ``out_dir``, replacing a previous run there whole.

    Returns:
        The files written, inside ``out_dir``.

    Raises:
        OutputError: ``out_dir`` cannot be written or must not be replaced.
    """
    with open_run_folder(out_dir) as stage:
        names = write_run_files(result, stage.path, extras)
    return [Path(out_dir) / n for n in names]


# -- reading a run folder back -------------------------------------------------------------------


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
    return atomic_write(Path(folder) / SCENARIO_FILE, text)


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
            f"trajectory.npz (q of {traj.q.shape[1]} coordinates, "
            f"{traj.body_clearance.shape[1]} bodies) does not "
            f"fit the robot {robot.name} of {SCENARIO_FILE} ({robot.nq} coordinates, {groups} bodies)",
        )
    run.scenario, run.robot = scenario, robot
    return run
