"""Obstacles a sensor gives (issue 9.4/9.5): boxes, capsules, convex meshes, point clouds,
measured positions with noise, and the errors bad input gets.

The compiled QP (11) is checked against the numpy reference (tests/reference.py: a full
sort for clouds, scipy's hull facets and a QP for meshes, the paper's rows); the mesh path
against coal and against the compiled box of the same shape.
"""

from __future__ import annotations

import functools
import subprocess
import sys

import coal
import numpy as np
import pytest
from reference import assert_rows_match, qp11

from rnnctl import Circle, Controller, ControlParameters, ControlProblem, load_robot
from rnnctl.exceptions import EmptyPointCloud, InvalidInput, InvalidObstacle, ObstacleFileError, ScenarioError
from rnnctl.obstacles import Box, Capsule, ConvexMesh, PointCloud, Sphere, noise_margin
from rnnctl.obstacles.point_cloud import CloudGrid, nearest_k
from rnnctl.qp.obstacle_rows import NORMAL
from rnnctl.scenario import load_scenario, parse_scenario

Q0 = np.array([-0.6835, 1.3373, -0.7859, 1.4979, -0.0496, 0.2935, 0.0])  # iiwa-cylinder's start
TARGET = Circle([0.0, -0.6, 0.1], 0.15, 0.5)
KEYS = ("P", "q", "A", "b", "lb", "ub")


@functools.cache
def _iiwa():
    return load_robot("iiwa14")


def _states(count, seed):
    rng = np.random.default_rng(seed)
    return [(Q0 + rng.uniform(-0.4, 0.4, 7), float(rng.uniform(0.0, 5.0))) for _ in range(count)]


def _assert_equals_reference(problem, states):
    for q, t in states:
        tick = problem.build(q, t)
        got, ref = tick.problem, qp11(problem, q, t)
        for key in KEYS:
            a, b = getattr(got, key), getattr(ref, key)
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-9 * max(1.0, np.abs(b).max()), err_msg=key)
        assert_rows_match(problem, tick, q, t, atol=1e-9)


def _obstacle_slots(tick):
    """The slots of ``tick`` that hold an (obstacle primitive, critical point) pair."""
    return np.flatnonzero(tick.pairs[:, 0] == 0)


def _box_vertices(half):
    return np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * half


def _rotation(seed):
    q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


def _scenario(*obstacles, robot="iiwa14"):
    return {
        "robot": robot,
        "q0": Q0.tolist(),
        "target": {"center": [0.0, -0.6, 0.1], "radius": 0.15, "angular_velocity": 0.5},
        "controller": {"safety_distance": 0.05},
        "obstacles": list(obstacles),
    }


# -- scenario keys ---------------------------------------------------------------------
def test_box_and_capsule_keys_reach_the_compiled_assembly():
    R = _rotation(1)
    box = dict(kind="box", center=[0.3, -0.35, 0.3], half_extents=[0.05, 0.1, 0.04], rotation=R.tolist())
    box.update(velocity=[0.0, 0.02, 0.0], margin=0.004)
    capsule = dict(kind="capsule", center=[0.1, -0.5, 0.4], radius=0.04, length=0.3, axis=[1, 1, 0])
    sc = parse_scenario(_scenario(box, capsule), "x.toml")
    b, c = sc.obstacles
    assert isinstance(b, Box) and isinstance(c, Capsule)
    np.testing.assert_allclose(b.rotation, R)
    assert b.margin == 0.004 and c.margin == 0.0 and c.length == 0.3
    problem = sc.control_problem(_iiwa())
    _assert_equals_reference(problem, [(Q0, 0.0), *_states(15, 2)])


