"""Scenario files (TOML): robot, start, target path, obstacles and controller settings.

Every key is checked where the file is read: an unknown key, a wrong type or a bad value
raises :class:`~rnnctl.exceptions.ScenarioError` naming the file, the key, the value and
what was expected. See the README for the full list of keys; shipped scenarios live in
``rnnctl/scenarios/`` and are found by name.
"""

from __future__ import annotations

import importlib.resources
import tomllib
import unicodedata
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from rnnctl import budget
from rnnctl.exceptions import RnnctlError, ScenarioError, UnknownScenario
from rnnctl.obstacles.box import Box, Capsule
from rnnctl.obstacles.cylinder import Cylinder
from rnnctl.obstacles.mesh import ConvexMesh, load_vertices
from rnnctl.obstacles.obstacle import Obstacle
from rnnctl.obstacles.point_cloud import INFLUENCE, NEIGHBOURS, PointCloud
from rnnctl.obstacles.point_set import PointSet
from rnnctl.obstacles.sphere import Sphere
from rnnctl.qp.class_k import KINDS as CLASS_K_KINDS
from rnnctl.qp.class_k import ClassK
from rnnctl.qp.problem import ControlParameters, ControlProblem, Posture
from rnnctl.qp.targets import Circle, FixedPoint, Target
from rnnctl.qp.targets import Path as PathTarget
from rnnctl.reach.spec import ReachSpec, read_reach
from rnnctl.reader import REQUIRED as _REQUIRED
from rnnctl.reader import TableReader, is_finite
from rnnctl.robot.loading import load_robot
from rnnctl.robot.robot import Robot
from rnnctl.solvers.rnn import VARIANTS, RNNSettings
from rnnctl.solvers.spec import SolverSpec

#: Obstacle kinds: each reads its table and returns an Obstacle.
OBSTACLE_KINDS: dict[str, Callable[[TableReader], Obstacle]] = {}


def _margin(r: TableReader) -> float:
    """The optional ``margin`` [m] added to d for this obstacle (noise allowance)."""
    return r.number("margin", 0.0, "m", nonnegative=True)


def _points_obstacle(r: TableReader) -> Obstacle:
    points = r.matrix("points", (2, 3))
    velocity = r.vector("velocity", None, points.shape[1])
    return PointSet(points, velocity, _margin(r))


def _sphere_obstacle(r: TableReader) -> Obstacle:
    return Sphere(
        r.vector("center", _REQUIRED, 3),
        r.number("radius", _REQUIRED, positive=True),
        r.vector("velocity", None, 3),
        _margin(r),
    )


def _axis(r: TableReader) -> np.ndarray:
    axis = r.vector("axis", [0.0, 0.0, 1.0], 3)
    if not np.linalg.norm(axis) > 0:
        raise r.error("axis", f"expected a non-zero vector, got {axis.tolist()!r}")
    return axis


def _cylinder_obstacle(r: TableReader) -> Obstacle:
    center = r.vector("center", _REQUIRED, 3)
    radius = r.number("radius", _REQUIRED, positive=True)
    height = r.number("height", _REQUIRED, positive=True)
    return Cylinder(center, radius, height, _axis(r), r.vector("velocity", None, 3), _margin(r))


def _rotation(r: TableReader) -> np.ndarray | None:
    """The optional ``rotation``: 3 rows of a rotation matrix (frame → world)."""
    raw = r.raw("rotation", None)
    if raw is None:
        return None
    R = r.rows("rotation", raw, (3,), "rows of a rotation matrix", count=3)
    if np.abs(R.T @ R - np.eye(3)).max() > 1e-9 or np.linalg.det(R) < 0:
        raise r.error(
            "rotation", f"expected a rotation matrix (orthonormal rows, det +1, to 1e-9), got {raw!r}"
        )
    return R


def _box_obstacle(r: TableReader) -> Obstacle:
    center = r.vector("center", _REQUIRED, 3)
    half = r.vector("half_extents", _REQUIRED, 3, "m")
    if not np.all(half > 0):
        raise r.error("half_extents", f"expected 3 positive numbers [m], got {half.tolist()!r}")
    return Box(center, half, _rotation(r), r.vector("velocity", None, 3), _margin(r))


