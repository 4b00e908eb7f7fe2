"""The scenario-file reader: a parsed TOML document → :class:`~rnnctl.scenario.model.Scenario`.

Every key is checked where the file is read: an unknown key, a wrong type or a bad value
raises :class:`~rnnctl.exceptions.ScenarioError` naming the file, the key, the value and
what was expected. Defaults are the model's (:func:`~rnnctl.reader.field_default` of the
dataclasses, a constructor's own for the targets), never written here again. Each table
has one reader below and one writer in :mod:`rnnctl.scenario.writer`, in the same order;
the ``[[obstacles]]`` tables are read by their kind (:meth:`rnnctl.obstacles.Obstacle.from_table`).
"""

from __future__ import annotations

import unicodedata
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from rnnctl import budget
from rnnctl.exceptions import RnnctlError, ScenarioError
from rnnctl.obstacles import DEFAULT_KIND, kinds
from rnnctl.obstacles.obstacle import Obstacle
from rnnctl.qp.bodies import SelfCollision
from rnnctl.qp.class_k import KINDS as CLASS_K_KINDS
from rnnctl.qp.class_k import ClassK
from rnnctl.qp.problem import ControlParameters, Posture
from rnnctl.qp.targets import Circle, FixedPoint, Target
from rnnctl.qp.targets import Path as PathTarget
from rnnctl.reach.spec import read_reach
from rnnctl.reader import REQUIRED, TableReader, field_default
from rnnctl.scenario.model import Scenario
from rnnctl.solvers.rnn import VARIANTS, RNNSettings

#: ``[target]`` kinds (the first is the default).
TARGET_KINDS = ("circle", "point", "path")
#: ``[task]`` kinds (the first is the default).
TASK_KINDS = ("position", "pose")
#: ``[controller]`` keys that override the RNN variant's settings (:class:`RNNSettings` fields).
RNN_KEYS = (
    "epsilon",
    "substeps",
    "tolerance",
    "tracking_leak",
    "safety_leak",
    "implicit_scale",
    "infeasibility_tolerance",
)


def parse_scenario(data: Mapping[str, Any], source: str) -> Scenario:
    """Build a :class:`Scenario` from a parsed TOML document (``source``: its file, for messages)."""
    r = TableReader(source, data, ScenarioError)
    fields = _top(r, source)
    fields.update(_controller(r.sub("controller")))
    fields["task"] = _task(r.sub("task"))
    fields["target"] = _target(r.sub("target"), fields["task"])
    fields["posture"] = _posture(r.sub("posture"))
    fields["reach"], fields["duration"] = read_reach(r, fields["target"], fields["duration"])
    fields["self_collision"] = _self_collision(r.sub("self_collision"))
    fields["obstacles"] = tuple(_obstacle(o, i) for i, o in enumerate(r.tables("obstacles")))
    r.finish()
    return Scenario(source=source, **fields)


def _default(name: str) -> Any:
    return field_default(Scenario, name)


def _top(r: TableReader, source: str) -> dict:
    """The top-level keys: name, description, robot, duration, control_dt, q0, steady_after."""
    duration = r.number("duration", _default("duration"), positive=True)
    control_dt = r.number("control_dt", _default("control_dt"))
    try:
        control_dt = budget.check_control_dt(control_dt)
    except RnnctlError as exc:
        raise r.error("control_dt", str(exc)) from exc
    if control_dt > duration:
        raise r.error("control_dt", f"control_dt {control_dt} exceeds duration {duration}")
    return {
        "name": _name(r, Path(source).stem or "scenario"),
        "description": r.string("description", _default("description")),
        "robot": r.string("robot", _default("robot")),
        "duration": duration,
        "control_dt": control_dt,
        "q0": r.vector("q0", REQUIRED),
        "steady_after": r.number("steady_after", _default("steady_after"), nonnegative=True),
    }


def _name(r: TableReader, default: str) -> str:
    name = r.string("name", default)
    if not name.strip() or any(unicodedata.category(c)[0] == "C" for c in name):
        raise r.error("name", f"expected a non-empty name without control characters, got {name!r}")
    return name