@pytest.mark.parametrize(
    ("entry", "key", "words"),
    [
        ({"kind": "box", "center": [0, 0, 0]}, "half_extents", "missing"),
        ({"kind": "box", "center": [0, 0, 0], "half_extents": [0.1, 0, 0.1]}, "half_extents", "positive"),
        (
            {
                "kind": "box",
                "center": [0, 0, 0],
                "half_extents": [0.1] * 3,
                "rotation": [[1, 0, 0], [0, 1, 0], [0, 0, 2]],
            },
            "rotation",
            "rotation matrix",
        ),  # fmt: skip
        (
            {"kind": "box", "center": [0, 0, 0], "half_extents": [0.1] * 3, "rotation": [1, 0, 0]},
            "rotation",
            "3 rows",
        ),
        ({"kind": "capsule", "center": [0, 0, 0], "radius": 0.1}, "length", "missing"),
        ({"kind": "capsule", "center": [0, 0, 0], "radius": 0.1, "length": -1}, "length", ">= 0"),
        ({"kind": "sphere", "center": [0, 0, 0], "radius": 0.1, "margin": -0.01}, "margin", ">= 0"),
        ({"kind": "mesh"}, "vertices", "exactly one"),
        ({"kind": "mesh", "vertices": [[0, 0, 0]] * 4, "file": "m.stl"}, "vertices", "exactly one"),
        ({"kind": "mesh", "file": "no-such.stl"}, "file", "no such file"),
        ({"kind": "mesh", "vertices": [[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]]}, "vertices", "coplanar"),
        ({"kind": "cloud", "points": []}, "points", "non-empty"),
        ({"kind": "cloud", "points": [[0, 0, "x"]]}, "points", "numbers"),
        ({"kind": "cloud", "points": [[0, 0, 0]], "neighbours": 0}, "neighbours", "integer >= 1"),
        ({"kind": "cloud", "points": [[0, 0, 0]], "influence": 0}, "influence", "positive"),
        ({"kind": "cloud", "file": "cloud.npy"}, "file", "no such file"),
    ],
)
def test_scenario_errors_name_file_key_and_expectation(entry, key, words):
    with pytest.raises(ScenarioError) as info:
        parse_scenario(_scenario(entry), "/nowhere/bad.toml")
    assert info.value.key == f"obstacles[0].{key}"
    message = str(info.value)
    assert "/nowhere/bad.toml" in message and words in message and "\n" not in message


HEAD = (
    f'robot = "iiwa14"\nq0 = {Q0.tolist()}\n'
    "[target]\ncenter = [0.0, -0.6, 0.1]\nradius = 0.15\nangular_velocity = 0.5\n"
)


def _write_stl(path, vertices, faces):
    lines = ["solid m"]
    for f in faces:
        lines += ["facet normal 0 0 0", "outer loop"]
        lines += [f"vertex {vertices[i][0]} {vertices[i][1]} {vertices[i][2]}" for i in f]
        lines += ["endloop", "endfacet"]
    path.write_text("\n".join(lines + ["endsolid m"]) + "\n")


def test_mesh_and_cloud_files_relative_to_the_scenario(tmp_path):
    half = np.array([0.05, 0.08, 0.1])
    v = _box_vertices(half)
    faces = [(0, 1, 3), (0, 3, 2), (4, 6, 7), (4, 7, 5), (0, 4, 5), (0, 5, 1), (2, 3, 7), (2, 7, 6),
             (0, 2, 6), (0, 6, 4), (1, 5, 7), (1, 7, 3)]  # fmt: skip
    (tmp_path / "meshes").mkdir()
    _write_stl(tmp_path / "meshes" / "box.stl", v, faces)
    cloud = np.random.default_rng(0).uniform(-0.3, 0.3, (500, 3)) + [0.3, -0.3, 0.4]
    np.save(tmp_path / "cloud.npy", cloud)
    text = HEAD + (
        '[[obstacles]]\nkind = "mesh"\nfile = "meshes/box.stl"\nscale = 2.0\ncenter = [0.3, -0.3, 0.6]\n'
        '[[obstacles]]\nkind = "cloud"\nfile = "cloud.npy"\nneighbours = 4\ninfluence = 0.2\n'
    )
    (tmp_path / "s.toml").write_text(text)
    sc = load_scenario(tmp_path / "s.toml")
    mesh, pc = sc.obstacles
    assert isinstance(mesh, ConvexMesh) and isinstance(pc, PointCloud)
    np.testing.assert_allclose(np.sort(mesh.vertices, axis=0), np.sort(2 * v, axis=0))
    np.testing.assert_allclose(pc.points, cloud)
    assert (pc.neighbours, pc.influence) == (4, 0.2)
    problem = sc.control_problem()
    assert problem.build(Q0, 0.0).problem.G.shape == (problem.n_rows, 7)
    assert problem.n_rows == min(
        problem.parameters.row_budget, problem.robot.a * 5 + problem.bodies.self_pairs.shape[0]
    )
    _assert_equals_reference(problem, _states(5, 4))