def _capsule_obstacle(r: TableReader) -> Obstacle:
    center = r.vector("center", _REQUIRED, 3)
    radius = r.number("radius", _REQUIRED, "m", positive=True)
    length = r.number("length", _REQUIRED, "m", nonnegative=True)
    return Capsule(center, radius, length, _axis(r), r.vector("velocity", None, 3), _margin(r))


def _file(r: TableReader) -> Path:
    """The ``file`` key: a path relative to the scenario file's folder, which must exist."""
    name = r.string("file")
    path = Path(name)
    if not path.is_absolute() and r.source:
        path = Path(r.source).parent / path
    try:
        exists = path.is_file()
    except (OSError, ValueError):  # a name the OS refuses (NUL, too long)
        exists = False
    if not exists:
        raise r.error("file", f"no such file: {str(path)!r} (a path relative to the scenario file)")
    return path


def _one_of(r: TableReader, inline: str) -> str:
    """Which of ``inline`` and ``file`` the table gives (exactly one)."""
    given = [k for k in (inline, "file") if r.has(k)]
    if len(given) != 1:
        raise r.error(inline, f"expected exactly one of {inline!r} and 'file', got {len(given)}")
    return given[0]


def _mesh_obstacle(r: TableReader) -> Obstacle:
    pose = {
        "center": r.vector("center", [0.0, 0.0, 0.0], 3),
        "rotation": _rotation(r),
        "velocity": r.vector("velocity", None, 3),
        "margin": _margin(r),
    }
    if _one_of(r, "vertices") == "file":
        path = _file(r)
        try:
            vertices = load_vertices(path, r.number("scale", 1.0, positive=True))
        except RnnctlError as exc:
            raise r.error("file", str(exc)) from exc
        key = "file"
    else:
        vertices, key = r.matrix("vertices", (3,), "vertices"), "vertices"
    try:
        return ConvexMesh(vertices, **pose)
    except RnnctlError as exc:
        raise r.error(key, str(exc)) from exc


def _cloud_obstacle(r: TableReader) -> Obstacle:
    if _one_of(r, "points") == "file":
        path = _file(r)
        if path.suffix != ".npy":
            raise r.error("file", f"expected a .npy file of (N, 3) points, got {str(path)!r}")
        try:
            points, key = np.load(path, allow_pickle=False), "file"
        except (OSError, ValueError, EOFError) as exc:
            raise r.error("file", f"cannot read {str(path)!r} as a .npy array: {exc}") from exc
    else:
        points, key = r.matrix("points", (3,)), "points"
    neighbours = r.integer("neighbours", NEIGHBOURS)
    influence = r.number("influence", INFLUENCE, "m", positive=True)
    velocity = r.vector("velocity", None, 3)
    try:
        return PointCloud(points, neighbours, influence, velocity, _margin(r))
    except RnnctlError as exc:
        raise r.error(key, str(exc)) from exc


OBSTACLE_KINDS["points"] = _points_obstacle
OBSTACLE_KINDS["sphere"] = _sphere_obstacle
OBSTACLE_KINDS["cylinder"] = _cylinder_obstacle
OBSTACLE_KINDS["box"] = _box_obstacle
OBSTACLE_KINDS["capsule"] = _capsule_obstacle
OBSTACLE_KINDS["mesh"] = _mesh_obstacle
OBSTACLE_KINDS["cloud"] = _cloud_obstacle


