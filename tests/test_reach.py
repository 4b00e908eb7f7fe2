"""Reaching as a task (issue 18): outcomes on crafted runs, the [reach] table, the shelf reach that
stalls without the guide and succeeds with it, a moving obstacle across a guided path."""

from __future__ import annotations

import json
from dataclasses import replace
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from rnnctl import FixedPoint, Sphere, load_robot
from rnnctl.exceptions import ScenarioError
from rnnctl.methods import make_controller
from rnnctl.qp.problem import ControlParameters
from rnnctl.reach.monitor import ReachMonitor
from rnnctl.reach.outcome import ReachClassifier, StallDetector
from rnnctl.reach.spec import ReachSpec
from rnnctl.scenario import Scenario, load_scenario, parse_scenario
from rnnctl.sim.metrics import SAFETY_TOLERANCE
from rnnctl.sim.simulator import simulate
from rnnctl.solvers.rnn import RNNSettings

SHELF = Path(__file__).resolve().parents[1] / "examples" / "reach_shelf.toml"
ompl = pytest.importorskip("ompl")


# -- outcomes on crafted runs -----------------------------------------------------------------


def _feed(spec, pose, ticks, dt=0.01):
    """Run the classifier over (position error, orientation error, geometry) per tick; the verdict,
    its time and whether the stall detector fired at the last tick."""
    c = ReachClassifier(spec, pose)
    for k, (pe, oe, geo) in enumerate(ticks):
        out = c.update(k * dt, pe, oe, geo)
        if out is not None:
            return out, c.time, c.stalled
        if c.stalled:
            return "stalled", k * dt, True
    return None, None, c.stalled


SPEC = ReachSpec(position_tolerance=0.01, orientation_tolerance=0.05, time_limit=2.0, stall_window=0.5,
                 stall_progress=0.005)  # fmt: skip
NAN = float("nan")


def test_success_is_the_first_tick_within_both_tolerances():
    ticks = [(0.199 - 0.002 * k, 0.199 - 0.002 * k, NAN) for k in range(100)]
    out, t, _ = _feed(SPEC, True, ticks)
    # orientation ≤ 0.05 from k = 75 on, position ≤ 0.01 from k = 95 on: both from k = 95
    assert out == "success" and t == pytest.approx(0.95)
    out, t, _ = _feed(SPEC, False, ticks)  # a position goal ignores the orientation error
    assert out == "success" and t == pytest.approx(0.95)
    out, _, _ = _feed(SPEC, True, [(0.005, 0.06, NAN)] * 3 + [(0.005, 0.049, NAN)])
    assert out == "success"


def test_collision_is_the_first_measured_penetration_and_wins_over_success():
    ticks = [(0.3, 0.0, NAN)] * 5 + [(0.3, 0.0, 0.004), (0.3, 0.0, NAN), (0.3, 0.0, -1e-4)]
    out, t, _ = _feed(SPEC, False, ticks)
    assert out == "collision" and t == pytest.approx(0.07)
    out, _, _ = _feed(SPEC, False, [(0.001, 0.0, -0.002)])  # at the goal, but touching
    assert out == "collision"
    out, _, _ = _feed(SPEC, False, [(0.001, 0.0, 0.0)])  # touching is not penetrating
    assert out == "success"


def test_a_held_arm_stalls_after_the_window_and_a_slow_one_times_out():
    held = [(0.3 - 0.01 * k, 0.0, NAN) for k in range(10)] + [(0.2, 0.0, NAN)] * 200
    out, t, stalled = _feed(SPEC, False, held)
    # the error stops at k = 10 (0.1 s): 0.5 s later the window has seen no progress
    assert out == "stalled" and stalled and t == pytest.approx(0.6, abs=0.011)
    slow = [(0.5 - 0.00011 * k, 0.0, NAN) for k in range(300)]  # 5.5 mm per 0.5 s window: progressing
    out, t, _ = _feed(SPEC, False, slow)
    assert out == "timeout" and t == pytest.approx(2.0)
    barely = [(0.5 - 0.00009 * k, 0.0, NAN) for k in range(300)]  # 4.5 mm per window: stalled
    out, t, _ = _feed(SPEC, False, barely)
    assert out == "stalled" and t == pytest.approx(0.5)


def test_stall_detector_weighs_orientation_by_the_tolerances_and_resets():
    s = StallDetector(1.0, 0.005)
    assert not any(s.stalled(0.1 * k, 1.0) for k in range(10))  # the window is not full yet
    assert s.stalled(1.0, 1.0)
    s.reset()
    assert not s.stalled(1.1, 1.0)
    c = ReachClassifier(SPEC, True)
    assert c.error(0.02, 0.1) == pytest.approx(0.02 + 0.01 / 0.05 * 0.1)


# -- the [reach] table ----------------------------------------------------------------------------


def _doc(**reach):
    import tomllib

    data = tomllib.loads(SHELF.read_text())
    data["reach"] = reach
    return data


def test_reach_table_reads_the_contract_and_sets_the_duration():
    sc = parse_scenario(
        _doc(position_tolerance=0.02, orientation_tolerance=0.1, time_limit=7.5, guide="none"), "f.toml"
    )
    assert sc.reach == ReachSpec(0.02, 0.1, 7.5, "none") and sc.duration == 7.5
    assert parse_scenario(_doc(), "f.toml").reach.guide == "ompl"  # the default where ompl is installed


@pytest.mark.parametrize(
    "change, key, message",
    [
        ({"guide": "rrt"}, "reach.guide", "expected one of none, ompl"),
        ({"time_limit": -1.0}, "reach.time_limit", "expected a positive number"),
        ({"position_tol": 0.1}, "reach.position_tol", "unknown key"),
        ({"max_plans": 0}, "reach.max_plans", "expected an integer >= 1"),
    ],
)
def test_bad_reach_keys_name_the_key(change, key, message):
    with pytest.raises(ScenarioError, match=message) as err:
        parse_scenario(_doc(**change), "f.toml")
    assert err.value.key == key