def _controller(c: TableReader) -> dict:
    """``[controller]``: QP (11)'s k, α, d, g, and the RNN variant with its overrides."""
    params = ControlParameters(
        gain=c.number("gain", field_default(ControlParameters, "gain"), positive=True),
        joint_limit_gain=c.number(
            "joint_limit_gain", field_default(ControlParameters, "joint_limit_gain"), positive=True
        ),
        safety_distance=c.number(
            "safety_distance", field_default(ControlParameters, "safety_distance"), nonnegative=True
        ),
        class_k=_class_k(c.sub("class_k")),
        activation_distance=c.number(
            "activation_distance", field_default(ControlParameters, "activation_distance"), positive=True
        ),
        row_budget=c.integer("row_budget", field_default(ControlParameters, "row_budget"), maximum=100_000),
    )
    variant = c.string("variant", field_default(RNNSettings, "variant"), VARIANTS)
    overrides = {}
    for key in RNN_KEYS:
        if key == "substeps":
            value = c.integer(key, None, maximum=budget.MAX_SUBSTEPS)
        else:
            value = c.number(key, None, positive=key == "epsilon", nonnegative=key != "epsilon")
        if value is not None:
            overrides[key] = value
    base = RNNSettings() if variant == "newton" else RNNSettings.paper()
    try:
        rnn = replace(base, **overrides)
    except RnnctlError as exc:
        raise c.error("", str(exc)) from exc
    c.finish()
    return {"parameters": params, "rnn": rnn, "rnn_overrides": overrides}


def _class_k(r: TableReader) -> ClassK:
    default = field_default(ControlParameters, "class_k")
    kind = r.string("kind", default.kind, tuple(CLASS_K_KINDS))
    gain = r.number("gain", default.gain, positive=True)
    slope = r.number("slope", default.slope, positive=True)
    r.finish()
    return ClassK.of_kind(kind, gain, slope)


def _task(r: TableReader) -> str:
    """``[task]``: ``kind = "position"`` (default) or ``"pose"``."""
    kind = r.string("kind", _default("task"), TASK_KINDS)
    r.finish()
    return kind


def _given(r: TableReader, **values) -> dict:
    """The keyword arguments the file gives (None: absent, the constructor's default holds)."""
    return {k: v for k, v in values.items() if v is not None}


def _target(r: TableReader, task: str) -> Target:
    """``[target]``: a circle, a fixed point or a waypoint path, with R_d for a pose task."""
    kind = r.string("kind", TARGET_KINDS[0], TARGET_KINDS)
    orientation = _orientation(r)
    if task == "pose" and orientation is None:
        raise ScenarioError(
            r.source, 'a pose task ([task] kind = "pose") needs the target\'s rpy or orientation', "target"
        )
    try:
        if kind == "point":
            t = FixedPoint(r.vector("point", REQUIRED, (2, 3)), orientation)
        elif kind == "path":
            t = _path(r, orientation)
        else:
            center = r.vector("center", REQUIRED, (2, 3))
            t = Circle(
                center,
                r.number("radius", REQUIRED, positive=True),
                r.number("angular_velocity", REQUIRED),
                orientation=orientation,
                **_given(r, phase=r.number("phase", None), axes=_axes(r, len(center))),
            )
    except ScenarioError:
        raise
    except RnnctlError as exc:
        raise ScenarioError(r.source, str(exc), r.prefix.rstrip(".")) from exc
    if orientation is not None and t.dim != 3:
        raise r.error("rpy" if "rpy" in r.table else "orientation", "an orientation needs a 3-D target")
    r.finish()
    return t


def _path(r: TableReader, orientation: np.ndarray | None) -> PathTarget:
    """``kind = "path"``: ``waypoints`` (K+1 points), ``times`` (K+1, increasing), ``interpolation``."""
    waypoints = r.matrix("waypoints", (2, 3), "waypoints")
    if waypoints.shape[0] < 2:
        raise r.error("waypoints", f"expected at least 2 waypoints, got {waypoints.tolist()!r}")
    times = r.vector("times", REQUIRED, unit="s")
    if times.shape != (waypoints.shape[0],):
        raise r.error(
            "times", f"expected {waypoints.shape[0]} times (one per waypoint) [s], got {times.tolist()!r}"
        )
    if not np.all(np.diff(times) > 0):
        raise r.error("times", f"expected strictly increasing times [s], got {times.tolist()!r}")
    interpolation = r.string("interpolation", None, ("linear", "cubic"))
    return PathTarget(waypoints, times, orientation=orientation, **_given(r, interpolation=interpolation))