@dataclass(frozen=True)
class Scenario:
    """A closed-loop experiment, as read from a scenario file.

    Attributes:
        name: Scenario name.
        robot: Robot name or path of a robot specification.
        duration: Simulated time in [s].
        control_dt: Control period in [s].
        q0: Initial joint angles in [rad].
        parameters: QP (11) parameters.
        rnn: RNN settings.
        target: Desired path.
        obstacles: Obstacles.
        steady_after: Time after which tracking counts as steady, in [s].
        source: File the scenario came from.
        description: One line about the scenario.
        rnn_overrides: The ``[controller]`` RNN keys the file sets.
        task: ``"position"`` (the robot's task axes) or ``"pose"`` (6-D; the target has an
            orientation).
        posture: Optional posture objective (``[posture]``).
        reach: Optional reach (``[reach]``: goal tolerances, time limit, guide; :mod:`rnnctl.reach`).
    """

    name: str
    robot: str
    duration: float
    control_dt: float
    q0: np.ndarray
    parameters: ControlParameters
    rnn: RNNSettings
    target: Target
    obstacles: tuple[Obstacle, ...] = field(default_factory=tuple)
    steady_after: float = 10.0
    source: str = ""
    description: str = ""
    rnn_overrides: dict = field(default_factory=dict)
    task: str = "position"
    posture: Posture | None = None
    reach: ReachSpec | None = None

    def __post_init__(self) -> None:
        """Refuse a run shorter than one control period (it would be a single tick)."""
        if not self.duration >= self.control_dt:
            raise ScenarioError(
                self.source,
                f"duration {self.duration:g} s is shorter than control_dt {self.control_dt:g} s "
                "(the run would be a single tick)",
                "duration",
            )

    def ticks(self, control_dt: float | None = None) -> int:
        """Number of ticks of a run: duration / Δt + 1 (t = 0 … duration)."""
        return budget.tick_count(self.duration, control_dt or self.control_dt)

    def solver_spec(self, solver=None, settings: str = "high") -> SolverSpec:
        """The solver to run: ``solver`` (a name or a spec) with this scenario's RNN settings.

        With ``solver=None`` the scenario's own: ``rnn-paper`` if its ``[controller]``
        ``variant`` is ``paper``, else ``rnn``.
        """
        if isinstance(solver, SolverSpec):
            return solver
        default = "rnn-paper" if self.rnn.variant == "paper" else "rnn"
        return SolverSpec(solver or default, settings, dict(self.rnn_overrides))

    def with_overrides(
        self, duration: float | None = None, avoidance: bool | None = None, control_dt: float | None = None
    ) -> Scenario:
        """A copy with a different duration, control period, and/or no obstacle rows."""
        s = self
        if duration is not None:
            if not (is_finite(duration) and duration > 0):
                raise ScenarioError(
                    self.source, f"duration must be a positive number [s], got {duration!r}", "duration"
                )
            s = replace(s, duration=float(duration))
        if control_dt is not None:
            if not (is_finite(control_dt) and control_dt > 0):
                raise ScenarioError(
                    self.source, f"control_dt must be positive [s], got {control_dt!r}", "control_dt"
                )
            s = replace(s, control_dt=float(control_dt))
        if s.control_dt > s.duration:
            raise ScenarioError(
                self.source, f"control_dt {s.control_dt} s exceeds the duration {s.duration} s", "duration"
            )
        if avoidance is not None:
            s = replace(s, parameters=replace(s.parameters, avoidance=avoidance))
        return s

    def load_robot(self) -> Robot:
        """The scenario's robot, with q0, the target and the obstacles checked against it.

        Raises:
            ScenarioError: The robot cannot be loaded (key ``robot``), or q0, the target or
                an obstacle does not fit it (keys ``q0``, ``target``, ``obstacles[i]``).
        """
        base = Path(self.source).parent if self.source and Path(self.source).is_file() else None
        name = self.robot
        if base is not None and (base / name).is_file():
            name = str(base / name)
        try:
            robot = load_robot(name)
        except (RnnctlError, OSError, UnicodeDecodeError) as exc:
            raise ScenarioError(self.source, str(exc), "robot") from exc
        self._check_fits(robot)
        return robot

    def _check_fits(self, robot: Robot) -> None:
        if self.q0.shape not in ((robot.n,), (robot.nq,)):
            raise ScenarioError(
                self.source, f"expected {robot.n} joint angles for {robot.name}, got {self.q0.tolist()}", "q0"
            )
        if self.task == "pose" and robot.task_axes != (0, 1, 2):
            raise ScenarioError(
                self.source,
                f"a pose task needs a 3-D robot; {robot.name} has task axes {list(robot.task_axes)}",
                "task.kind",
            )
        if self.target.dim != robot.m:
            raise ScenarioError(
                self.source,
                f"the target has {self.target.dim} coordinates but {robot.name}'s task space has {robot.m}",
                "target",
            )
        for i, ob in enumerate(self.obstacles):
            if ob.dim != robot.m:
                raise ScenarioError(
                    self.source,
                    f"the obstacle has {ob.dim} coordinates but {robot.name}'s task space has {robot.m}",
                    f"obstacles[{i}]",
                )
        if self.posture is not None:
            for key in ("weights", "configuration"):
                value = getattr(self.posture, key)
                size = np.size(value) if value is not None else 0
                if size > 1 and size != robot.n:
                    raise ScenarioError(
                        self.source,
                        f"expected 1 or {robot.n} numbers for {robot.name} ({robot.n} joint velocities), "
                        f"got {np.asarray(value).tolist()}"
                        if key == "weights"
                        else f"expected {robot.n} joint angles for {robot.name}, "
                        f"got {np.asarray(value).tolist()}",
                        f"posture.{key}",
                    )

    def control_problem(self, robot: Robot | None = None) -> ControlProblem:
        """The QP (11) builder of this scenario.

        Raises:
            ScenarioError: As :meth:`load_robot`, or the QP cannot be built.
            RunTooLarge: The file raises ``substeps`` and ticks × substeps exceeds
                :data:`rnnctl.budget.MAX_RUN_SUBSTEPS` (with the default substeps, the
                simulator's trajectory-log budget is the tighter bound).
        """
        if robot is None:
            robot = self.load_robot()
        else:
            self._check_fits(robot)
        try:
            posture = self.posture
            if self.reach is not None:  # a guided reach steers the posture along its path
                posture = self.reach.posture(posture, robot.n, robot.joint_angles(robot.configuration(self.q0)))
            problem = ControlProblem(
                robot, self.obstacles, self.target, self.parameters, task=self.task, posture=posture
            )
        except RnnctlError as exc:
            raise ScenarioError(self.source, str(exc)) from exc
        if "substeps" in self.rnn_overrides:
            budget.check_work(self.ticks(), self.rnn_overrides["substeps"], self.source)
        return problem


