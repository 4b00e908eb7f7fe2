r"""Which joint configurations the guide may pass through: the controller's own margins.

A configuration θ is *valid* for planning when

1. every critical point's sphere keeps the clearance the QP rows (8) keep,
   |O_j A_i| − r_i ≥ d + m_j + ``slack`` for every obstacle primitive j (the same compiled
   distance, :func:`~rnnctl.obstacles.proximity.proximity`, the same d and obstacle margins
   m_j; ``slack`` leaves the controller room to track), and
2. the robot's collision geometry is free of itself (coal through Pinocchio's
   ``computeCollisions``) on the link pairs :func:`self_collision_pairs` allows.

The spheres contain the moving links' collision meshes (generated points, README "Generated
critical points"), so (1) also keeps the meshes ≥ d + slack from the obstacles; the geometry
fixed to the base does not move and is checked once per scene
(:meth:`StateChecker.base_clearance`). Pinocchio runs on the checker's own ``Data``: planning
between control ticks does not disturb the controller's kinematics.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import coal
import numpy as np
import pinocchio as pin
from numba import njit

from rnnctl.exceptions import RnnctlError
from rnnctl.obstacles.obstacle import Obstacle
from rnnctl.obstacles.proximity import BOX, CAPSULE, CYLINDER, MARGIN_COLUMN, POINT, SPHERE, proximity
from rnnctl.robot.kinematics import PinocchioViews
from rnnctl.robot.robot import Robot


@njit(cache=True)
def frame_placements(oMi, frames_i, frames_f, pos, rot):
    """Positions of every frame of a :class:`~rnnctl.robot.kinematics.FrameLayout` (f, 3) [m]
    and the orientation of frame 0 (the task frame), from Pinocchio's joint placements."""
    for k in range(frames_i.shape[0]):
        M = oMi[frames_i[k, 0]]
        for r in range(3):
            s = M[9 + r]
            for c in range(3):
                s += M[3 * c + r] * frames_f[k, 9 + c]
            pos[k, r] = s
    M = oMi[frames_i[0, 0]]
    for r in range(3):
        for c in range(3):
            s = 0.0
            for p in range(3):
                s += M[3 * p + r] * frames_f[0, 3 * c + p]
            rot[r, c] = s


@njit(cache=True)
def sphere_margin(points, radii, prims, t, safety):
    """min over (i, j) of |O_j A_i| − r_i − d − m_j [m] (+inf without obstacles).

    Args:
        points: Critical points A_i, shape (a, 3) [m].
        radii: r_i, shape (a,) [m].
        prims: Obstacle primitives (B, WIDTH) (:mod:`rnnctl.obstacles.proximity`).
        t: Time [s] (moving primitives are where they are at t).
        safety: d [m].
    """
    best = np.inf
    for i in range(points.shape[0]):
        px, py, pz = points[i, 0], points[i, 1], points[i, 2]
        for j in range(prims.shape[0]):
            dist = proximity(prims[j], px, py, pz, t)[0]
            m = dist - radii[i] - safety - prims[j, MARGIN_COLUMN]
            if m < best:
                best = m
    return best


def robot_srdf(name: str) -> str | None:
    """The SRDF a robot name's specification gives (shipped spec, catalogue arm or spec path), or None."""
    import tomllib
    from pathlib import Path

    from rnnctl.robot.catalog import ARMS, catalog_table
    from rnnctl.robot.loading import models_dir, shipped_robots
    from rnnctl.robot.spec import parse_spec

    path = Path(name)
    try:
        if name in shipped_robots() or path.suffix == ".toml":
            file = models_dir() / f"{name}.toml" if name in shipped_robots() else path
            table, base = tomllib.loads(file.read_text()), file.parent
            spec = parse_spec({"name": file.stem, **table}, str(file), base)
        elif name in ARMS:
            spec = parse_spec(catalog_table(name), name)
        else:
            return None
    except (OSError, ValueError, RnnctlError):
        return None
    return None if spec.srdf is None else str(spec.srdf)