# -- point clouds ------------------------------------------------------------------------
def test_cloud_rows_are_the_k_nearest_within_influence():
    rng = np.random.default_rng(5)
    robot = _iiwa()
    cloud = PointCloud(rng.uniform(-0.4, 0.4, (60, 3)) + [0.25, -0.3, 0.35], neighbours=6, influence=0.08)
    problem = ControlProblem(robot, [cloud, Sphere([0.4, -0.5, 0.5], 0.05)], TARGET)
    tick = problem.build(Q0, 0.0)
    assert problem.obstacle_count == 7  # K slots of the cloud + the sphere, whatever the cloud's size
    slots = _obstacle_slots(tick)
    cloud_rows = np.count_nonzero(tick.pairs[slots, 2] < 6)
    assert 0 < cloud_rows < robot.a * 6  # some slots empty (beyond influence), some not
    _assert_equals_reference(problem, [(Q0, 0.0), *_states(10, 6)])


def test_cloud_updates_reach_the_next_tick():
    rng = np.random.default_rng(7)
    robot = _iiwa()
    cloud = PointCloud(rng.uniform(-1, 1, (100, 3)) + [3.0, 0, 0])  # far: every row inactive
    problem = ControlProblem(robot, [cloud], TARGET)
    assert _obstacle_slots(problem.build(Q0, 0.0)).size == 0
    near = rng.uniform(-0.3, 0.3, (10_000, 3)) + [0.25, -0.3, 0.35]
    problem.stamp_horizon = 0.2  # extrapolate the measurement by up to 0.2 s (default 0.05 s)
    problem.update_obstacles(near, velocities=[0.0, 0.1, 0.0], t=0.5)
    tick = problem.build(Q0, 0.6)
    slots = _obstacle_slots(tick)
    assert slots.size == problem.n_rows  # the cloud surrounds the arm: every row is a cloud pair
    # the points moved by v (t − stamp) = 0.01 m: the witnesses are the moved points
    w = tick.witness[slots]
    moved = near + [0.0, 0.01, 0.0]
    gap = np.min(np.linalg.norm(moved[None, :, :] - w[:, None, :], axis=2), axis=1)
    assert gap.max() < 1e-12
    _assert_equals_reference(problem, [(Q0, 0.6), (Q0 + 0.1, 0.7)])


