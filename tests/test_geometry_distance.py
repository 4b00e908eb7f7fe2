"""CollisionClearance and SelfClearance against independent distances: point–triangle, point–box,
point–cylinder, spheres, balls and cubes of known placement, hull depths from the raw vertices."""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin
import pytest

from rnnctl.exceptions import InvalidInput, RobotModelError
from rnnctl.robot.distance import CollisionClearance, SelfClearance
from rnnctl.robot.loading import load_robot, models_dir


def _segment_distance(p, a, b):
    ab = b - a
    t = np.clip(((p - a) * ab).sum(1) / np.maximum((ab * ab).sum(1), 1e-300), 0.0, 1.0)
    return np.linalg.norm(a + t[:, None] * ab - p, axis=1)


def point_triangles_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Distance from p to each triangle (a, b, c), shapes (T, 3): inside the face, or to an edge."""
    n = np.cross(b - a, c - a)
    norm = np.linalg.norm(n, axis=1)
    ok = norm > 1e-15
    n = n / np.where(ok, norm, 1.0)[:, None]
    h = ((p - a) * n).sum(1)
    x = p - h[:, None] * n
    inside = ok.copy()
    for u, v in ((a, b), (b, c), (c, a)):
        inside &= (np.cross(v - u, x - u) * n).sum(1) >= 0
    edges = np.min(
        [_segment_distance(p, a, b), _segment_distance(p, b, c), _segment_distance(p, c, a)], axis=0
    )
    return np.where(inside, np.abs(h), edges)


_MESHES: dict[tuple[str, int], tuple[np.ndarray, np.ndarray]] = {}


def _mesh(key: tuple[str, int], g) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and triangle indices read from coal, once per (robot, geometry index)."""
    if key not in _MESHES:
        t = np.array([[g.tri_indices(k)[j] for j in range(3)] for k in range(g.num_tris)])
        _MESHES[key] = (np.array(g.vertices()), t)
    return _MESHES[key]


def independent_distance(robot, q, centre: np.ndarray, radius: float) -> float:
    """Sphere (centre, radius) to the robot's collision geometry, from first principles."""
    gm = robot.collision_model
    data, gdata = robot.model.createData(), pin.GeometryData(gm)
    pin.updateGeometryPlacements(robot.model, data, gm, gdata, q)
    best = np.inf
    for i, go in enumerate(gm.geometryObjects):
        M, g = gdata.oMg[i], go.geometry
        local = M.rotation.T @ (centre - M.translation)
        if isinstance(g, coal.BVHModelBase):
            v, t = _mesh((robot.name, i), g)
            d = point_triangles_distance(local, v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]).min()
        elif isinstance(g, coal.Box):
            d = np.linalg.norm(np.maximum(np.abs(local) - g.halfSide, 0.0))
        elif isinstance(g, coal.Cylinder):
            d = np.hypot(max(np.hypot(*local[:2]) - g.radius, 0.0), max(abs(local[2]) - g.halfLength, 0.0))
        elif isinstance(g, coal.Sphere):
            d = np.linalg.norm(local) - g.radius
        else:
            raise AssertionError(f"no independent distance for {type(g).__name__}")
        best = min(best, d)
    return best - radius


def _cases(robot, count: int, seed: int):
    """Random configurations with a sphere 3–20 cm from a random point of the moving geometry."""
    rng = np.random.default_rng(seed)
    gm = robot.collision_model
    moving = [i for i, go in enumerate(gm.geometryObjects) if go.parentJoint != 0]
    lo = np.where(np.isfinite(robot.q_min), robot.q_min, -np.pi)
    hi = np.where(np.isfinite(robot.q_max), robot.q_max, np.pi)
    data, gdata = robot.model.createData(), pin.GeometryData(gm)
    out = []
    while len(out) < count:
        q = robot.configuration(rng.uniform(lo, hi))
        pin.updateGeometryPlacements(robot.model, data, gm, gdata, q)
        anchor = gdata.oMg[int(rng.choice(moving))].translation
        direction = rng.normal(size=3)
        centre = anchor + rng.uniform(0.1, 0.3) * direction / np.linalg.norm(direction)
        if independent_distance(robot, q, centre, 0.05) > 0.03:
            out.append((q, centre))
    return out


@pytest.mark.parametrize(("name", "count"), [("panda", 12), ("z1", 4)])
def test_sphere_distance_matches_independent_computation(name, count):
    robot = load_robot(name)
    clearance = CollisionClearance(robot)
    sphere = coal.Sphere(0.05)
    for q, centre in _cases(robot, count, seed=1):
        c = clearance.distance(q, [(sphere, pin.SE3(np.eye(3), centre))])
        assert c.distance == pytest.approx(independent_distance(robot, q, centre, 0.05), abs=1e-6)
        assert np.linalg.norm(c.robot_point - c.obstacle_point) == pytest.approx(c.distance, abs=1e-6)
        assert np.linalg.norm(c.obstacle_point - centre) == pytest.approx(0.05, abs=1e-6)
        assert c.geometry in [go.name for go in robot.collision_model.geometryObjects] and c.obstacle == 0


