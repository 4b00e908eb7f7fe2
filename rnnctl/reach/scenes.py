r"""Seeded reaching problems among cuboids: the five scene kinds of NEO's benchmark.

:func:`generate_problem` draws, for a robot name and a seed (the same pair always gives the
same scene; the kind is ``KINDS[seed % 5]``):

1. **A scene** of :class:`~rnnctl.obstacles.Box` cuboids in front of the robot's shoulder
   (the origin of its second joint), turned about the vertical by a drawn yaw, every size
   and placement drawn from the ranges below:

   - ``shelves``: a bookshelf (sides, back, 3–5 boards, sometimes a divider) with books;
   - ``counter``: a kitchen counter (top, base cabinets, back splash) with upper cabinets
     over it and canisters on it;
   - ``industrial-a``: a work table (top, legs) with fixtures, under a gantry beam on posts;
   - ``industrial-b``: a machine enclosure with a window (a vise inside) beside a conveyor;
   - ``tunnel``: a rectangular tunnel open towards the robot, with a block inside;

   plus loose cuboids around it (the scene has ``cuboids`` boxes in all, drawn per seed),
   none within d + ``base_clearance`` of the robot's fixed base (coal).
2. **A goal**: a point drawn in one of the scene's goal regions (inside a compartment, over
   the counter under the cabinets, between the fixtures, inside the machine or the tunnel)
   with the region's approach direction (into the shelf, top-down, …, rolled at random about
   it); IK from random seeds (:func:`~rnnctl.planning.ik.solve_ik`) gives a configuration
   whose spheres keep d + ``slack`` from every cuboid and whose geometry is free of itself
   (coal); the goal is that configuration's tool pose.
3. **A start**: another such configuration, its tool in another region (or in the free
   space before the scene), at least ``min_travel`` from the goal.
4. **Solvable**: OMPL finds a path from the start to the goal configuration within
   ``solve_time`` (so every problem has a collision-free answer; the guide at run time is
   given the goal pose only, not this configuration).

The problem is a :class:`~rnnctl.scenario.Scenario` with a pose task, the goal as its
``point`` target and a ``[reach]`` spec (guide ``none``; the benchmark sets it per method).
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass, field, replace
from functools import lru_cache

import numpy as np

from rnnctl.exceptions import RnnctlError
from rnnctl.obstacles.box import Box
from rnnctl.planning.ik import Goal, random_seeds, solve_ik
from rnnctl.planning.validity import StateChecker, base_clearance, robot_srdf
from rnnctl.qp.problem import ControlParameters
from rnnctl.qp.targets import FixedPoint
from rnnctl.reach.spec import ReachSpec
from rnnctl.scenario import Scenario
from rnnctl.solvers.rnn import RNNSettings

#: The scene kinds, in seed order.
KINDS = ("shelves", "counter", "industrial-a", "industrial-b", "tunnel")
#: Panel thickness of shelves, walls and cabinets [m].
PANEL = 0.02
#: Spheres on the links of the last HAND joints are the hand's: openings (compartments,
#: windows, the tunnel) are sized from the largest of them, r: 2r + 0.1 … 2r + 0.28 [m].
HAND = 3


class ProblemGenerationError(RnnctlError):
    """No valid problem was found for a robot and seed within the attempt budget."""


@dataclass(frozen=True)
class ReachSceneSpec:
    """How reaching problems are drawn for one robot (lengths [m], times [s], angles [rad]).

    Attributes:
        safety_distance: d of QP (11).
        control_dt: Control period of the runs.
        reach: Tolerances and time limit of the reach (its guide is set per method).
        yaw: Range of the scene's turn about the vertical through the shoulder.
        front: Range of the distance from the shoulder to the scene's front.
        cuboids: Range of the number of cuboids in a scene.
        slack: Sphere clearance beyond d of start and goal configurations.
        base_clearance: Clearance beyond d of every cuboid from the fixed base (coal).
        min_travel: Least distance between the start and goal tool positions.
        solve_time: OMPL's budget for the solvability check.
        attempts: Problems tried before :class:`ProblemGenerationError`.
        approach_axis: The axis of the task frame that points where the tool goes (0 x, 1 y,
            2 z): z for the Panda's TCP and the iiwa's flange, x for the PR2's gripper frame.
    """

    safety_distance: float = 0.01
    control_dt: float = 0.002
    reach: ReachSpec = field(default_factory=ReachSpec)
    yaw: tuple[float, float] = (-0.5, 0.5)
    front: tuple[float, float] = (0.35, 0.5)
    cuboids: tuple[int, int] = (12, 30)
    slack: float = 0.02
    base_clearance: float = 0.02
    min_travel: float = 0.25
    solve_time: float = 5.0
    attempts: int = 40
    approach_axis: int = 2


#: Per robot: the PR2's right arm sits right of the torso (its scenes turn towards its side,
#: and start beyond the base's front edge, 0.33 m ahead of the torso).
SPECS = {
    "pr2-right-arm": ReachSceneSpec(yaw=(-0.6, 0.2), front=(0.42, 0.55), approach_axis=0),
}


def spec_for(robot: str) -> ReachSceneSpec:
    """The spec of a robot name (:data:`SPECS`, else the default)."""
    return SPECS.get(robot, ReachSceneSpec())


@dataclass
class Region:
    """Where a goal or start tool position is drawn: a box in the scene frame, an approach.

    Attributes:
        low, high: Corners (u, v, z) [m] (u forward from the shoulder, v left, z up).
        approach: Tool z axis in the scene frame (unit), or None (any orientation).
        name: For descriptions.
    """

    low: np.ndarray
    high: np.ndarray
    approach: np.ndarray | None
    name: str


class Frame:
    """The scene frame: origin under the shoulder on the floor, turned by ``yaw`` about z."""

    def __init__(self, shoulder: np.ndarray, yaw: float):
        self.origin = np.array([shoulder[0], shoulder[1], 0.0])
        c, s = np.cos(yaw), np.sin(yaw)
        self.R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    def point(self, p) -> np.ndarray:
        return self.origin + self.R @ np.asarray(p, dtype=float)

    def box(self, low, high) -> Box:
        """The cuboid between scene-frame corners ``low`` and ``high``."""
        low, high = np.asarray(low, dtype=float), np.asarray(high, dtype=float)
        return Box(self.point(0.5 * (low + high)), 0.5 * np.abs(high - low), self.R)


def _u(rng, lo, hi) -> float:
    return float(rng.uniform(lo, hi))


# -- the five kinds: each returns (boxes as (low, high) pairs in the scene frame, regions) --------


def _shelves(rng, h, front, r):
    depth, width = _u(rng, 0.28, 0.38), _u(rng, 0.7, 1.1)
    vc = _u(rng, -0.15, 0.15)
    heights = [_u(rng, 2 * r + 0.1, 2 * r + 0.2) for _ in range(int(rng.integers(2, 5)))]
    bottom = max(0.0, h - _u(rng, 0.3, 0.55))
    boards = bottom + np.concatenate([[0.0], np.cumsum(heights)])
    u0, u1, v0, v1 = front, front + depth, vc - width / 2, vc + width / 2
    top = boards[-1]
    cub = [
        ((u0, v0 - PANEL, bottom), (u1, v0, top + PANEL)),
        ((u0, v1, bottom), (u1, v1 + PANEL, top + PANEL)),
    ]
    cub.append(((u1, v0 - PANEL, bottom), (u1 + PANEL, v1 + PANEL, top + PANEL)))
    cub += [((u0, v0, z), (u1, v1, z + PANEL)) for z in boards]
    divider = rng.random() < 0.5
    if divider:
        vd = vc + _u(rng, -0.1, 0.1)
        cub.append(((u0 + 0.05, vd - PANEL / 2, boards[0]), (u1, vd + PANEL / 2, boards[-1])))
    regions = []
    for k in range(len(heights)):
        z0, z1 = boards[k] + PANEL, boards[k + 1]
        for _ in range(int(rng.integers(0, 3))):  # books at the back of the compartment
            w, hb = _u(rng, 0.03, 0.08), _u(rng, 0.12, min(0.22, z1 - z0 - 0.04))
            vb = _u(rng, v0 + 0.05, v1 - 0.05)
            cub.append(((u1 - _u(rng, 0.1, 0.16), vb - w / 2, z0), (u1, vb + w / 2, z0 + hb)))
        regions.append(
            Region(
                np.array([u0 + 0.02, v0 + 0.12, z0 + 0.1]),
                np.array([u0 + depth * 0.45, v1 - 0.12, max(z0 + 0.1, z1 - 0.1)]),
                np.array([1.0, 0.0, 0.0]),
                f"compartment {k}",
            )
        )
    return cub, regions


def _counter(rng, h, front, r):
    zc = max(0.08, h - _u(rng, 0.05, 0.3))
    depth, width = _u(rng, 0.45, 0.6), _u(rng, 1.0, 1.4)
    vc = _u(rng, -0.15, 0.15)
    u0, u1, v0, v1 = front, front + depth, vc - width / 2, vc + width / 2
    cub = [((u0, v0, zc - 0.04), (u1, v1, zc))]  # the top
    if zc > 0.12:
        cub.append(((u0 + 0.06, v0, 0.0), (u1, v1, zc - 0.04)))  # base cabinets
    cub.append(((u1, v0, zc), (u1 + PANEL, v1, zc + 0.9)))  # back splash
    zu = zc + _u(rng, 2 * r + 0.22, 2 * r + 0.34)
    cab_depth = _u(rng, 0.28, 0.35)
    edges = np.sort(np.concatenate([[v0, v1], rng.uniform(v0 + 0.2, v1 - 0.2, int(rng.integers(1, 3)))]))
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        cub.append(((u1 - cab_depth, a + 0.005, zu), (u1, b - 0.005, zu + _u(rng, 0.3, 0.45))))
    for _ in range(int(rng.integers(2, 7))):  # canisters
        w, hc = _u(rng, 0.05, 0.11), _u(rng, 0.08, 0.22)
        uc, vv = _u(rng, u1 - 0.2, u1 - w), _u(rng, v0 + 0.1, v1 - 0.1)
        cub.append(((uc - w / 2, vv - w / 2, zc), (uc + w / 2, vv + w / 2, zc + hc)))
    regions = [
        Region(np.array([u0 + 0.05, v0 + 0.15, zc + 0.12]), np.array([u1 - 0.22, v1 - 0.15, zc + 0.22]),
               np.array([0.0, 0.0, -1.0]), "over the counter"),
        Region(np.array([u0 + 0.05, v0 + 0.15, zc + 0.12]), np.array([u1 - 0.3, v1 - 0.15, zu - 0.12]),
               np.array([1.0, 0.0, 0.0]), "under the cabinets"),
    ]  # fmt: skip
    return cub, regions


def _industrial_a(rng, h, front, r):
    zt = max(0.1, h - _u(rng, 0.1, 0.35))
    depth, width = _u(rng, 0.55, 0.8), _u(rng, 0.8, 1.2)
    vc = _u(rng, -0.2, 0.2)
    u0, u1, v0, v1 = front, front + depth, vc - width / 2, vc + width / 2
    cub = [((u0, v0, zt - 0.04), (u1, v1, zt))]
    leg = 0.05
    for uu in (u0 + 0.03, u1 - 0.03 - leg):
        for vv in (v0 + 0.03, v1 - 0.03 - leg):
            cub.append(((uu, vv, 0.0), (uu + leg, vv + leg, zt - 0.04)))
    zb = zt + _u(rng, 0.5, 0.65)
    ub = _u(rng, u0 + 0.15, u1 - 0.1)
    cub.append(((ub - 0.05, v0 - 0.1, zb), (ub + 0.05, v1 + 0.1, zb + 0.1)))  # gantry beam
    for vv in (v0 - 0.1, v1):
        cub.append(((ub - 0.05, vv, 0.0), (ub + 0.05, vv + 0.1, zb)))  # its posts
    for _ in range(int(rng.integers(3, 7))):  # fixtures
        a, b, c = _u(rng, 0.05, 0.15), _u(rng, 0.05, 0.15), _u(rng, 0.05, 0.25)
        uu, vv = _u(rng, u0 + 0.05 + a / 2, u1 - 0.05 - a / 2), _u(rng, v0 + 0.05 + b / 2, v1 - 0.05 - b / 2)
        cub.append(((uu - a / 2, vv - b / 2, zt), (uu + a / 2, vv + b / 2, zt + c)))
    regions = [
        Region(np.array([u0 + 0.08, v0 + 0.1, zt + 0.1]), np.array([u1 - 0.1, v1 - 0.1, zt + 0.25]),
               np.array([0.0, 0.0, -1.0]), "over the table"),
    ]  # fmt: skip
    return cub, regions


def _industrial_b(rng, h, front, r):
    depth, width = _u(rng, 0.4, 0.55), _u(rng, 0.6, 0.8)
    vc = _u(rng, -0.25, 0.05)
    zf = max(0.0, h - _u(rng, 0.3, 0.45))  # the machine's floor plate
    ww, wh = _u(rng, 2 * r + 0.16, 2 * r + 0.28), _u(rng, 2 * r + 0.14, 2 * r + 0.24)  # the window
    height = wh + _u(rng, 0.2, 0.35)
    u0, u1, v0, v1 = front, front + depth, vc - width / 2, vc + width / 2
    z1 = zf + height
    cub = [((u0, v0, zf - PANEL), (u1, v1, zf)), ((u0, v0, z1), (u1, v1, z1 + PANEL))]
    cub += [((u0, v0 - PANEL, zf), (u1, v0, z1)), ((u0, v1, zf), (u1, v1 + PANEL, z1))]
    cub.append(((u1, v0, zf), (u1 + PANEL, v1, z1)))
    wv, wz = vc + _u(rng, -0.1, 0.1), zf + _u(rng, 0.08, height - wh - 0.06)
    wv0, wv1 = max(v0 + 0.05, wv - ww / 2), min(v1 - 0.05, wv + ww / 2)
    cub += [((u0 - PANEL, v0, zf), (u0, wv0, z1)), ((u0 - PANEL, wv1, zf), (u0, v1, z1))]
    cub += [((u0 - PANEL, wv0, zf), (u0, wv1, wz)), ((u0 - PANEL, wv0, wz + wh), (u0, wv1, z1))]
    vise = _u(rng, 0.06, 0.12)
    cub.append(((u1 - 0.15, wv - vise, zf), (u1 - 0.05, wv + vise, zf + _u(rng, 0.05, 0.12))))
    zc = max(0.1, h - _u(rng, 0.2, 0.4))  # the conveyor, left of the machine
    vcv = v1 + _u(rng, 0.15, 0.3)
    cub.append(((front, vcv, zc - 0.08), (front + 0.7, vcv + 0.3, zc)))
    cub.append(((front + 0.75, vcv - 0.1, 0.0), (front + 0.85, vcv, zc + 0.5)))  # a fence post
    regions = [
        Region(np.array([u0 + 0.08, wv0 + 0.08, wz + 0.08]),
               np.array([u0 + depth * 0.5, wv1 - 0.08, wz + wh - 0.08]),
               np.array([1.0, 0.0, 0.0]), "inside the machine"),
        Region(np.array([front, vcv + 0.05, zc + 0.12]), np.array([front + 0.4, vcv + 0.25, zc + 0.25]),
               np.array([0.0, 0.0, -1.0]), "over the conveyor"),
    ]  # fmt: skip
    return cub, regions


def _tunnel(rng, h, front, r):
    length, inner_w, inner_h = (
        _u(rng, 0.3, 0.5),
        _u(rng, 2 * r + 0.14, 2 * r + 0.24),
        _u(rng, 2 * r + 0.12, 2 * r + 0.2),
    )
    vc, zc = _u(rng, -0.15, 0.15), h + _u(rng, -0.25, 0.1)
    u0, u1 = front, front + length
    v0, v1, z0, z1 = vc - inner_w / 2, vc + inner_w / 2, max(0.02, zc - inner_h / 2), zc + inner_h / 2
    t = 0.03
    cub = [((u0, v0 - t, z0 - t), (u1, v1 + t, z0)), ((u0, v0 - t, z1), (u1, v1 + t, z1 + t))]
    cub += [((u0, v0 - t, z0), (u1, v0, z1)), ((u0, v1, z0), (u1, v1 + t, z1))]
    if z0 - t > 0.05:
        cub.append(((u0 + 0.05, vc - 0.1, 0.0), (u1 - 0.05, vc + 0.1, z0 - t)))  # its pedestal
    b = _u(rng, 0.04, 0.08)
    ub = _u(rng, u0 + 0.6 * length, u1 - b)
    cub.append(((ub - b, v0, z0), (ub + b, v0 + _u(rng, 0.06, 0.12), z0 + _u(rng, 0.05, 0.1))))
    regions = [
        Region(np.array([u0 + 0.04, v0 + 0.1, z0 + 0.09]),
               np.array([u0 + 0.55 * length, v1 - 0.1, max(z0 + 0.09, z1 - 0.09)]),
               np.array([1.0, 0.0, 0.0]), "inside the tunnel"),
    ]  # fmt: skip
    return cub, regions


_BUILDERS = {
    "shelves": _shelves,
    "counter": _counter,
    "industrial-a": _industrial_a,
    "industrial-b": _industrial_b,
    "tunnel": _tunnel,
}


def _clutter(rng, count: int, h: float, front: float, regions: list[Region]) -> list:
    """``count`` loose cuboids around the scene, clear of the goal regions and the arm's base."""
    out = []
    tries = 0
    while len(out) < count and tries < 50 * count:
        tries += 1
        size = rng.uniform(0.04, 0.2, 3)
        r = _u(rng, 0.45, 1.1)
        ang = _u(rng, -2.2, 2.2)
        c = np.array([r * np.cos(ang), r * np.sin(ang), _u(rng, 0.0, h + 0.8)])
        low, high = c - size / 2, c + size / 2
        if c[0] < front - 0.05 and abs(c[1]) < 0.45:  # keep the space between robot and scene free
            continue
        if any(np.all(high > rg.low - 0.08) and np.all(low < rg.high + 0.08) for rg in regions):
            continue
        out.append((tuple(low), tuple(high)))
    return out