@pytest.mark.parametrize(
    "shape", ["normal", "wall", "clusters", "far", "flat", "line", "duplicates", "dense-spot", "static"]
)
def test_nearest_k_against_a_full_sort(shape):
    """The grid search finds exactly the K nearest of a full sort: spread, thin (a depth
    sensor's wall), clustered, critical points outside the cloud's box; degenerate clouds
    (exactly flat, collinear, half the points at one position, a dense spot that the index
    refines by grids of its own); points moving (and not)."""
    rng = np.random.default_rng(8)
    cloud = rng.normal(size=(2000, 3))
    if shape == "wall":
        cloud[:, 2] = 0.001 * cloud[:, 2]
    elif shape == "clusters":
        cloud = rng.normal(size=(4, 3))[rng.integers(0, 4, 2000)] + 0.02 * cloud
    elif shape == "flat":
        cloud[:, 2] = 0.25
    elif shape == "line":
        cloud[:, 1:] = [0.1, -0.2]
    elif shape == "duplicates":
        cloud[1000:] = cloud[7]
    elif shape == "dense-spot":
        cloud[:1500] = 1e-4 * cloud[:1500] + 0.3
    vel = np.zeros_like(cloud) if shape == "static" else rng.normal(size=(2000, 3))
    if shape == "duplicates":
        vel[1000:] = vel[7]
    pts = rng.normal(size=(20, 3)) * (4.0 if shape == "far" else 1.0)
    if shape == "dense-spot":
        pts[:10] = 0.3 + rng.normal(size=(10, 3)) * 1e-4
    radii = rng.uniform(0, 0.1, 20)
    K, influence, dt = 5, 0.3 if shape != "far" else 3.0, 0.01
    out, best = np.zeros((20, K, 10)), np.zeros((20, K), dtype=np.int64)
    grid = CloudGrid(cloud, vel)
    if shape == "dense-spot":
        assert grid.refined > 0  # the spot has grids of its own
    nearest_k(grid.index, dt, pts, radii, influence, out, best)
    moved = cloud + vel * dt
    found = 0
    for i in range(20):
        dist = np.linalg.norm(pts[i] - moved, axis=1)
        order = [j for j in np.argsort(dist, kind="stable") if dist[j] - radii[i] <= influence][:K]
        got = best[i, : len(order)]
        # ties (duplicated points) may be broken either way: the distances are what is exact
        np.testing.assert_allclose(dist[got], dist[order], atol=1e-12)
        assert len(set(got.tolist())) == len(order)
        if shape != "duplicates":
            np.testing.assert_array_equal(got, order)
        assert np.all(best[i, len(order) :] == -1) and np.all(np.isinf(out[i, len(order) :, 0]))
        np.testing.assert_allclose(out[i, : len(order), 0], dist[got], atol=1e-12)
        np.testing.assert_allclose(out[i, : len(order), 4:7], moved[got], atol=1e-12)
        np.testing.assert_allclose(out[i, : len(order), 7:10], vel[got], atol=0)
        found += len(order)
    assert 0 < found <= 20 * K


# -- convex meshes ----------------------------------------------------------------------
def test_mesh_of_a_box_gives_the_compiled_box_rows():
    """The EXTERNAL path (coal, in Python) and the compiled box of the same shape agree on
    every row: distance, normal, witness, G and h, outside and inside (coal's normal sign)."""
    robot, R = _iiwa(), _rotation(3)
    half, center, vel = np.array([0.06, 0.1, 0.08]), np.array([0.3, -0.3, 0.42]), np.array([0.0, -0.03, 0.01])
    mesh = ConvexMesh(_box_vertices(half), center, R, vel, margin=0.002)
    box = Box(center, half, R, vel, margin=0.002)
    pm, pb = ControlProblem(robot, [mesh], TARGET), ControlProblem(robot, [box], TARGET)
    inside = 0
    for q, t in [(Q0, 0.0), *_states(40, 9)]:
        tm, tb = pm.build(q, t), pb.build(q, t)
        np.testing.assert_array_equal(tm.pairs, tb.pairs)
        slots = _obstacle_slots(tb)
        inside += int(np.sum(tb.clearance[slots] + robot.radii[tb.pairs[slots, 1]] < 0))
        np.testing.assert_allclose(tm.clearance, tb.clearance, atol=1e-9)
        np.testing.assert_allclose(tm.witness, tb.witness, atol=1e-9)
        for key in ("G", "h"):
            np.testing.assert_allclose(
                getattr(tm.problem, key), getattr(tb.problem, key), atol=1e-7, err_msg=key
            )
    assert inside > 0, "no critical point inside the box: the sign of coal's normal inside is untested"
    asm = pm.__dict__["_assemblies"][0.0]
    n = asm.rows[asm.rows[:, 12] >= 0, NORMAL : NORMAL + 3]
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-9)