def _one_ball_robot():
    """planar4 carrying a 0.1 m ball at its tip (a known case)."""
    model = pin.buildModelFromUrdf(str(models_dir() / "planar4.urdf"))
    gm = pin.GeometryModel()
    gm.addGeometryObject(
        pin.GeometryObject(
            "ball", 4, model.getFrameId("link4"), pin.SE3(np.eye(3), np.array([0.3, 0, 0])), coal.Sphere(0.1)
        )
    )
    return load_robot(model, geometry_model=gm, task_frame="ee", task_axes=[0, 1, 2])


def test_known_cases():
    robot = _one_ball_robot()
    clearance = CollisionClearance(robot)
    q = np.zeros(4)  # ball centre at [1.2, 0, 0]
    obstacle = coal.Sphere(0.2)
    c = clearance.distance(q, [(obstacle, pin.SE3(np.eye(3), np.array([1.2, 0.5, 0.0])))])
    assert c.distance == pytest.approx(0.2, abs=1e-9) and c.geometry == "ball"
    np.testing.assert_allclose(c.robot_point, [1.2, 0.1, 0.0], atol=1e-9)
    np.testing.assert_allclose(c.obstacle_point, [1.2, 0.3, 0.0], atol=1e-9)
    # The same obstacle object moved: placements only, no rebuild; overlap is negative.
    c = clearance.distance(q, [(obstacle, pin.SE3(np.eye(3), np.array([1.2, 0.0, 0.25])))])
    assert c.distance == pytest.approx(-0.05, abs=1e-9)
    # A rotated box and a second sphere: the nearest obstacle is named by its index.
    box = coal.Box(0.2, 0.2, 0.2)
    R = pin.utils.rotate("z", np.pi / 4)
    shapes = [
        (coal.Sphere(0.05), pin.SE3(np.eye(3), np.array([0.0, 2.0, 0.0]))),
        (box, pin.SE3(R, np.array([1.2, 0.5, 0.0]))),
    ]
    c = clearance.distance(q, shapes)
    assert c.obstacle == 1 and c.distance == pytest.approx(0.5 - 0.1 * np.sqrt(2) - 0.1, abs=1e-9)
    # The arm moves: q4 = pi/2 brings the ball to [0.9, 0.3, 0].
    c = clearance.distance(
        np.array([0, 0, 0, np.pi / 2]), [(obstacle, pin.SE3(np.eye(3), np.array([0.9, 0.8, 0.0])))]
    )
    assert c.distance == pytest.approx(0.2, abs=1e-9)


def test_bad_input():
    robot = _one_ball_robot()
    clearance = CollisionClearance(robot)
    with pytest.raises(InvalidInput, match="at least one obstacle"):
        clearance.distance(np.zeros(4), [])
    with pytest.raises(InvalidInput, match="coal geometry, pinocchio.SE3"):
        clearance.distance(np.zeros(4), [("sphere", pin.SE3.Identity())])
    with pytest.raises(InvalidInput, match="coal geometry, pinocchio.SE3"):
        clearance.distance(np.zeros(4), [(coal.Sphere(0.1), np.eye(4))])
    with pytest.raises(RobotModelError, match="no collision geometry"):
        CollisionClearance(load_robot("planar4"))


def test_hull_bound_mode_is_a_lower_bound():
    robot = load_robot("panda")
    exact, fast = CollisionClearance(robot), CollisionClearance(robot, exact=False)
    sphere = coal.Sphere(0.05)
    for q, centre in _cases(robot, 6, seed=2):
        shapes = [(sphere, pin.SE3(np.eye(3), centre))]
        e, f = exact.distance(q, shapes), fast.distance(q, shapes)
        assert e.exact and f.distance <= e.distance + 1e-9
        assert f.exact == (
            f.geometry.startswith("panda_leftfinger") or f.geometry.startswith("panda_rightfinger")
        )


# -- SelfClearance ---------------------------------------------------------------------------

_CUBE_V = [(x, y, z) for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]
_CUBE_F = [(1, 3, 4, 2), (5, 6, 8, 7), (1, 2, 6, 5), (3, 7, 8, 4), (1, 5, 7, 3), (2, 4, 8, 6)]