@lru_cache(maxsize=8)
def _robot(name: str):
    from rnnctl.sweep.scenes import cached_robot

    robot = cached_robot(name)
    joints, _ = robot.positions_3d(robot.home)
    parents = np.array([robot.model.frames[f].parentJoint for f in robot.point_frame_ids])
    hand = parents > robot.model.njoints - 1 - HAND
    return robot, joints[1], float(robot.radii[hand].max()) if hand.any() else 0.05


def problem_rng(robot: str, seed: int) -> np.random.Generator:
    """The random stream of (robot, seed), independent across robots (and of the sweep's)."""
    return np.random.default_rng([int(seed), zlib.crc32(f"reach:{robot}".encode())])


def _approach_rotation(rng, approach: np.ndarray | None, frame: Frame, axis: int = 2) -> np.ndarray | None:
    """A tool orientation whose ``axis`` is the approach (tilted ≤ 0.3 rad), rolled at random."""
    if approach is None:
        return None
    z = frame.R @ approach
    tilt = rng.normal(size=3)
    tilt -= tilt.dot(z) * z
    z = z + np.tan(_u(rng, 0.0, 0.3)) * tilt / max(np.linalg.norm(tilt), 1e-12)
    z /= np.linalg.norm(z)
    x = np.cross(rng.normal(size=3), z)
    x /= np.linalg.norm(x)
    R = np.column_stack([x, np.cross(z, x), z])  # z: the approach
    return np.roll(R, axis - 2, axis=1)  # the approach in column ``axis`` (a cyclic shift: still a rotation)