def test_mesh_rows_equal_the_polytope_reference_and_coal():
    rng = np.random.default_rng(11)
    vertices = rng.normal(size=(40, 3)) * [0.08, 0.12, 0.06]
    mesh = ConvexMesh(vertices, [0.28, -0.35, 0.3], _rotation(4))
    problem = ControlProblem(_iiwa(), [mesh], TARGET)
    _assert_equals_reference(problem, [(Q0, 0.0), *_states(12, 12)])
    # The witness is on the hull (coal distance 0) and A = witness + distance · normal.
    tick = problem.build(Q0, 0.0)
    asm = problem.__dict__["_assemblies"][0.0]
    slots = _obstacle_slots(tick)
    assert slots.size
    points = tick.kinematics.points[tick.pairs[slots, 1]]
    dist = asm.rows[slots, 0]
    np.testing.assert_allclose(
        tick.witness[slots] + dist[:, None] * asm.rows[slots, NORMAL : NORMAL + 3], points, atol=1e-9
    )
    req, res = coal.DistanceRequest(), coal.DistanceResult()
    pose = coal.Transform3s(mesh.rotation, mesh.center)
    for w in tick.witness[slots]:
        res.clear()
        d = coal.distance(mesh.hull, pose, coal.Sphere(0.0), coal.Transform3s(np.eye(3), w), req, res)
        assert abs(d) < 1e-9


def test_mesh_moves_with_update_obstacles():
    robot = _iiwa()
    v = _box_vertices(np.array([0.05, 0.05, 0.05]))
    mesh, box = ConvexMesh(v, [1.0, 1.0, 1.0]), Box([1.0, 1.0, 1.0], [0.05] * 3)
    pm, pb = ControlProblem(robot, [mesh], TARGET), ControlProblem(robot, [box], TARGET)
    for k in range(5):
        c = [0.3, -0.3 + 0.01 * k, 0.4]
        pm.update_obstacles(c, t=0.01 * k)
        pb.update_obstacles(c, t=0.01 * k)
        tm, tb = pm.build(Q0, 0.01 * k + 0.005), pb.build(Q0, 0.01 * k + 0.005)
        np.testing.assert_allclose(tm.problem.h, tb.problem.h, atol=1e-9)  # the same estimated velocity
    assert np.abs(pm.prims[0, 4:7] - [0.0, 0.0, 0.0]).max() > 0.1  # it moved at 1 m/s along y, filtered


def test_geometry_meter_measures_a_mesh_as_its_box():
    """The simulator's coal clearance (robot collision geometry ↔ obstacle) places a mesh by
    its primitive's pose: the same as the box of the same shape."""
    from rnnctl.sim.geometry import GeometryMeter

    R, c, half = _rotation(5), [0.35, -0.3, 0.5], np.array([0.05, 0.07, 0.04])
    meters = [
        GeometryMeter(ControlProblem(_iiwa(), [ob], TARGET))
        for ob in (ConvexMesh(_box_vertices(half), c, R), Box(c, half, R))
    ]
    for q, t in _states(5, 13):
        a, b = (m.distance(q, t) for m in meters)
        assert a == pytest.approx(b, abs=1e-9)


def test_estimated_velocity_is_the_filtered_difference():
    """update_obstacles without velocities: v̂_k = v̂_(k−1) + α (Δp/Δt − v̂_(k−1)), α = Δt/(τ + Δt),
    zero at the first update; the rows' −nᵀȮ uses it (the same as a sphere given v̂)."""
    robot, v, tau, dt = _iiwa(), np.array([0.1, -0.2, 0.05]), 0.05, 0.01
    problem = ControlProblem(robot, [Sphere([0.4, -0.4, 0.5], 0.05)], TARGET, velocity_filter=tau)
    alpha, est = dt / (tau + dt), np.zeros(3)
    for k in range(6):
        problem.update_obstacles(np.array([0.4, -0.4, 0.5]) + v * k * dt, t=k * dt)
        est = est if k == 0 else est + alpha * (v - est)
        np.testing.assert_allclose(problem.prims[0, 4:7], est, atol=1e-12)
    twin = ControlProblem(robot, [Sphere([0.4, -0.4, 0.5] + v * 5 * dt, 0.05, velocity=est)], TARGET)
    t = 5 * dt
    np.testing.assert_allclose(problem.build(Q0, t).problem.h, twin.build(Q0, 0.0).problem.h, atol=1e-9)


