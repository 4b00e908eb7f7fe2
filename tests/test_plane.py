"""The plane obstacle kind (rnnctl.obstacles.plane): distance and normal against the formula,
scenario-file errors, an arm kept above a table, and its drawings."""

from __future__ import annotations

import functools
import tomllib

import numpy as np
import pytest
from helpers import scenario_dict
from mpl_toolkits.mplot3d.art3d import Poly3DCollection
from reference import NEAREST, assert_rows_match, pair_rows, qp11

from rnnctl import simulate
from rnnctl.exceptions import ScenarioError
from rnnctl.obstacles import Plane
from rnnctl.scenario import parse_scenario, scenario_to_toml

#: The table: its top at z = 5 cm under the Panda's lowest moving sphere (link 1, 11 cm).
TABLE = {"kind": "plane", "point": [0.2, -0.1, 0.05], "normal": [0.0, 0.0, 2.0]}


def test_signed_distance_normal_and_witness_are_the_formula():
    """n·(A − p − v t) with n = normal/|normal|, in front of the plane and behind it."""
    rng = np.random.default_rng(7)
    signs = set()
    for _ in range(50):
        point, normal, velocity = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3) * 0.1
        plane = Plane(point, normal, velocity)
        A, t = rng.normal(size=(6, 3)), float(rng.uniform(0, 3))
        got = plane.proximity(A, t)
        for i, a in enumerate(A):
            ((dist, n, v),) = NEAREST["plane"](plane, a, t, 0.0, 0.0)
            assert got.distance[i, 0] == pytest.approx(dist, abs=1e-12)
            np.testing.assert_allclose(got.normal[i, 0], n, atol=1e-12)
            np.testing.assert_allclose(got.witness[i, 0], a - dist * n, atol=1e-12)
            np.testing.assert_allclose(got.velocity[i, 0], v, atol=0)
            foot = got.witness[i, 0] - (point + velocity * t)
            assert abs(foot @ normal) <= 1e-12 * np.linalg.norm(normal)  # the witness is on the plane
        signs |= set(np.sign(got.distance.ravel()).tolist())
    assert signs == {-1.0, 1.0}  # points in front of the plane and behind it


def test_assembly_with_a_plane_equals_the_reference():
    sc = _table_scenario()
    robot = sc.load_robot()
    problem = sc.control_problem(robot)
    rng = np.random.default_rng(3)
    a, B = robot.a, problem.obstacle_count
    active = 0
    for _ in range(10):
        q = rng.uniform(np.maximum(robot.q_min, -3), np.minimum(robot.q_max, 3))
        for dt in (0.0, 1e-3):
            tick, ref = problem.build(q, 0.5, control_dt=dt), qp11(problem, q, 0.5, control_dt=dt)
            for key in ("A", "b", "lb", "ub"):
                np.testing.assert_allclose(getattr(tick.problem, key), getattr(ref, key), rtol=0, atol=1e-12)
            assert_rows_match(problem, tick, q, 0.5, control_dt=dt)
            rows = pair_rows(problem, q, 0.5, control_dt=dt)
            active += int(np.sum((rows.key < a * B) & (rows.D < problem.parameters.activation_distance)))
    assert active  # some plane rows were within reach and compared


@pytest.mark.parametrize(
    ("change", "key", "message"),
    [
        ({"normal": [0.0, 0.0, 0.0]}, "obstacles[0].normal", "non-zero vector"),
        ({"normal": [0.0, float("nan"), 1.0]}, "obstacles[0].normal", "finite numbers"),
        ({"point": [0.0, 0.0, float("inf")]}, "obstacles[0].point", "finite numbers"),
        ({"normal": [0.0, 1.0]}, "obstacles[0].normal", "3 finite numbers"),
        ({"point": None}, "obstacles[0].point", "missing required key"),
        ({"margin": -0.01}, "obstacles[0].margin", ">= 0"),
        ({"height": 1.0}, "obstacles[0].height", "unknown key"),
    ],
)
def test_bad_plane_tables_name_the_file_and_key(change, key, message):
    table = {**TABLE, **change}
    table = {k: v for k, v in table.items() if v is not None}
    data = {**scenario_dict("panda-sphere"), "obstacles": [table]}
    with pytest.raises(ScenarioError, match=message) as info:
        parse_scenario(data, "table.toml")
    assert info.value.key == key and str(info.value).startswith(f"table.toml: [{key}]")