@njit(cache=True)
def spheres_clear(points, radii, prims, bounds, t, safety, slack):
    """Whether every pair keeps |O_j A_i| − r_i − d − m_j ≥ ``slack`` (see :func:`sphere_margin`).

    ``bounds`` [m] is each primitive's bounding radius about its centre (:func:`bounding_radii`):
    a pair whose centre distance minus that bound already clears is not computed.
    """
    for j in range(prims.shape[0]):
        dt = t - prims[j, 7]
        cx, cy, cz = (
            prims[j, 1] + prims[j, 4] * dt,
            prims[j, 2] + prims[j, 5] * dt,
            prims[j, 3] + prims[j, 6] * dt,
        )
        need = safety + prims[j, MARGIN_COLUMN] + slack
        for i in range(points.shape[0]):
            px, py, pz = points[i, 0], points[i, 1], points[i, 2]
            dx, dy, dz = px - cx, py - cy, pz - cz
            if np.sqrt(dx * dx + dy * dy + dz * dz) - bounds[j] - radii[i] >= need:
                continue
            if proximity(prims[j], px, py, pz, t)[0] - radii[i] < need:
                return False
    return True


@njit(cache=True)
def near_pairs(oMi, joints, centers, radii, pairs, out):
    """Indices of the geometry pairs whose bounding balls overlap; their count.

    Args:
        oMi: Joint placements (njoints, 12) (:class:`~rnnctl.robot.kinematics.PinocchioViews`).
        joints: Parent joint of each geometry object, shape (g,).
        centers: Each geometry's bounding-ball centre in its joint's frame, shape (g, 3) [m].
        radii: Each ball's radius, shape (g,) [m].
        pairs: The checked pairs, shape (p, 2).
        out: Output, the indices of the overlapping pairs, shape (p,).
    """
    world = np.empty((joints.shape[0], 3))
    for g in range(joints.shape[0]):
        M = oMi[joints[g]]
        for r in range(3):
            world[g, r] = (
                M[9 + r] + M[r] * centers[g, 0] + M[3 + r] * centers[g, 1] + M[6 + r] * centers[g, 2]
            )
    count = 0
    for k in range(pairs.shape[0]):
        a, b = pairs[k, 0], pairs[k, 1]
        dx, dy, dz = world[a, 0] - world[b, 0], world[a, 1] - world[b, 1], world[a, 2] - world[b, 2]
        reach = radii[a] + radii[b]
        if dx * dx + dy * dy + dz * dz <= reach * reach:
            out[count] = k
            count += 1
    return count