def test_batched_controller_refuses_meshes_and_clouds():
    from rnnctl.batched import BatchedController

    for ob in (PointCloud(np.ones((3, 3))), ConvexMesh(_box_vertices(np.full(3, 0.05)), [1.0, 1.0, 1.0])):
        with pytest.raises(InvalidInput, match="meshes or point clouds"):
            BatchedController(ControlProblem(_iiwa(), [ob], TARGET), 2)


def test_proximity_of_a_mesh_and_a_cloud(tmp_path):
    """Obstacle.proximity works for EXTERNAL obstacles too; a mesh read from an OBJ file."""
    half, c = np.array([0.1, 0.2, 0.3]), np.array([0.5, 0.0, 0.2])
    v = _box_vertices(half)
    faces = [(1, 2, 4), (1, 4, 3), (5, 7, 8), (5, 8, 6), (1, 5, 6), (1, 6, 2), (3, 4, 8), (3, 8, 7)]
    lines = [f"v {x} {y} {z}" for x, y, z in v] + [f"f {a} {b} {d}" for a, b, d in faces]
    (tmp_path / "box.obj").write_text("\n".join(lines) + "\n")
    mesh = ConvexMesh.from_file(tmp_path / "box.obj", center=c)
    points = np.random.default_rng(14).uniform(-0.6, 0.6, (30, 3)) + c
    got, want = mesh.proximity(points, 0.0), Box(c, half).proximity(points, 0.0)
    for a, b in zip(got, want, strict=True):  # coal's loader keeps float32 vertices (0.3 → 0.30000001)
        np.testing.assert_allclose(a, b, atol=1e-7)
    cloud = PointCloud(points[:1], neighbours=3, influence=10.0, velocity=[0.0, 0.0, 1.0])
    prox = cloud.proximity(points[:2], 0.5)
    assert prox.distance.shape == (2, 3) and prox.distance[0, 0] == pytest.approx(0.5)  # itself, moved 0.5
    np.testing.assert_allclose(prox.witness[:, 0], np.repeat(points[:1] + [0.0, 0.0, 0.5], 2, axis=0))
    assert np.all(np.isinf(prox.distance[:, 1:]))  # one point: the other slots are empty


def test_mesh_file_errors(tmp_path):
    with pytest.raises(ObstacleFileError, match="no such mesh file"):
        ConvexMesh.from_file(tmp_path / "missing.stl")
    (tmp_path / "bad.stl").write_text("not a mesh")
    with pytest.raises(ObstacleFileError):
        ConvexMesh.from_file(tmp_path / "bad.stl")
    (tmp_path / "m.txt").write_text("")
    with pytest.raises(ObstacleFileError, match="expected a mesh file"):
        ConvexMesh.from_file(tmp_path / "m.txt")


# -- bad input --------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("make", "error", "words"),
    [
        (lambda: PointCloud(np.zeros((0, 3))), EmptyPointCloud, "empty"),
        (lambda: PointCloud([]), EmptyPointCloud, "empty"),
        (lambda: PointCloud(np.zeros((5, 2))), InvalidObstacle, "shape (N, 3)"),
        (lambda: PointCloud([[0, 0, np.nan]]), InvalidObstacle, "non-finite"),
        (lambda: PointCloud(np.zeros((5, 3)), velocity=np.zeros((4, 3))), InvalidObstacle, "(5, 3)"),
        (lambda: ConvexMesh(np.zeros((3, 3))), InvalidObstacle, "V >= 4"),
        (lambda: ConvexMesh(np.full((8, 3), np.nan)), InvalidObstacle, "finite"),
        (lambda: Sphere([0, 0, 0], 0.1, margin=-1), InvalidInput, "margin"),
    ],
)
def test_bad_obstacles_raise_specific_errors(make, error, words):
    with pytest.raises(error) as info:
        make()
    assert words in str(info.value)


