"""A live loop a user can trust (issue 15): measurement shapes and stamps, the extrapolation
horizon, deadline misses, and examples/live_loop.py on time.monotonic() keeping d."""

from __future__ import annotations

import functools
import runpy
from pathlib import Path

import numpy as np
import pytest

from rnnctl import Circle, Clock, Controller, ControlParameters, ControlProblem, load_robot
from rnnctl.exceptions import InvalidInput, InvalidObstacle, StampError
from rnnctl.obstacles import Box, Capsule, ConvexMesh, Cylinder, PointCloud, PointSet, Sphere

TARGET = Circle([0.0, -0.6, 0.1], 0.15, 0.5)
Q0 = np.array([-0.6835, 1.3373, -0.7859, 1.4979, -0.0496, 0.2935, 0.0])


@functools.cache
def _iiwa():
    return load_robot("iiwa14")


def _cube():
    return np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * 0.05


def _kinds():
    """One obstacle of every kind (far from the arm), with a right-shaped and wrong-shaped updates."""
    c = [1.0, 1.0, 1.0]
    return [
        (
            PointSet([[1.0, 1.0, 1.0], [1.1, 1.0, 1.0]]),
            np.ones((2, 3)),
            [np.ones((3, 2)), np.ones(6), np.ones((1, 6))],
        ),
        (Sphere(c, 0.1), np.ones(3), [np.ones((3, 1)), np.ones(2), np.ones((1, 1, 3))]),
        (Cylinder(c, 0.1, 0.2, [0, 0, 1]), np.ones((1, 3)), [np.ones((3, 1)), np.ones(4)]),
        (Box(c, [0.1, 0.1, 0.1]), np.ones(3), [np.ones((3, 1)), np.ones((2, 3))]),
        (Capsule(c, 0.1, 0.2, [1, 0, 0]), np.ones(3), [np.ones((3, 1)), [[1, 1], [1, 1]]]),
        (ConvexMesh(_cube(), c), np.ones(3), [np.ones((3, 1)), np.ones(9)]),
        (
            PointCloud(np.ones((4, 3)) + 1.0),
            np.ones((5, 3)),
            [np.ones((3, 5)), np.ones(15), np.ones((5, 3, 1))],
        ),
    ]


@pytest.mark.parametrize("k", range(7))
def test_wrongly_shaped_updates_are_refused_for_every_kind(k):
    """Not just the size: a transposed (3, 2) for a 2-point set, a (3, 1) centre, a (3, N)
    cloud are refused, for positions and for velocities, and nothing changes."""
    ob, right, wrongs = _kinds()[k]
    problem = ControlProblem(_iiwa(), [ob], TARGET)
    before = problem.prims.copy()
    for wrong in wrongs:
        with pytest.raises(InvalidObstacle, match="shape"):
            problem.update_obstacles([wrong], t=0.0)
        np.testing.assert_array_equal(problem.prims, before)
        if not isinstance(ob, PointCloud):
            with pytest.raises(InvalidObstacle, match="shape"):
                problem.update_obstacles([right], velocities=[wrong], t=0.0)
    if isinstance(ob, PointCloud):
        with pytest.raises(InvalidObstacle, match=r"\(5, 3\)"):
            problem.update_obstacles([right], velocities=[np.ones((3, 5))], t=0.0)
        assert ob.points.shape == (4, 3)
    problem.update_obstacles([right], t=0.0)  # the right shape goes through
    if isinstance(ob, PointCloud):
        assert ob.points.shape == (5, 3)


def test_transposed_point_set_is_not_scrambled():
    pts = np.array([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]])
    problem = ControlProblem(_iiwa(), [PointSet(pts + 1.0)], TARGET)
    with pytest.raises(InvalidObstacle, match=r"shape \(2, 3\), got shape \(3, 2\)"):
        problem.update_obstacles(pts.T)
    problem.update_obstacles(pts, t=0.0)
    np.testing.assert_array_equal(problem.prims[:, 1:4], pts)


def _two():
    robot = _iiwa()
    sphere, cloud = Sphere([0.6, -0.4, 0.5], 0.05), PointCloud(np.ones((10, 3)) + 1.0)
    problem = ControlProblem(robot, [sphere, cloud], TARGET, ControlParameters(safety_distance=0.05))
    return problem, Controller(problem, "rnn", 1e-3)


def test_stamps_refused_backwards_and_beyond_the_horizon():
    problem, ctl = _two()
    assert problem.stamp_horizon == ControlProblem.STAMP_HORIZON == 0.05
    problem.update_obstacles([[0.6, -0.4, 0.5], None], t=0.010)
    ctl.step(Q0, 0.010)
    with pytest.raises(StampError, match=r"older than obstacle 0's previous update \(t = 0.01 s\)"):
        problem.update_obstacles([[0.6, -0.4, 0.5], None], t=0.009)
    problem.update_obstacles([[0.6, -0.4, 0.5], None], t=0.010)  # the same stamp again is fine
    problem.update_obstacles([None, np.ones((3, 3))], t=0.005)  # another obstacle's first stamp
    with pytest.raises(StampError, match="older than obstacle 1"):
        problem.update_obstacles([None, np.ones((3, 3))], t=0.004)
    ctl.step(Q0, 0.011)
    with pytest.raises(StampError, match=r"ahead of the next tick.*stamp_horizon = 0.05 s.*rnnctl.Clock"):
        problem.update_obstacles([[0.6, -0.4, 0.5], None], t=0.011 + 0.001 + 0.06)  # perf_counter-like
    problem.update_obstacles([[0.6, -0.4, 0.5], None], t=0.011 + 0.001 + 0.04)  # within the horizon
    problem.stamp_horizon = 1.0
    problem.update_obstacles([[0.6, -0.4, 0.5], None], t=0.5)
    with pytest.raises(InvalidInput, match="stamp_horizon must be a positive number"):
        problem.stamp_horizon = 0.0