def _configuration(rng, checker, frame, region, pose: bool, axis: int, tries: int = 4):
    robot = checker.robot
    for _ in range(tries):
        p = frame.point(rng.uniform(region.low, np.maximum(region.high, region.low)))
        R = _approach_rotation(rng, region.approach, frame, axis) if pose else None
        sols = solve_ik(checker, Goal(p, R), random_seeds(robot, rng, 10), wanted=1)
        if sols:
            return sols[0]
    return None


def generate_problem(
    robot_name: str, seed: int, spec: ReachSceneSpec | None = None, rejected: dict | None = None
) -> Scenario:
    """The reaching problem of (``robot_name``, ``seed``); the recipe is the module docstring's.

    Args:
        rejected: If given, counts the attempts rejected per reason (``base``, ``goal``,
            ``start``, ``travel``, ``unsolved``).

    Raises:
        ProblemGenerationError: No valid problem within ``spec.attempts`` tries.
        RobotModelError: The robot name is unknown.
    """
    from rnnctl.planning.ompl_ import plan_path

    spec = spec or spec_for(robot_name)
    robot, shoulder, hand = _robot(robot_name)
    rng = problem_rng(robot_name, seed)
    kind = KINDS[seed % len(KINDS)]
    d = spec.safety_distance
    srdf = robot_srdf(robot_name)
    rejected = {} if rejected is None else rejected

    def reject(why: str) -> None:
        rejected[why] = rejected.get(why, 0) + 1

    for _ in range(spec.attempts):
        frame = Frame(shoulder, _u(rng, *spec.yaw))
        front = _u(rng, *spec.front)
        cub, regions = _BUILDERS[kind](rng, float(shoulder[2]), front, hand)
        structure = [frame.box(lo, hi) for lo, hi in cub]
        if base_clearance(robot, structure) < d + spec.base_clearance:
            reject("base")
            continue
        total = int(rng.integers(spec.cuboids[0], spec.cuboids[1] + 1))
        loose = [frame.box(lo, hi) for lo, hi in _clutter(rng, 3 * total, float(shoulder[2]), front, regions)]
        loose = [b for b in loose if base_clearance(robot, [b]) >= d + spec.base_clearance]
        boxes = (structure + loose)[: max(total, len(structure))]
        checker = StateChecker(robot, boxes, d, spec.slack, srdf)
        free = Region(np.array([0.15, -0.3, shoulder[2] - 0.2]),
                      np.array([front - 0.12, 0.3, shoulder[2] + 0.3]), None, "before the scene")  # fmt: skip
        g = int(rng.integers(len(regions)))
        q_goal = _configuration(rng, checker, frame, regions[g], True, spec.approach_axis)
        if q_goal is None:
            reject("goal")
            continue
        others = [r for k, r in enumerate(regions) if k != g] + [free]
        start_region = others[int(rng.integers(len(others)))]
        q_start = _configuration(rng, checker, frame, start_region, False, spec.approach_axis)
        if q_start is None:
            reject("start")
            continue
        x_goal, R_goal = _tool(robot, q_goal)
        x_start, _ = _tool(robot, q_start)
        if np.linalg.norm(x_goal - x_start) < spec.min_travel:
            reject("travel")
            continue
        planner = StateChecker(robot, boxes, d, 0.0, srdf)
        path = plan_path(planner, robot.joint_angles(q_start), [robot.joint_angles(q_goal)], spec.solve_time)
        if not path.found:
            reject("unsolved")
            continue
        return Scenario(
            name=f"{robot_name}-{kind}-{seed:06d}",
            robot=robot_name,
            duration=spec.reach.time_limit,
            control_dt=spec.control_dt,
            q0=robot.joint_angles(q_start),
            parameters=ControlParameters(safety_distance=d),
            rnn=RNNSettings(),
            target=FixedPoint(x_goal, R_goal),
            obstacles=tuple(boxes),
            steady_after=spec.reach.time_limit,
            description=f"reach (rnnctl.reach.scenes): {kind}, seed {seed}, {len(boxes)} cuboids, "
            f"from {start_region.name} to {regions[g].name}",
            task="pose",
            reach=spec.reach,
        )
    raise ProblemGenerationError(
        f"no valid {robot_name} {kind} problem for seed {seed} in {spec.attempts} attempts"
    )


def _tool(robot, q) -> tuple[np.ndarray, np.ndarray]:
    k = robot.kinematics(q)
    return k.frame_position.copy(), k.frame_rotation.copy()


def with_guide(scenario: Scenario, guide: str) -> Scenario:
    """The problem with its reach's guide set (``none`` or ``ompl``)."""
    return replace(scenario, reach=replace(scenario.reach, guide=guide))