def test_bad_updates_raise_and_change_nothing():
    robot = _iiwa()
    cloud = PointCloud(np.zeros((4, 3)) + [1.0, 1.0, 1.0])
    sphere = Sphere([0.5, 0.5, 0.5], 0.1)
    problem = ControlProblem(robot, [sphere, cloud], TARGET)
    before, points = problem.prims.copy(), cloud.points.copy()
    bad = [
        ([[0.1, 0.2, np.nan], np.zeros((3, 3))], InvalidObstacle, "finite"),
        ([[0.1, 0.2], np.zeros((3, 3))], InvalidObstacle, "1 point(s) of 3"),
        ([[0.1, 0.2, 0.3], np.zeros((0, 3))], EmptyPointCloud, "empty"),
        ([[0.1, 0.2, 0.3], [[0.0, np.inf, 0.0]]], InvalidObstacle, "non-finite"),
        ([[0.1, 0.2, 0.3]], InvalidObstacle, "one entry per obstacle (2)"),
    ]
    for positions, error, words in bad:
        with pytest.raises(error) as info:
            problem.update_obstacles(positions)
        assert words in str(info.value)
        np.testing.assert_array_equal(problem.prims, before)
        np.testing.assert_array_equal(cloud.points, points)
    with pytest.raises(InvalidObstacle, match="t must be"):
        problem.update_obstacles([[0.1, 0.2, 0.3], np.zeros((3, 3))], t=np.nan)


def test_cli_bad_obstacle_file_is_one_line_and_exit_2(tmp_path):
    np.save(tmp_path / "empty.npy", np.zeros((0, 3)))
    cases = (
        ('kind = "cloud"\nfile = "empty.npy"', "is empty"),
        ('kind = "mesh"\nfile = "missing.stl"', "no such file"),
    )
    out = tmp_path / "o"
    for entry, words in cases:
        (tmp_path / "s.toml").write_text(HEAD + f"[[obstacles]]\n{entry}\n")
        run = subprocess.run(
            [sys.executable, "-m", "rnnctl", "simulate", str(tmp_path / "s.toml"), "--out", str(out)],
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert run.returncode == 2, run.stderr
        lines = run.stderr.strip().splitlines()
        assert len(lines) == 1 and "obstacles[0].file" in lines[0] and words in lines[0], run.stderr
        assert "s.toml" in lines[0]


# -- noise ----------------------------------------------------------------------------------
SIGMA = 1e-3  # [m] per axis, per tick
D = 0.05


@functools.cache
def _noisy_crossing(solver: str, margin: float) -> float:
    """A 0.1 m sphere crossing the iiwa's forearm at 0.15 m/s for 2 s, its centre measured each
    tick with Gaussian noise σ = 1 mm (velocity estimated, filtered): the smallest true
    clearance of the critical points to the true sphere [m]."""
    robot = _iiwa()
    c0, v = np.array([0.58, -0.4, 0.35]), np.array([-0.15, 0.0, 0.0])
    problem = ControlProblem(
        robot, [Sphere(c0, 0.1, margin=margin)], TARGET, ControlParameters(safety_distance=D)
    )
    ctl = Controller(problem, solver, 1e-3)
    rng = np.random.default_rng(1)
    q, worst = Q0.copy(), np.inf
    for k in range(2000):
        t = k * 1e-3
        problem.update_obstacles(c0 + v * t + rng.normal(0.0, SIGMA, 3), t=t)
        q = q + 1e-3 * ctl.step(q, t)
        points = robot.kinematics(q).points
        worst = min(
            worst, float(np.min(np.linalg.norm(points - (c0 + v * (t + 1e-3)), axis=1) - 0.1 - robot.radii))
        )
    return worst


@pytest.mark.parametrize("solver", ["rnn", "osqp"])
def test_margin_keeps_clearance_under_measurement_noise(solver):
    """With m = noise_margin(σ) = 4σ the true clearance stays ≥ d (the bar of the issue is
    d − 1 mm); the same run without the margin goes below d, so the run tests the noise."""
    worst = _noisy_crossing(solver, noise_margin(SIGMA))
    assert worst >= D, f"{solver}: true clearance {worst:.5f} m < d = {D} m with a 4σ margin"
    if solver == "rnn":
        bare = _noisy_crossing(solver, 0.0)
        assert bare < D - 5e-4, f"without a margin the noise should cost clearance, got {bare:.5f} m"