def geometry_balls(gm: pin.GeometryModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A ball around each collision geometry: (parent joints (g,), centres in the joints' frames
    (g, 3) [m], radii (g,) [m]), from coal's local bounding boxes."""
    joints = np.array([go.parentJoint for go in gm.geometryObjects], dtype=np.int64)
    centers, radii = np.zeros((gm.ngeoms, 3)), np.zeros(gm.ngeoms)
    for g, go in enumerate(gm.geometryObjects):
        go.geometry.computeLocalAABB()
        centers[g] = go.placement.act(np.asarray(go.geometry.aabb_center))
        radii[g] = go.geometry.aabb_radius
    return joints, centers, radii


@njit(cache=True)
def obstacle_bounds(oMi, joints, centers, radii, prims, t, out):
    """Per primitive, a lower bound [m] on its distance to the robot's collision geometry:
    min over geometries of (distance from the ball's centre to the primitive) − ball radius."""
    for j in range(prims.shape[0]):
        out[j] = np.inf
    for g in range(joints.shape[0]):
        M = oMi[joints[g]]
        x = M[9] + M[0] * centers[g, 0] + M[3] * centers[g, 1] + M[6] * centers[g, 2]
        y = M[10] + M[1] * centers[g, 0] + M[4] * centers[g, 1] + M[7] * centers[g, 2]
        z = M[11] + M[2] * centers[g, 0] + M[5] * centers[g, 1] + M[8] * centers[g, 2]
        for j in range(prims.shape[0]):
            b = proximity(prims[j], x, y, z, t)[0] - radii[g]
            if b < out[j]:
                out[j] = b


def bounding_radii(prims: np.ndarray) -> np.ndarray:
    """Radius of a ball about each primitive's centre that holds it [m] (inf: not bounded here)."""
    out = np.full(prims.shape[0], np.inf)
    for j, p in enumerate(prims):
        kind = int(p[0])
        if kind == POINT:
            out[j] = 0.0
        elif kind == SPHERE:
            out[j] = p[8]
        elif kind == CYLINDER:
            out[j] = np.hypot(p[8], p[9])
        elif kind == CAPSULE:
            out[j] = p[8] + p[9]
        elif kind == BOX:
            out[j] = np.linalg.norm(p[13:16])
    return out


def self_collision_pairs(robot: Robot, srdf: str | None = None) -> list[tuple[int, int]]:
    """Pairs of collision-geometry objects checked for self-collision while planning.

    If ``rnnctl.robot.pairs`` (the whole-body issue's pair list) is installed, its
    ``default_pairs(robot)`` decides by link; otherwise every pair of geometries on different
    joints where at least one moves, except geometries on adjacent joints (a joint and its
    parent), the SRDF's ``disable_collisions`` if one is given, and pairs already in contact
    at the robot's home configuration (the rule of MoveIt's setup assistant: such pairs are
    touching by design, e.g. a link and the fixed housing around it).
    """
    gm, model = robot.collision_model, robot.model
    objects = list(gm.geometryObjects)
    try:
        from rnnctl.robot.pairs import default_pairs  # noqa: PLC0415 - optional, newer code

        allowed = default_pairs(robot)
        links = [model.frames[go.parentFrame].name for go in objects]
        return [
            (i, j)
            for i in range(len(objects))
            for j in range(i + 1, len(objects))
            if (objects[i].parentJoint or objects[j].parentJoint)
            and objects[i].parentJoint != objects[j].parentJoint
            and allowed.allowed(links[i], links[j])
        ]
    except ImportError:
        pass
    parents = model.parents
    pairs = []
    for i in range(len(objects)):
        for j in range(i + 1, len(objects)):
            a, b = objects[i].parentJoint, objects[j].parentJoint
            if a == b or (a == 0 and b == 0) or parents[a] == b or parents[b] == a:
                continue
            pairs.append((i, j))
    probe = pin.GeometryModel()
    for go in objects:
        probe.addGeometryObject(go)
    for i, j in pairs:
        probe.addCollisionPair(pin.CollisionPair(i, j))
    if srdf is not None:
        pin.removeCollisionPairs(model, probe, srdf)
    data, gdata = model.createData(), pin.GeometryData(probe)
    pin.computeCollisions(model, data, probe, gdata, robot.home, False)
    return [
        (p.first, p.second)
        for k, p in enumerate(probe.collisionPairs)
        if not gdata.collisionResults[k].isCollision()
    ]


class StateChecker:
    """Validity of joint configurations for the planner (see the module docstring).

    Args:
        robot: The robot (with collision geometry for the self-collision test).
        obstacles: The obstacles, as the controller has them.
        safety_distance: d of QP (11) [m].
        slack: Extra clearance asked of the plan beyond d [m].
        srdf: Optional SRDF whose ``disable_collisions`` apply to the self-collision test.
    """

    def __init__(
        self,
        robot: Robot,
        obstacles: Sequence[Obstacle],
        safety_distance: float,
        slack: float = 0.01,
        srdf: str | None = None,
    ):
        self.robot, self.safety_distance, self.slack = robot, float(safety_distance), float(slack)
        self.model = robot.model
        self.data = robot.model.createData()
        self.views = PinocchioViews(self.model, self.data)
        self.layout = robot.layout
        self.pos, self.rot = np.zeros((robot.a + 1, 3)), np.zeros((3, 3))
        self._bounded = robot.bounded
        self._plain = bool(robot.bounded.all()) and robot.nq == robot.n
        self._qb, self._qc = robot.q_index[robot.bounded], robot.q_index[~robot.bounded]
        self.radii = np.ascontiguousarray(robot.radii, dtype=float)
        self.obstacles = list(obstacles)
        self.set_obstacles(
            np.concatenate([o.primitives() for o in obstacles]) if obstacles else np.zeros((0, 26))
        )
        self.geometry = None
        if robot.collision_model is not None and robot.collision_model.ngeoms:
            gm = pin.GeometryModel()
            for go in robot.collision_model.geometryObjects:
                gm.addGeometryObject(go)
            for i, j in self_collision_pairs(robot, srdf):
                gm.addCollisionPair(pin.CollisionPair(i, j))
            self.geometry = gm
            self.geometry_data = pin.GeometryData(gm)
            for request in self.geometry_data.collisionRequests:
                # coal's cached GJK guess made 0.2 % of iiwa cylinder-pair verdicts depend on the
                # previous call (checked on 1,000 random configurations); no cache: none do.
                request.gjk_initial_guess = coal.GJKInitialGuess.DefaultGuess
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", DeprecationWarning)
                    request.enable_cached_gjk_guess = False
            # Bounding balls of the geometries in their joints' frames: only pairs whose balls
            # overlap go to coal.
            self._joints, self._centers, self._balls = geometry_balls(gm)
            self._pairs = np.array([[p.first, p.second] for p in gm.collisionPairs], dtype=np.int64).reshape(
                -1, 2
            )
            self._near = np.zeros(len(self._pairs), dtype=np.int64)
        self.checks = 0

    def set_obstacles(self, prims: np.ndarray, t: float = 0.0) -> None:
        """Plan against these primitives (a copy), as they are at time ``t`` [s]."""
        self.prims = np.ascontiguousarray(np.array(prims, dtype=float))
        self.bounds = bounding_radii(self.prims)
        self.t = float(t)

    def forward(self, q: np.ndarray) -> None:
        """Joint placements at ``q`` (nq,); then ``pos`` holds the task frame (row 0) and the
        critical points, ``rot`` the task frame's orientation."""
        pin.forwardKinematics(self.model, self.data, q)
        self.views.refresh()
        frame_placements(self.views.oMi, self.layout.ints, self.layout.floats, self.pos, self.rot)

    def configuration(self, theta: np.ndarray) -> np.ndarray:
        """q (nq,) of joint angles θ (n,) [rad] (continuous joints as cos, sin), unchecked."""
        if self._plain:
            return np.asarray(theta, dtype=float)
        q = np.empty(self.model.nq)
        q[self._qb] = theta[self._bounded]
        free = theta[~self._bounded]
        q[self._qc], q[self._qc + 1] = np.cos(free), np.sin(free)
        return q

    def points(self, q: np.ndarray) -> np.ndarray:
        """The critical points at configuration ``q`` (nq,), shape (a, 3) [m] (a copy)."""
        self.forward(q)
        return self.pos[1:].copy()

    def margin(self, q: np.ndarray) -> float:
        """min over spheres and obstacles of clearance − d − m_j [m] at ``q`` (nq,)."""
        self.forward(q)
        return float(sphere_margin(self.pos[1:], self.radii, self.prims, self.t, self.safety_distance))

    def self_collision(self, q: np.ndarray, placed: bool = False) -> bool:
        """Whether the collision geometry touches itself at ``q`` (on the checked pairs).

        Args:
            placed: :meth:`forward` already ran at ``q``.
        """
        if self.geometry is None:
            return False
        if not placed:
            self.forward(q)
        count = near_pairs(self.views.oMi, self._joints, self._centers, self._balls, self._pairs, self._near)
        if not count:
            return False
        gm, gd = self.geometry, self.geometry_data
        pin.updateGeometryPlacements(self.model, self.data, gm, gd)
        return any(pin.computeCollision(gm, gd, int(k)) for k in self._near[:count])

    def valid(self, q: np.ndarray) -> bool:
        """Condition (1) and (2) of the module docstring at ``q`` (nq,)."""
        self.checks += 1
        self.forward(q)
        clear = spheres_clear(
            self.pos[1:], self.radii, self.prims, self.bounds, self.t, self.safety_distance, self.slack
        )
        return clear and not self.self_collision(q, placed=True)

    def base_clearance(self) -> float:
        """:func:`base_clearance` of this checker's robot and obstacles [m]."""
        return base_clearance(self.robot, self.obstacles)


def base_clearance(robot: Robot, obstacles: Sequence[Obstacle]) -> float:
    """Distance [m] between the robot's geometry fixed to the base and the obstacles at t = 0
    (coal; inf if there is none). The base does not move: one check per scene stands for
    every configuration."""
    gm = robot.collision_model
    fixed = [go for go in gm.geometryObjects if go.parentJoint == 0] if gm is not None else []
    best = np.inf
    request = coal.DistanceRequest()
    for ob in obstacles:
        for prim, g in zip(ob.primitives(), ob.coal_geometries(), strict=True):
            M = ob.coal_placement(prim, prim[1:4])
            for go in fixed:  # parent joint 0: the placement is the world placement
                result = coal.DistanceResult()
                best = min(best, coal.distance(go.geometry, go.placement, g, M, request, result))
    return float(best)