def _class_k(r: TableReader) -> ClassK:
    kind = r.string("kind", "linear", tuple(CLASS_K_KINDS))
    gain = r.number("gain", 200.0, positive=True)
    slope = r.number("slope", 1.0, positive=True)
    r.finish()
    return ClassK.of_kind(kind, gain, slope)


#: ``[target]`` kinds.
TARGET_KINDS = ("circle", "point", "path")
#: ``[task]`` kinds.
TASK_KINDS = ("position", "pose")


def _target(r: TableReader, task: str) -> Target:
    """``[target]``: a circle, a fixed point or a waypoint path, with R_d for a pose task."""
    kind = r.string("kind", "circle", TARGET_KINDS)
    orientation = _orientation(r)
    if task == "pose" and orientation is None:
        raise ScenarioError(
            r.source, 'a pose task ([task] kind = "pose") needs the target\'s rpy or orientation', "target"
        )
    try:
        if kind == "point":
            t = FixedPoint(r.vector("point", _REQUIRED, (2, 3)), orientation)
        elif kind == "path":
            t = _path(r, orientation)
        else:
            center = r.vector("center", _REQUIRED, (2, 3))
            t = Circle(
                center,
                r.number("radius", _REQUIRED, positive=True),
                r.number("angular_velocity", _REQUIRED),
                r.number("phase", 0.0),
                _axes(r, len(center)),
                orientation,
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
    times = r.vector("times", _REQUIRED, unit="s")
    if times.shape != (waypoints.shape[0],):
        raise r.error(
            "times", f"expected {waypoints.shape[0]} times (one per waypoint) [s], got {times.tolist()!r}"
        )
    if not np.all(np.diff(times) > 0):
        raise r.error("times", f"expected strictly increasing times [s], got {times.tolist()!r}")
    interpolation = r.string("interpolation", "linear", ("linear", "cubic"))
    return PathTarget(waypoints, times, interpolation, orientation)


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
        return rpy_matrix(r.vector("rpy", _REQUIRED, 3, unit="rad"))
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


def _task(r: TableReader) -> str:
    """``[task]``: ``kind = "position"`` (default) or ``"pose"``."""
    kind = r.string("kind", "position", TASK_KINDS)
    r.finish()
    return kind


def _posture(r: TableReader) -> Posture | None:
    """``[posture]``: ``weights`` (number or n numbers), ``configuration`` (n angles), ``gain``."""
    if not r.table:
        return None
    raw = r.raw("weights", 1.0)
    if isinstance(raw, (list, tuple)):
        weights = r.vector("weights", _REQUIRED)
        if not (weights.size and np.all(weights > 0)):
            raise r.error("weights", f"expected positive numbers, got {weights.tolist()!r}")
        weights = tuple(weights.tolist())
    else:
        weights = r.number("weights", 1.0, positive=True)
    configuration = r.vector("configuration", None, unit="rad")
    gain = r.number("gain", 1.0, "1/s", positive=True)
    r.finish()
    return Posture(weights, None if configuration is None else tuple(configuration.tolist()), gain)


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


def _name(r: TableReader, default: str) -> str:
    name = r.string("name", default)
    if not name.strip() or any(unicodedata.category(c)[0] == "C" for c in name):
        raise r.error("name", f"expected a non-empty name without control characters, got {name!r}")
    return name


def parse_scenario(data: Mapping[str, Any], source: str) -> Scenario:
    """Build a :class:`Scenario` from a parsed TOML document."""
    r = TableReader(source, data, ScenarioError)
    name = _name(r, Path(source).stem or "scenario")
    description = r.string("description", "")
    robot = r.string("robot", "planar4")
    duration = r.number("duration", 20.0, positive=True)
    control_dt = r.number("control_dt", 0.001, positive=True)
    if control_dt > duration:
        raise r.error("control_dt", f"control_dt {control_dt} exceeds duration {duration}")
    q0 = r.vector("q0", _REQUIRED)
    steady_after = r.number("steady_after", 10.0, nonnegative=True)

    c = r.sub("controller")
    class_k = _class_k(c.sub("class_k"))
    params = ControlParameters(
        gain=c.number("gain", 8.0, positive=True),
        joint_limit_gain=c.number("joint_limit_gain", 8.0, positive=True),
        safety_distance=c.number("safety_distance", 0.1, nonnegative=True),
        class_k=class_k,
    )
    variant = c.string("variant", "newton", VARIANTS)
    overrides = {
        key: value
        for key, value in (
            ("epsilon", c.number("epsilon", None, positive=True)),
            ("substeps", c.integer("substeps", None, maximum=budget.MAX_SUBSTEPS)),
            ("tolerance", c.number("tolerance", None, nonnegative=True)),
            ("tracking_leak", c.number("tracking_leak", None, nonnegative=True)),
            ("safety_leak", c.number("safety_leak", None, nonnegative=True)),
            ("implicit_scale", c.number("implicit_scale", None, nonnegative=True)),
            ("infeasibility_tolerance", c.number("infeasibility_tolerance", None, nonnegative=True)),
        )
        if value is not None
    }
    try:
        rnn = replace(RNNSettings() if variant == "newton" else RNNSettings.paper(), **overrides)
    except RnnctlError as exc:
        raise c.error("", str(exc)) from exc
    c.finish()

    task = _task(r.sub("task"))
    target = _target(r.sub("target"), task)
    posture = _posture(r.sub("posture"))
    reach, duration = read_reach(r, target, duration)

    obstacles: list[Obstacle] = []
    for i, o in enumerate(r.tables("obstacles")):
        kind = o.string("kind", "points", tuple(OBSTACLE_KINDS))
        try:
            obstacles.append(OBSTACLE_KINDS[kind](o))
        except ScenarioError:
            raise
        except RnnctlError as exc:
            raise ScenarioError(source, str(exc), f"obstacles[{i}]") from exc
        o.finish()
    r.finish()
    return Scenario(
        name,
        robot,
        duration,
        control_dt,
        q0,
        params,
        rnn,
        target,
        tuple(obstacles),
        steady_after,
        source,
        description,
        overrides,
        task,
        posture,
        reach,
    )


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