def _table_scenario(avoidance: bool = True, duration: float = 2.0):
    """The Panda tracks a circle 1 cm above the table top: its hand must stay d = 5 cm above."""
    data = scenario_dict("panda-sphere")
    data["duration"] = duration
    data["controller"]["safety_distance"] = 0.05
    data["target"]["center"] = [0.45, 0.0, 0.06]
    data["obstacles"] = [TABLE]
    sc = parse_scenario(data, "table.toml")
    return sc if avoidance else sc.with_overrides(avoidance=False)


@functools.cache
def table_run(avoidance: bool):
    return simulate(_table_scenario(avoidance), "rnn", geometry=False)


def test_an_arm_is_kept_above_the_table():
    """With the plane's rows the hand stays d − 1 mm above the table at every tick (the task
    yields); without them it goes through the table top."""
    guarded, free = table_run(True), table_run(False)
    d = guarded.metrics["safety_distance_m"]
    assert guarded.trajectory.clearance.min() >= d - 1e-3
    assert guarded.metrics["stopped_ticks"] == 0
    assert free.metrics["min_clearance_m"] < 0.0  # through the table
    points = guarded.robot.points_at(guarded.trajectory.q)
    heights = points[:, :, 2] - guarded.robot.radii
    assert heights.min() >= 0.05 + d - 1e-3  # the same, in plain heights above the top


def test_plane_is_drawn_in_the_figures_and_the_replay(tmp_path):
    from rnnctl.viz.figures3d import build_figures_3d
    from rnnctl.viz.replay import write_replay
    from rnnctl.viz.snapshots import plot_snapshots

    result = table_run(True)
    figures = build_figures_3d(result)
    ax = figures["snapshots3d.png"].axes[0]
    patches = [c for c in ax.collections if isinstance(c, Poly3DCollection)]
    assert len(patches) == 2  # the table top and its keep-out surface at d
    heights = sorted(float(np.mean(np.asarray(c._faces)[..., 2])) for c in patches)  # the polygons' z
    np.testing.assert_allclose(heights, [0.05, 0.05 + 0.05], atol=1e-9)
    figures["snapshots3d.png"].savefig(tmp_path / "snapshots3d.png")
    snapshot = plot_snapshots(result, "table")
    assert {p.get_gid() for p in snapshot.axes[0].patches} >= {"obstacle-body-0", "obstacle-keepout-0"}
    from test_replay import objects, scene

    commands, _ = scene(write_replay(result, tmp_path / "replay.html"))
    for node, height in (("body", 0.0), ("keepout", 0.05)):  # in the plane's frame, at its point
        attrs = objects(commands)[f"/meshcat/obstacles/O1/{node}"]["geometries"][0]["data"]["attributes"]
        xyz = np.frombuffer(attrs["position"]["array"].data, np.float32).reshape(-1, 3)
        np.testing.assert_allclose(xyz[:, 2], height, atol=1e-6)  # flat, at the table top or d above
        assert np.ptp(xyz[:, 0]) > 0.5 and np.ptp(xyz[:, 1]) > 0.5  # spans the robot's reach
    assert (tmp_path / "snapshots3d.png").stat().st_size > 10_000


def test_plane_scenario_file_round_trip():
    sc = _table_scenario()
    back = parse_scenario(tomllib.loads(scenario_to_toml(sc)), "table.toml")
    (plane,) = back.obstacles
    assert isinstance(plane, Plane)
    np.testing.assert_allclose(plane.normal, [0.0, 0.0, 1.0])
    np.testing.assert_allclose(plane.point, TABLE["point"])
