r"""Random scenes for the Table-1 sweep: seeded, per robot, colliding without avoidance.

:func:`generate_scene` draws, for a robot name and a seed (the same pair always gives the
same :class:`~rnnctl.scenario.Scenario`):

1. q0 uniformly inside the joint limits (``joint_margin`` from each limit); its task point
   x0 = f(q0) is the start of the path, so q0 is an exact IK solution at the path start.
2. A circle through x0 (radius and |ω| drawn from the spec's ranges, random sense, and in
   3-D a random plane). The no-avoidance closed loop with the default RNN then runs the
   whole scene: a scene whose path cannot be tracked within the joint and velocity
   limits (error above ``track_tolerance`` after ``steady_after``, or a stopped tick) is
   rejected — the reachability check is the controller itself.
3. One or two obstacles (points, spheres, cylinders as the spec allows; all static or,
   with probability ``moving_fraction``, all translating), each put where a critical point of the
   no-avoidance run passes at a random time: its clearance there is negative (for a
   robot whose critical points have radius 0, below ``contact``), so the path without
   avoidance collides. An obstacle is redrawn if the start is not clear (clearance at
   t = 0 below d + ``start_margin``), if it comes within d + ``path_margin`` of the task
   path x_d(t) (avoidance would be infeasible), or if at any time of the run it comes
   within d + ``immovable_margin`` of a part of the robot that cannot move
   (:func:`immovable_parts`: critical points whose Jacobian is identically zero, the
   first joint's origin — the planar arm's base point —, and the collision geometry fixed
   to the base, by coal on its convex hull). Every check samples the run every 10 ms.

A scene is a function of (robot, seed) alone: it is drawn and checked over the spec's
``duration`` (5 s, the horizon), and a shorter run only cuts it (:func:`cut`).

:data:`SPECS` holds the settings per robot; any other robot name gets :func:`spec_for`'s
3-D default, so new arms plug in by name (``load_robot(name)`` must know them).
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np

from rnnctl.exceptions import RnnctlError
from rnnctl.obstacles.cylinder import Cylinder
from rnnctl.obstacles.point_set import PointSet
from rnnctl.obstacles.sphere import Sphere
from rnnctl.qp.problem import ControlParameters
from rnnctl.qp.targets import Circle
from rnnctl.robot.loading import load_robot
from rnnctl.scenario import Scenario
from rnnctl.solvers.rnn import RNNSettings


class SceneGenerationError(RnnctlError):
    """No valid scene was found for a robot and seed within the attempt budget."""


@dataclass(frozen=True)
class SceneSpec:
    """How scenes are drawn for one robot (lengths in [m], times in [s], rates in [rad/s]).

    Attributes:
        safety_distance: d of the scenes' QP (11).
        radius, angular_speed: Ranges of the circle's radius and |ω|.
        kinds: Obstacle kinds drawn from (``points``, ``sphere``, ``cylinder``).
        size: Range of sphere and cylinder radii; cylinder heights are 2–5 × that.
        moving_fraction: Probability that a scene's obstacles translate (a dynamic scene).
        obstacle_speed: Range of a moving obstacle's speed [m/s].
        duration, control_dt, steady_after: Of the scene's run.
        joint_margin: Distance of q0 from the joint limits [rad].
        track_tolerance: Largest no-avoidance tracking error after ``steady_after``.
        start_margin, path_margin: Clearances demanded beyond d at t = 0 and from the path.
        immovable_margin: Clearance demanded beyond d, at every time, from the parts of the
            robot that cannot move (:func:`immovable_parts`).
        contact: Clearance below which a robot whose critical points have radius 0 touches.
        attempts: Scenes tried before :class:`SceneGenerationError`.
    """

    safety_distance: float = 0.05
    radius: tuple[float, float] = (0.05, 0.15)
    angular_speed: tuple[float, float] = (0.5, 1.0)
    kinds: tuple[str, ...] = ("points", "sphere", "cylinder")
    size: tuple[float, float] = (0.02, 0.06)
    moving_fraction: float = 1 / 3
    obstacle_speed: tuple[float, float] = (0.02, 0.08)
    duration: float = 5.0
    control_dt: float = 0.002
    steady_after: float = 0.5
    joint_margin: float = 0.2
    track_tolerance: float = 1e-3
    start_margin: float = 0.02
    path_margin: float = 0.1
    immovable_margin: float = 0.02
    contact: float = 0.0
    attempts: int = 60


#: The shipped robots' specs: planar4 as in the paper (d = 0.1 m, 2-D points; its critical
#: points have radius 0, so "collides" is read as passing within 2 cm), the 3-D arms with
#: d = 0.05 m as in the iiwa scenario.
SPECS = {
    "planar4": SceneSpec(safety_distance=0.1, kinds=("points",), contact=0.02),
    "iiwa14": SceneSpec(),
    "panda": SceneSpec(),
}


def spec_for(robot: str) -> SceneSpec:
    """The spec of a robot name (:data:`SPECS`, else the 3-D default)."""
    return SPECS.get(robot, SceneSpec())


@lru_cache(maxsize=16)
def cached_robot(name: str):
    """One loaded robot per process and name (loading parses the URDF)."""
    return load_robot(name)


@dataclass(frozen=True)
class ImmovableParts:
    """The parts of a robot that no joint velocity moves, in the task space.

    Attributes:
        names: One name per point (a critical point's, or ``base:<joint>``).
        points: Their positions, shape (k, m) [m] (m = the task-space dimension).
        radii: Their radii, shape (k,) [m].
        geometries: (name, coal geometry, placement ``pinocchio.SE3``) of the collision
            geometry fixed to the base, meshes as their convex hulls (3-D robots only).
    """

    names: tuple[str, ...]
    points: np.ndarray
    radii: np.ndarray
    geometries: tuple


@lru_cache(maxsize=16)
def immovable_parts(robot_name: str) -> ImmovableParts:
    """What of ``robot_name`` cannot move: critical points whose Jacobian is identically zero
    (zero at three random configurations, :func:`rnnctl.methods.pink_.moving_points`), the
    first joint's origin (fixed to the base whatever q: the planar arm's base point), and
    the collision geometry whose parent joint is the universe."""
    import coal

    from rnnctl.methods.pink_ import moving_points

    robot = cached_robot(robot_name)
    axes = list(robot.task_axes)
    kin = robot.kinematics(robot.home)
    moving = {cp.name for cp in moving_points(robot)}
    fixed = [i for i, cp in enumerate(robot.critical_points) if cp.name not in moving]
    names = [robot.critical_points[i].name for i in fixed]
    points = [kin.points[i] for i in fixed]
    radii = [float(robot.radii[i]) for i in fixed]
    robot.compute(robot.home)
    first = next(j for j in range(1, robot.model.njoints) if robot.model.joints[j].nv > 0)
    names.append(f"base:{robot.model.names[first]}")
    points.append(np.asarray(robot.data.oMi[first].translation)[axes])
    radii.append(0.0)
    geometries = []
    if robot.collision_model is not None and len(axes) == 3:
        for go in robot.collision_model.geometryObjects:
            if go.parentJoint != 0:
                continue
            geometry = go.geometry
            if isinstance(geometry, coal.BVHModelBase):
                geometry.buildConvexRepresentation(False)
                geometry = geometry.convex  # a lower bound of the mesh distance
            geometries.append((go.name, geometry, go.placement))
    return ImmovableParts(tuple(names), np.array(points, dtype=float), np.array(radii), tuple(geometries))


def _immovable_clearance(obstacle, parts: ImmovableParts, times: np.ndarray) -> float:
    """min over ``times`` of the clearance between ``obstacle`` and the immovable parts [m]."""
    import coal

    worst = np.inf
    if parts.points.size:
        worst = _min_clearance(obstacle, np.broadcast_to(parts.points, (times.size, *parts.points.shape)),
                               times, parts.radii)  # fmt: skip
    if parts.geometries:
        request, result = coal.DistanceRequest(), coal.DistanceResult()
        prims = obstacle.primitives()
        shapes = obstacle.coal_geometries()
        for t in times:
            centers = obstacle.reference_points(float(t))
            for j, shape in enumerate(shapes):
                where = obstacle.coal_placement(prims[j], centers[j])
                for _, geometry, at in parts.geometries:
                    result.clear()
                    worst = min(worst, coal.distance(geometry, at, shape, where, request, result))
    return worst


def cut(scene: Scenario, duration: float) -> Scenario:
    """``scene`` run for ``duration`` [s] instead of its whole horizon (the same scene, shorter).

    Raises:
        SceneGenerationError: ``duration`` is not in (0, the scene's horizon].
    """
    if not (0 < duration <= scene.duration):
        raise SceneGenerationError(
            f"a {scene.name} run must last (0, {scene.duration:g}] s (the horizon its scene was checked "
            f"over), got {duration!r}"
        )
    return scene if duration == scene.duration else replace(scene, duration=float(duration))


def scene_rng(robot: str, seed: int) -> np.random.Generator:
    """The random stream of (robot, seed): independent across robots for the same seed."""
    return np.random.default_rng([int(seed), zlib.crc32(robot.encode())])


def _unit(rng, m: int) -> np.ndarray:
    v = rng.normal(size=m)
    return v / np.linalg.norm(v)


def _circle(rng, x0: np.ndarray, spec: SceneSpec) -> Circle:
    r = rng.uniform(*spec.radius)
    omega = rng.uniform(*spec.angular_speed) * rng.choice([-1.0, 1.0])
    phase = rng.uniform(-np.pi, np.pi)
    if x0.shape[0] == 2:
        return Circle(x0 - r * np.array([np.cos(phase), np.sin(phase)]), r, omega, phase)
    u = _unit(rng, 3)
    v = np.cross(u, _unit(rng, 3))
    v /= np.linalg.norm(v)
    u = np.cross(v, np.cross(u, v))  # re-orthonormalise to round-off
    u /= np.linalg.norm(u)
    return Circle(x0 - r * (np.cos(phase) * u + np.sin(phase) * v), r, omega, phase, (u, v))


def _base(robot_name: str, seed: int, spec: SceneSpec, q0, target, obstacles=()) -> Scenario:
    kinds = sorted({type(o).__name__.lower() for o in obstacles})
    moving = any(np.any(o.primitives()[:, 4:7] != 0) for o in obstacles)
    return Scenario(
        name=f"{robot_name}-{seed:06d}",
        robot=robot_name,
        duration=spec.duration,
        control_dt=spec.control_dt,
        q0=np.asarray(q0, dtype=float),
        parameters=ControlParameters(safety_distance=spec.safety_distance),
        rnn=RNNSettings(),
        target=target,
        obstacles=tuple(obstacles),
        steady_after=spec.steady_after,
        description=f"random scene (rnnctl.sweep.scenes): seed {seed}, "
        f"{'moving' if moving else 'static'} {', '.join(kinds) or 'no obstacle'}",
    )


def _free_run(scenario: Scenario):
    """The no-avoidance closed loop of the default RNN (critical points per tick), or None."""
    from rnnctl.controller import Controller
    from rnnctl.sim.simulator import simulate

    robot = cached_robot(scenario.robot)
    problem = scenario.control_problem(robot)
    result = simulate(scenario, controller=Controller(problem, "rnn", scenario.control_dt), geometry=False)
    return result.trajectory, result.metrics


def _draw_obstacle(
    rng, kind: str, point: np.ndarray, r_i: float, spec: SceneSpec, t_hit: float, moving: bool
):
    """An obstacle of ``kind`` overlapping a sphere of radius ``r_i`` at ``point`` at ``t_hit``."""
    m = point.shape[0]
    velocity = _unit(rng, m) * rng.uniform(*spec.obstacle_speed) if moving else np.zeros(m)
    shift = -velocity * t_hit  # position at t = 0
    if kind == "points":
        reach = 0.8 * (r_i if r_i > 0 else spec.contact)
        first = point + _unit(rng, m) * rng.uniform(0, reach)
        extra = [first + _unit(rng, m) * rng.uniform(0.01, 0.05) for _ in range(rng.integers(0, 3))]
        return PointSet(np.array([first, *extra]) + shift, velocity if moving else None)
    R = rng.uniform(*spec.size)
    if kind == "sphere":
        center = point + _unit(rng, 3) * rng.uniform(0, 0.8 * (R + r_i))
        return Sphere(center + shift, R, velocity if moving else None)
    axis = _unit(rng, 3)
    side = np.cross(axis, _unit(rng, 3))
    side /= np.linalg.norm(side)
    center = point + side * rng.uniform(0, 0.8 * (R + r_i))
    return Cylinder(center + shift, R, rng.uniform(2, 5) * R, axis, velocity if moving else None)


def _min_clearance(obstacle, points: np.ndarray, times: np.ndarray, radii: np.ndarray) -> float:
    """min over the given ticks of |O A_i| − r_i (points shaped (ticks, k, m))."""
    worst = np.inf
    for pts, t in zip(points, times, strict=True):
        dist = obstacle.proximity(pts, float(t)).distance
        worst = min(worst, float(np.min(dist - radii[:, None])))
    return worst


def _place(rng, spec, robot, log, cps, movable, parts, xd, every, moving) -> object | None:
    """One obstacle that collides with the free run and passes the checks, or None."""
    ticks = log.t.shape[0]
    d = spec.safety_distance
    times = log.t[::every]
    for _ in range(60):
        k = int(rng.integers(int(0.2 * ticks), int(0.9 * ticks)))
        i = int(rng.choice(movable))
        kind = str(rng.choice(spec.kinds))
        ob = _draw_obstacle(rng, kind, cps[k, i], robot.radii[i], spec, float(log.t[k]), moving)
        if _min_clearance(ob, cps[:1], log.t[:1], robot.radii) < d + spec.start_margin:
            continue
        if _min_clearance(ob, cps[::every], times, robot.radii) >= spec.contact:
            continue
        if _min_clearance(ob, xd[::every, None, :], times, np.zeros(1)) < d + spec.path_margin:
            continue
        if _immovable_clearance(ob, parts, times) < d + spec.immovable_margin:
            continue
        return ob
    return None


def generate_scene(robot_name: str, seed: int, spec: SceneSpec | None = None) -> Scenario:
    """The scene of (``robot_name``, ``seed``) over the spec's horizon ``spec.duration``; see
    the module docstring for the recipe (:func:`cut` shortens it).

    Raises:
        SceneGenerationError: No valid scene within ``spec.attempts`` tries.
        RobotModelError: The robot name is unknown.
    """
    spec = spec or spec_for(robot_name)
    robot = cached_robot(robot_name)
    parts = immovable_parts(robot_name)
    rng = scene_rng(robot_name, seed)
    lo = np.where(robot.bounded, robot.q_min + spec.joint_margin, -np.pi)
    hi = np.where(robot.bounded, robot.q_max - spec.joint_margin, np.pi)
    moving = bool(rng.random() < spec.moving_fraction)  # drawn once: static scenes are rejected more often
    for _ in range(spec.attempts):
        theta0 = rng.uniform(lo, hi)
        x0 = robot.kinematics(robot.configuration(theta0)).x
        target = _circle(rng, x0, spec)
        free = _base(robot_name, seed, spec, theta0, target)
        free = replace(free, parameters=replace(free.parameters, avoidance=False))
        log, metrics = _free_run(free)
        if metrics.stopped_ticks or not metrics.tracking_error_steady_max_m < spec.track_tolerance:
            continue
        cps = robot.points_at(log.q)
        spread = np.ptp(cps, axis=0).max(axis=1)
        movable = np.flatnonzero(spread > 0.01)
        every = max(1, int(round(0.01 / spec.control_dt)))
        obstacles = []
        for _ in range(int(rng.integers(1, 3))):
            ob = _place(rng, spec, robot, log, cps, movable, parts, log.xd, every, moving)
            if ob is None:
                break
            obstacles.append(ob)
        if obstacles:
            return _base(robot_name, seed, spec, theta0, target, obstacles)
    raise SceneGenerationError(f"no valid {robot_name} scene for seed {seed} in {spec.attempts} attempts")
