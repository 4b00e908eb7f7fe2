"""The guide's parts (issue 18): validity against independent references, IK, OMPL paths checked by
coal on the real geometry, the time-parametrisation within the velocity limits."""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from rnnctl.planning.ik import Goal, random_seeds, solve_ik
from rnnctl.planning.timing import TimedPath
from rnnctl.planning.validity import StateChecker, robot_srdf, sphere_margin
from rnnctl.robot.distance import CollisionClearance
from rnnctl.scenario import load_scenario

pytest.importorskip("ompl")
from rnnctl.planning.ompl_ import plan_path  # noqa: E402

SHELF = Path(__file__).resolve().parents[1] / "examples" / "reach_shelf.toml"


@cache
def shelf():
    sc = load_scenario(SHELF)
    robot = sc.load_robot()
    return (
        sc,
        robot,
        StateChecker(robot, sc.obstacles, sc.parameters.safety_distance, 0.01, robot_srdf("panda")),
    )


def _configurations(robot, count, seed):
    return random_seeds(robot, np.random.default_rng(seed), count)


def test_sphere_test_agrees_with_the_obstacles_own_distances():
    sc, robot, checker = shelf()
    for q in _configurations(robot, 200, 1):
        points = robot.kinematics(q).points  # the controller's kinematics, not the checker's
        ref = min(
            float(np.min(o.proximity(points, 0.0).distance - robot.radii[:, None])) for o in sc.obstacles
        )
        ref -= checker.safety_distance
        assert checker.margin(q) == pytest.approx(ref, abs=1e-12)
        checker.forward(q)
        m = sphere_margin(checker.pos[1:], checker.radii, checker.prims, 0.0, checker.safety_distance)
        assert checker.valid(q) == (m >= checker.slack and not checker.self_collision(q))


def test_self_collision_test_agrees_with_pinocchio_on_every_pair_and_repeats():
    _, robot, checker = shelf()
    gm = checker.geometry
    qs = _configurations(robot, 300, 2)
    ours = [checker.self_collision(q) for q in qs]
    theirs = []
    for q in qs:  # every pair, no bounding balls; fresh data: coal keeps GJK guesses between calls
        data, gdata = robot.model.createData(), pin.GeometryData(gm)
        theirs.append(bool(pin.computeCollisions(robot.model, data, gm, gdata, q, False)))
    assert ours == theirs and 0 < sum(ours) < len(qs)
    assert [checker.self_collision(q) for q in reversed(qs)] == ours[::-1]  # no state kept between calls


def test_ik_reaches_the_pose_with_valid_configurations():
    sc, robot, checker = shelf()
    goal = Goal(sc.target.point, sc.target.orientation)
    sols = solve_ik(checker, goal, _configurations(robot, 30, 3), wanted=2)
    assert sols
    for q in sols:
        k = robot.kinematics(q)
        assert np.linalg.norm(k.frame_position - goal.position) < 1e-4
        assert np.linalg.norm(pin.log3(goal.rotation @ k.frame_rotation.T)) < 1e-3
        assert checker.valid(q)


def test_planned_path_keeps_the_real_geometry_clear_and_is_timed_within_the_limits():
    sc, robot, checker = shelf()
    start = robot.configuration(sc.q0)
    goals = solve_ik(
        checker, Goal(sc.target.point, sc.target.orientation), _configurations(robot, 30, 4), wanted=2
    )
    path = plan_path(checker, robot.joint_angles(start), [robot.joint_angles(g) for g in goals], 2.0, 0.25)
    assert path.found and path.waypoints.shape[1] == robot.n
    np.testing.assert_allclose(path.waypoints[0], robot.joint_angles(start), atol=1e-12)
    assert any(np.allclose(path.waypoints[-1], robot.joint_angles(g), atol=1e-9) for g in goals)
    timed = TimedPath(path.waypoints, robot.v_max, 0.5)
    dt = 0.002
    states = timed.samples(dt)
    rates = np.abs(np.diff(states, axis=0)) / dt
    assert np.all(rates <= 0.5 * robot.v_max + 1e-9)  # within s·θ̇⁺, by finite differences
    np.testing.assert_allclose(states[-1], path.waypoints[-1])
    coal_clearance = CollisionClearance(robot)
    shapes = [
        (g, o.coal_placement(o.primitives()[0], o.center)) for o in sc.obstacles for g in o.coal_geometries()
    ]
    worst = min(coal_clearance.distance(robot.configuration(th), shapes).distance for th in states[::5])
    assert worst >= checker.safety_distance  # the meshes, measured by coal, keep d along the whole path