def _obj(path, boxes):
    """An OBJ file of axis-aligned boxes ((centre, half side) each): one mesh, concave if several."""
    lines = []
    for k, (centre, half) in enumerate(boxes):
        lines += [
            f"v {centre[0] + half * x} {centre[1] + half * y} {centre[2] + half * z}" for x, y, z in _CUBE_V
        ]
        lines += ["f " + " ".join(str(8 * k + i) for i in face) for face in _CUBE_F]
    path.write_text("\n".join(lines) + "\n")
    return path.name


def _three_links(tmp_path, first: str, last: str):
    """link1 (x slide) - link2 (z turn, a 1 cm ball) - link3 (x slide, 0.3 m further).

    Only link1-link3 is checked (the others are adjacent)."""
    return load_robot(
        _urdf(tmp_path, first, last), task_frame="link3", critical_points=[{"name": "p", "frame": "link3"}]
    )


def _urdf(tmp_path, first: str, last: str):
    joint = (
        '<joint name="{n}" type="{t}"><parent link="{p}"/><child link="{c}"/><origin xyz="{o}"/>'
        '<axis xyz="{a}"/><limit lower="-1" upper="1" velocity="1" effort="1"/></joint>'
    )
    link = '<link name="{n}"><collision><geometry>{g}</geometry></collision></link>'
    text = "".join(
        [
            '<robot name="three">',
            '<link name="base"/>',
            link.format(n="link1", g=first),
            link.format(n="link2", g='<sphere radius="0.01"/>'),
            link.format(n="link3", g=last),
            joint.format(n="j1", t="prismatic", p="base", c="link1", o="0 0 0", a="1 0 0"),
            joint.format(n="j2", t="revolute", p="link1", c="link2", o="0 0 0", a="0 0 1"),
            joint.format(n="j3", t="prismatic", p="link2", c="link3", o="0.3 0 0", a="1 0 0"),
            "</robot>",
        ]
    )
    path = tmp_path / "three.urdf"
    path.write_text(text)
    return path


def test_self_clearance_of_two_balls(tmp_path):
    from rnnctl.robot.pairs import default_pairs

    robot = _three_links(tmp_path, '<sphere radius="0.1"/>', '<sphere radius="0.05"/>')
    pairs = default_pairs(robot, cache=False)
    assert pairs.checked == (("link1", "link3"),)
    grader = SelfClearance(robot, pairs)
    for j2, j3 in [(0.0, 0.0), (0.0, -0.2), (0.0, -0.26), (0.5, -0.28), (1.0, -0.3)]:
        centre = (0.3 + j3) * np.array([np.cos(j2), np.sin(j2), 0.0])  # link3's ball, link1's at 0
        c = grader.distance(np.array([0.2, j2, j3]))  # j1 slides both: no change
        assert c.distance == pytest.approx(np.linalg.norm(centre) - 0.15, abs=1e-9)
        assert c.links == ("link1", "link3") and c.exact
    assert grader.distance(np.array([0.0, 0.0, -0.26])).distance < 0  # balls overlap by 0.11 m
    assert grader.link_distances(np.zeros(3)) == {("link1", "link3"): pytest.approx(0.15, abs=1e-9)}


def test_self_clearance_of_meshes_signed_and_concave(tmp_path):
    """Cube meshes: the depth is signed (hulls); a concave mesh around a cube is measured on the mesh."""
    first = f'<mesh filename="{_obj(tmp_path / "a.obj", [((0, 0, 0), 0.05)])}"/>'
    last = f'<mesh filename="{_obj(tmp_path / "b.obj", [((0, 0, 0), 0.05)])}"/>'
    robot = _three_links(tmp_path, first, last)
    grader = SelfClearance(robot)
    for j3, expected, exact in [(-0.17, 0.03, True), (-0.22, -0.02, False), (-0.2, 0.0, None)]:
        c = grader.distance(np.array([0.0, 0.0, j3]))  # cube faces 0.2 + j3 apart (0.3 - 0.1)
        assert c.distance == pytest.approx(expected, abs=1e-6) and exact in (None, c.exact), j3
    # link1 = two cubes at y = +-0.2 m (one concave mesh) around link3's cube: its hull holds it.
    (tmp_path / "three.urdf").unlink()
    first = (
        f'<mesh filename="{_obj(tmp_path / "c.obj", [((0.15, 0.2, 0), 0.05), ((0.15, -0.2, 0), 0.05)])}"/>'
    )
    robot = _three_links(tmp_path, first, last)
    grader = SelfClearance(robot)
    c = grader.distance(np.array([0.0, 0.0, -0.15]))  # link3's cube at x = 0.15, between the two
    assert c.distance == pytest.approx(0.2 - 0.05 - 0.05, abs=1e-6) and c.exact
    # Turned into the cube at y = +0.2: the depth is that of link1's whole hull, never less than the cube's.
    q = np.array([0.0, 0.9, -0.15])
    c = grader.distance(q)
    whole, own = _world_vertices(robot, q, 0), _world_vertices(robot, q, 2)
    cube = whole[whole[:, 1] > 0.1]  # the cube at y = +0.2 (the arm's turn keeps it there)
    assert c.distance < 0 and not c.exact
    assert -c.distance == pytest.approx(_hull_depth(whole, own), abs=1e-6)
    assert -c.distance >= _hull_depth(cube, own) - 1e-9