def test_a_reach_needs_a_point_goal_and_its_own_duration():
    data = _doc()
    data["target"] = {"kind": "circle", "center": [0.5, 0.0, 0.4], "radius": 0.1, "angular_velocity": 1.0,
                      "orientation": data["target"]["orientation"]}  # fmt: skip
    with pytest.raises(ScenarioError, match='needs the goal as \\[target\\] kind = "point"'):
        parse_scenario(data, "f.toml")
    data = _doc(time_limit=5.0)
    data["duration"] = 8.0
    with pytest.raises(ScenarioError, match="a reach runs for time_limit"):
        parse_scenario(data, "f.toml")


# -- closed loops ----------------------------------------------------------------------------------


@cache
def shelf_run(guide: str):
    sc = load_scenario(SHELF)
    return simulate(replace(sc, reach=replace(sc.reach, guide=guide)), "rnn")


def test_shelf_reach_stalls_without_the_guide_and_succeeds_with_it():
    alone, guided = shelf_run("none").metrics, shelf_run("ompl").metrics
    d = alone.safety_distance_m
    assert alone.reach_outcome == "stuck" and alone.time_to_reach_s is None
    assert alone.reach["position_error_m"] > 0.2  # held under the board, far from the goal
    assert alone.min_clearance_m == pytest.approx(d, abs=SAFETY_TOLERANCE)  # held at d by the rows
    assert guided.reach_outcome == "success" and 0 < guided.time_to_reach_s < 10.0
    assert guided.reach["position_error_m"] <= 0.01 and guided.reach["orientation_error_rad"] <= 0.05
    assert guided.planning_time_s > 0 and guided.reach["plans_found"] >= 1
    for m in (alone, guided):
        assert m.min_clearance_m >= d - SAFETY_TOLERANCE
        assert m.geometry_clearance_min_m is None or m.geometry_clearance_min_m > 0  # coal: no contact
        assert not m.violations()


def test_a_reach_run_ends_at_its_outcome_and_writes_the_contract_keys(tmp_path):
    from rnnctl.sim.run_folder import write_run

    result = shelf_run("ompl")
    m = result.metrics
    assert result.trajectory.t.shape == (m.ticks,) and result.trajectory.t[-1] == pytest.approx(
        m.time_to_reach_s
    )
    write_run(result, tmp_path / "run")
    data = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert data["reach_outcome"] == "success" and data["time_to_reach_s"] == m.time_to_reach_s
    assert data["planning_time_s"] == pytest.approx(m.planning_time_s)


def test_a_moving_obstacle_across_a_guided_path_is_avoided():
    robot = load_robot("panda")
    start = robot.joint_angles(robot.home)
    end = start + np.array([1.3, 0.3, 0.0, 0.4, 0.0, -0.2, 0.0])
    goal = robot.kinematics(robot.configuration(end))
    d = 0.02

    def scenario(obstacles):
        return Scenario(name="moving", robot="panda", duration=6.0, control_dt=0.002, q0=start,
                        parameters=ControlParameters(safety_distance=d), rnn=RNNSettings(),
                        target=FixedPoint(goal.frame_position, goal.frame_rotation), obstacles=obstacles,
                        steady_after=6.0, task="pose",
                        reach=ReachSpec(time_limit=6.0, guide="ompl"))  # fmt: skip

    # In free space the guided reach follows the straight joint path (RRTConnect joins start and
    # goal at once); a sphere rising at 0.35 m/s passes where the hand is halfway through that
    # free run, at that time.
    free = simulate(scenario(()), geometry=False).trajectory
    k = free.t.shape[0] // 2
    half = float(free.t[k])
    points = robot.kinematics(free.q[k])
    hand = points.points[int(np.argmin(np.linalg.norm(points.points - points.frame_position, axis=1)))]
    velocity = np.array([0.0, 0.0, 0.35])
    sphere = Sphere(hand - velocity * half, 0.05, velocity)
    blind = min(
        float(np.min(sphere.proximity(robot.kinematics(q).points, float(t)).distance - robot.radii[:, None]))
        for t, q in zip(free.t, free.q, strict=True)
    )
    assert blind < -0.05  # followed blindly, the path goes through the sphere
    sc = scenario((sphere,))
    controller = make_controller("rnn", sc.control_problem(robot), sc.control_dt)
    monitor = ReachMonitor(sc, controller)
    m = simulate(sc, controller=controller, monitor=monitor).metrics
    assert m.min_clearance_m >= d - SAFETY_TOLERANCE  # the obstacle rows kept d at every tick
    assert m.min_clearance_m < d + 0.01  # ... and had to: the sphere came to d
    assert m.geometry_clearance_min_m > 0
    assert any(why == "world" for _, why in monitor.guide.events)  # the world changed under the path
    assert m.reach_outcome == "success"


def test_pr2_right_arm_is_a_robot_spec_with_the_rest_locked():
    robot = load_robot("pr2-right-arm")
    assert robot.n == 7 and robot.task_frame == "r_gripper_tool_frame"
    assert all(name.startswith("r_") for name in robot.joint_names)
    assert all(robot.model.frames[f].parentJoint > 0 for f in robot.point_frame_ids)
    fixed = {go.name for go in robot.collision_model.geometryObjects if go.parentJoint == 0}
    assert {"base_link_0", "torso_lift_link_0", "l_forearm_link_0"} <= fixed  # locked, kept as geometry