def rpy_matrix(rpy) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll): the URDF (and ``pinocchio.rpy.rpyToMatrix``) convention."""
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def _orientation(r: TableReader) -> np.ndarray | None:
    """R_d from ``rpy`` = [roll, pitch, yaw] [rad] or ``orientation`` (3 × 3, rows), or None."""
    has_rpy, has_matrix = r.has("rpy"), r.has("orientation")
    if has_rpy and has_matrix:
        raise r.error("orientation", "expected either rpy or orientation, not both")
    if has_rpy:
        return rpy_matrix(r.vector("rpy", REQUIRED, 3, unit="rad"))
    if not has_matrix:
        return None
    R = r.rows("orientation", r.raw("orientation"), (3,), "rows of a rotation matrix", count=3)
    if np.abs(R.T @ R - np.eye(3)).max() > 1e-6 or np.linalg.det(R) < 0:
        raise r.error(
            "orientation",
            f"expected a rotation matrix (orthonormal to 1e-6, determinant +1), got {R.tolist()!r}",
        )
    # Re-orthonormalise (SVD) so that 6-decimal files pass the targets' 1e-9 check.
    u, _, vt = np.linalg.svd(R)
    return u @ vt


def _axes(r: TableReader, dim: int) -> np.ndarray | None:
    """The optional ``axes`` (u, v) of a circle: two orthonormal vectors of ``dim`` numbers."""
    raw = r.raw("axes", None)
    if raw is None:
        return None
    u, v = r.rows("axes", raw, (dim,), "vectors [u, v]", count=2)
    tol = 1e-9
    if abs(np.linalg.norm(u) - 1) > tol or abs(np.linalg.norm(v) - 1) > tol or abs(u @ v) > tol:
        raise r.error(
            "axes",
            f"expected two orthonormal vectors (unit length and u·v = 0, to {tol:g}), got {raw!r}",
        )
    return np.array([u, v])


def _posture(r: TableReader) -> Posture | None:
    """``[posture]``: ``weights`` (number or n numbers), ``configuration`` (n angles), ``gain``."""
    if not r.table:
        return None
    raw = r.raw("weights", field_default(Posture, "weights"))
    if isinstance(raw, (list, tuple)):
        weights = r.vector("weights", REQUIRED)
        if not (weights.size and np.all(weights > 0)):
            raise r.error("weights", f"expected positive numbers, got {weights.tolist()!r}")
        weights = tuple(weights.tolist())
    else:
        weights = r.number("weights", field_default(Posture, "weights"), positive=True)
    configuration = r.vector("configuration", None, unit="rad")
    gain = r.number("gain", field_default(Posture, "gain"), "1/s", positive=True)
    r.finish()
    return Posture(weights, None if configuration is None else tuple(configuration.tolist()), gain)


def _self_collision(r: TableReader) -> SelfCollision:
    """``[self_collision]``: ``enabled`` (the rows are built where the robot has link pairs to
    check), ``margin`` [m], below 1 m."""
    enabled = r.boolean("enabled", field_default(SelfCollision, "enabled"))
    margin = r.number("margin", field_default(SelfCollision, "margin"), nonnegative=True)
    if margin >= 1.0:
        raise r.error("margin", f"expected a margin below 1 m, got {margin!r}")
    r.finish()
    return SelfCollision(enabled, margin)


def _obstacle(o: TableReader, i: int) -> Obstacle:
    """One ``[[obstacles]]`` table, read by its kind's :meth:`~rnnctl.obstacles.Obstacle.from_table`."""
    registered = kinds()
    kind = o.string("kind", DEFAULT_KIND, tuple(registered))
    try:
        obstacle = registered[kind].from_table(o)
    except ScenarioError:
        raise
    except RnnctlError as exc:
        raise ScenarioError(o.source, str(exc), f"obstacles[{i}]") from exc
    o.finish()
    return obstacle