def _world_vertices(robot, q, i: int) -> np.ndarray:
    """Mesh vertices of collision object ``i`` in the world at ``q``, shape (V, 3)."""
    gm = robot.collision_model
    data, gdata = robot.model.createData(), pin.GeometryData(gm)
    pin.updateGeometryPlacements(robot.model, data, gm, gdata, q)
    M = gdata.oMg[i]
    return np.array(gm.geometryObjects[i].geometry.vertices()) @ M.rotation.T + M.translation


def _hull_depth(a: np.ndarray, b: np.ndarray) -> float:
    """Penetration depth of the convex hulls of two point sets: min over directions n of
    max a·n − min b·n (the support function of their Minkowski difference), sampled and refined."""
    from scipy.optimize import minimize
    from scipy.spatial import ConvexHull

    a, b = a[ConvexHull(a).vertices], b[ConvexHull(b).vertices]  # the same support functions, fewer points

    def overlap(n):
        n = n / np.linalg.norm(n)
        return (a @ n).max() - (b @ n).min()

    rng = np.random.default_rng(0)
    n = rng.normal(size=(20000, 3))
    n /= np.linalg.norm(n, axis=1)[:, None]
    h = (a @ n.T).max(0) - (b @ n.T).min(0)
    best = min(
        (
            minimize(overlap, n[k], method="Nelder-Mead", options={"xatol": 1e-10, "fatol": 1e-12})
            for k in np.argsort(h)[:5]
        ),
        key=lambda r: r.fun,
    )
    return best.fun


def test_self_clearance_on_real_meshes():
    """xArm 7 folded (link6 into link1): the depth equals the hulls' from the raw mesh vertices."""
    robot = load_robot("xarm7", critical_points=[{"name": "p", "frame": "link_eef"}])  # points: not needed
    grader = SelfClearance(robot)
    q = np.array([-0.13343, -1.060104, -0.594951, -0.183888, -1.080701, -1.220783, 0.0])
    c = grader.distance(q)
    assert c.links == ("link1", "link6") and not c.exact
    names = [go.name for go in robot.collision_model.geometryObjects]
    a, b = (_world_vertices(robot, q, names.index(g)) for g in c.geometries)
    assert -c.distance == pytest.approx(_hull_depth(a, b), abs=1e-6)  # 19.1 mm
    # The meshes themselves intersect (coal on the triangles), and every other pair is farther.
    gm = robot.collision_model
    data, gdata = robot.model.createData(), pin.GeometryData(gm)
    pin.updateGeometryPlacements(robot.model, data, gm, gdata, q)
    i, j = (names.index(g) for g in c.geometries)
    hit = coal.collide(
        gm.geometryObjects[i].geometry,
        gdata.oMg[i],
        gm.geometryObjects[j].geometry,
        gdata.oMg[j],
        coal.CollisionRequest(),
        coal.CollisionResult(),
    )
    assert hit
    others = grader.link_distances(q)
    assert min(others.values()) == pytest.approx(c.distance, abs=1e-9)


def test_self_clearance_apart_is_coal_mesh_distance():
    """At the Panda's ready posture: the smallest mesh-to-mesh distance over the allowed pairs."""
    from rnnctl.robot.pairs import default_pairs, link_tree

    robot = load_robot("panda")
    pairs = default_pairs(robot, cache=False)
    grader = SelfClearance(robot, pairs)
    gm = robot.collision_model
    links = link_tree(robot.model, gm).geometry_links
    data, gdata = robot.model.createData(), pin.GeometryData(gm)
    pin.updateGeometryPlacements(robot.model, data, gm, gdata, robot.home)
    best = np.inf
    for i in range(gm.ngeoms):
        for j in range(i + 1, gm.ngeoms):
            if links[i] != links[j] and pairs.allowed(links[i], links[j]):
                g, h = gm.geometryObjects[i].geometry, gm.geometryObjects[j].geometry
                best = min(
                    best,
                    coal.distance(
                        g, gdata.oMg[i], h, gdata.oMg[j], coal.DistanceRequest(), coal.DistanceResult()
                    ),
                )
    c = grader.distance(robot.home)
    assert c.distance == pytest.approx(best, abs=1e-6) and c.distance > 0.1 and c.exact
    with pytest.raises(RobotModelError, match="no collision geometry"):
        SelfClearance(load_robot("planar4"))