def test_a_stamp_before_the_first_tick_is_checked_at_that_tick():
    """The first update may come before any tick: a stamp on another clock (1234 s, the
    controller at 0) is refused at the first tick, with the same message."""
    problem, ctl = _two()
    problem.update_obstacles([[0.6, -0.4, 0.5], None], t=1234.5)
    with pytest.raises(StampError, match="ahead of the first tick"):
        ctl.step(Q0, 0.0)
    problem, ctl = _two()
    problem.update_obstacles([[0.6, -0.4, 0.5], None], t=0.0)
    ctl.step(Q0, 0.001)  # the same clock: fine


def test_extrapolation_is_held_at_the_horizon():
    """A measured sphere moving at 1 m/s is extrapolated for at most stamp_horizon from its
    stamp, then held (at rest) where that predicted it; an obstacle never updated keeps its
    constant-velocity model."""
    robot = _iiwa()
    measured, model = Sphere([0.6, -0.4, 0.5], 0.05), Sphere([0.6, -0.4, 0.5], 0.05, velocity=[0.0, 0.0, 1.0])
    problem = ControlProblem(robot, [measured, model], TARGET)
    ctl = Controller(problem, "rnn", 1e-3)
    problem.update_obstacles([[0.6, -0.4, 0.5], None], velocities=[[1.0, 0.0, 0.0], None], t=0.0)
    for t in (0.0, 0.02, 0.04):
        ctl.step(Q0, t)
        np.testing.assert_allclose(problem.reference_points(t)[0], [0.6 + t, -0.4, 0.5], atol=1e-12)
    for t in (0.06, 0.2, 5.0):
        ctl.step(Q0, t)
        np.testing.assert_allclose(problem.reference_points(t)[0], [0.65, -0.4, 0.5], atol=1e-12)
        np.testing.assert_allclose(problem.prims[0, 4:7], 0.0)
        np.testing.assert_allclose(problem.reference_points(t)[1], [0.6, -0.4, 0.5 + t], atol=1e-12)
    problem.update_obstacles([[0.7, -0.4, 0.5], None], t=5.0)  # a new measurement moves it again
    ctl.step(Q0, 5.001)
    assert problem.reference_points(5.001)[0][0] > 0.7


def test_cloud_extrapolation_is_held_at_the_horizon():
    cloud = PointCloud(np.ones((10, 3)) + 1.0, influence=10.0)
    every = ControlParameters(activation_distance=10.0, row_budget=500)  # every pair gets its row
    problem = ControlProblem(_iiwa(), [Sphere([0.6, -0.4, 0.5], 0.05), cloud], TARGET, every)
    ctl = Controller(problem, "rnn", 1e-3)
    problem.update_obstacles([None, np.array([[0.6, -0.4, 0.3]])], velocities=[None, [0.0, 0.0, 1.0]], t=0.0)
    for t, z in ((0.03, 0.33), (0.2, 0.35), (1.0, 0.35)):
        ctl.step(Q0, t)
        tick = ctl.last_qp
        cloud_rows = (tick.pairs[:, 0] == 0) & (
            tick.pairs[:, 2] >= 1
        )  # obstacle pairs with the cloud's slots
        assert cloud_rows.sum() >= _iiwa().a  # each point's nearest cloud point, at least
        np.testing.assert_allclose(tick.witness[cloud_rows, 2], z, atol=1e-12)


def test_deadline_misses_count_late_ticks():
    problem, ctl = _two()
    for t in (0.0, 0.001, 0.002, 0.0036, 0.0046, 0.0100, 0.0110):
        ctl.step(Q0, t)
    assert ctl.info.deadline_misses == 2 and "deadline_misses=2" in repr(ctl.info)
    ctl.reset()
    assert ctl.info.deadline_misses == 0
    for t in (np.float64(0.0), 0.001, np.float64(0.005)):  # a time that is not a float counts too
        ctl.step(Q0, t)
    assert ctl.info.deadline_misses == 1


def test_clock_is_the_controller_time_base():
    now = [100.0]
    clock = Clock(lambda: now[0])
    assert clock.now() == 0.0 and clock.stamp(100.25) == 0.25
    now[0] = 101.5
    assert clock.now() == 1.5
    assert Clock(lambda: 7.0, origin=5.0).now() == 2.0
    with pytest.raises(InvalidInput):
        Clock(origin=float("nan"))


LIVE = Path(__file__).resolve().parents[1] / "examples" / "live_loop.py"


def test_live_loop_example_on_time_monotonic_keeps_d():
    """examples/live_loop.py, shortened to 1 s: a 1 kHz loop on time.monotonic() through
    Clock, a sphere measured every tick and a 10,000-point cloud at 30 Hz; the true
    clearance to the moving sphere and to the table stays >= d − 1 mm."""
    namespace = runpy.run_path(str(LIVE), run_name="live_loop")
    d = namespace["D"]
    result = namespace["run"](1.0, fifo=True)  # real-time priority where allowed (root here)
    assert result["ticks"] > 50, result  # 1,000 idle; ~150 with both cores shared by ~10 jobs
    assert result["min_clearance_sphere_m"] >= d - 1e-3, result
    assert result["min_clearance_sphere_m"] < d + 0.02, f"the sphere never came near: {result}"
    assert result["min_clearance_table_m"] >= d - 1e-3, result
