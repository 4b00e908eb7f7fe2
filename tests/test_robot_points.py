"""Critical points generated from collision geometry: coverage, overhang, base bodies, cache.

Every catalogue arm and iiwa 14 (generated points): 100 % coverage (mesh vertices and random
true-surface samples inside the union of spheres, at random configurations) and the
overhang bars of issue 14 (p95 ≤ 1 cm, max ≤ 2 cm). The overhang measure itself is checked
on analytic cases and its distances against coal's.
"""

from __future__ import annotations

import functools
import json
import math

import coal
import numpy as np
import pinocchio as pin
import pytest

from rnnctl.exceptions import RobotModelError
from rnnctl.robot import sphere_cache
from rnnctl.robot.catalog import ARMS, installed_arms
from rnnctl.robot.coverage import coverage, surface_samples
from rnnctl.robot.critical_points import CriticalPoint
from rnnctl.robot.loading import load_robot, models_dir
from rnnctl.robot.overhang import link_overhang, overhang, union_surface
from rnnctl.robot.solids import LinkSolid, Part, link_solids
from rnnctl.robot.spheres import DEFAULT_OVERHANG, cache_key, cover_link, link_covers, points_toml, solids_for

P95_BAR, MAX_BAR = 0.01, 0.02  # issue 14, "Done means": overhang ≤ 1 cm at p95, ≤ 2 cm at max
SPACING = 0.008  # [m] overhang samples in the tests (README's table: 3 mm)
ROBOTS = [*sorted(n for n in ARMS if n in installed_arms()), "iiwa14"]


@functools.cache
def _robot(name):
    extra = {"critical_points": "generated"} if name == "iiwa14" else {}
    return load_robot(name, include_fixed=True, **extra)  # every link, the base's too


def _random_configurations(robot, count: int, seed: int):
    rng = np.random.default_rng(seed)
    lo = np.where(np.isfinite(robot.q_min), robot.q_min, -np.pi)
    hi = np.where(np.isfinite(robot.q_max), robot.q_max, np.pi)
    return [robot.configuration(rng.uniform(lo, hi)) for _ in range(count)]


@pytest.mark.parametrize("name", ROBOTS)
def test_generated_points_cover_every_arm(name):
    robot = _robot(name)
    assert robot.fixed_points.any() and not robot.fixed_points.all()
    for k, q in enumerate(_random_configurations(robot, 2, seed=len(name))):
        c = coverage(robot, q, surface_samples_per_object=300, seed=k)  # mesh vertices + samples
        assert c.share == 1.0 and c.worst == 0.0, f"{name}: {c}"


@pytest.mark.parametrize("name", ROBOTS)
def test_overhang_bars_every_arm(name):
    o = overhang(_robot(name), spacing=SPACING)
    assert o.p95 <= P95_BAR and o.max <= MAX_BAR, f"{name}: {o.p95:.4f} / {o.max:.4f} m"
    # the construction's bound (plus the measure's resolution), not only the bars
    assert o.max <= DEFAULT_OVERHANG + 1e-4 and not o.bare
    assert {lo.link for lo in o.links} == set(_robot(name).point_links)


def test_points_hang_on_the_link_they_cover():
    robot = _robot("z1")  # gripperStator names a joint frame and a body: points hang on link06
    model = robot.model
    for cp, link in zip(robot.critical_points, robot.point_links, strict=True):
        assert cp.name.rsplit("_", 1)[0] == link
        frame = model.frames[model.getFrameId(cp.frame)]
        assert (cp.link is None) == (cp.frame == link and frame.type == pin.FrameType.BODY)
    assert {cp.frame for cp in robot.critical_points if cp.link == "gripperStator"} == {"link06"}


def test_point_links_follow_frames_to_their_body():
    points = [
        CriticalPoint("joint", "panda_joint7", [0.0, 0.0, 0.05], 0.05),  # a joint frame: its child link
        CriticalPoint("fixed", "panda_joint8"),  # a fixed joint's frame: the link it hangs from
        CriticalPoint("hand", "panda_hand_tcp"),  # a body welded to the hand: itself
    ]
    robot = load_robot("panda", critical_points=points)
    assert robot.point_links == ("panda_link7", "panda_link7", "panda_hand_tcp")


def test_fixed_points_are_immovable_bodies():
    robot = _robot("panda")
    fixed = np.flatnonzero(robot.fixed_points)
    assert {robot.point_links[i] for i in fixed} == {"panda_link0"}
    for q in _random_configurations(robot, 2, seed=1):
        kin = robot.kinematics(q)
        assert np.all(kin.point_jacobians[fixed] == 0.0)
        home = robot.kinematics(robot.home)
        np.testing.assert_array_equal(kin.points[fixed], home.points[fixed])
    # a hand-written point on the base frame is accepted too (zero Jacobian, world position)
    base = load_robot("panda", critical_points=[CriticalPoint("base", "panda_link0", [0.0, 0.0, 0.1], 0.1)])
    kin = base.kinematics(base.home)
    assert base.fixed_points.tolist() == [True] and np.all(kin.point_jacobians == 0.0)
    np.testing.assert_allclose(kin.points[0], [0.0, 0.0, 0.1], atol=1e-12)
    moving = load_robot("panda")  # the default: moving links only (until the QP flags base rows)
    assert not moving.fixed_points.any() and moving.a == robot.a - len(fixed)


def test_hand_placed_panda_points_fail_the_bar():
    robot = load_robot("panda-handplaced")
    q = robot.configuration([0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796, 0.785398])
    c = coverage(robot, q)
    assert c.share < 0.5 and c.worst > 0.05
    # panda_link5 alone: its mesh reaches more than 3 cm beyond the wrist sphere (radius 0.07).
    data, gdata = robot.model.createData(), pin.GeometryData(robot.collision_model)
    pin.updateGeometryPlacements(robot.model, data, robot.collision_model, gdata, q)
    pin.updateFramePlacements(robot.model, data)
    i = robot.collision_model.getGeometryId("panda_link5_0")
    M = gdata.oMg[i]
    v = np.array(robot.collision_model.geometryObjects[i].geometry.vertices()) @ M.rotation.T + M.translation
    centres = np.array([data.oMf[f].translation for f in robot.point_frame_ids])
    gap = (np.linalg.norm(v[:, None] - centres[None], axis=2) - robot.radii).min(axis=1)
    assert gap.max() > 0.03


def _primitive_model():
    """planar4's chain carrying one of each coal primitive, placed off its joint axes."""
    model = pin.buildModelFromUrdf(str(models_dir() / "planar4.urdf"))
    gm = pin.GeometryModel()
    tilt = pin.SE3(pin.utils.rotate("y", 0.7) @ pin.utils.rotate("x", 0.3), np.array([0.15, 0.02, -0.01]))
    shapes = [
        (1, coal.Box(0.3, 0.08, 0.05)),
        (2, coal.Cylinder(0.04, 0.28)),
        (3, coal.Capsule(0.03, 0.25)),
        (4, coal.Sphere(0.05)),
        (4, coal.Cone(0.04, 0.12)),
        (4, coal.Ellipsoid(0.06, 0.03, 0.02)),
    ]
    for k, (joint, shape) in enumerate(shapes):
        frame = model.getFrameId(f"link{joint}")
        gm.addGeometryObject(pin.GeometryObject(f"shape{k}", joint, frame, tilt, shape))
    return model, gm


@functools.cache
def _primitive_robot(bound: float = DEFAULT_OVERHANG):
    model, gm = _primitive_model()
    return load_robot(model, geometry_model=gm, task_frame="ee", task_axes=[0, 1, 2], overhang=bound)


def test_primitives_covered_on_their_true_surfaces():
    robot = _primitive_robot()
    assert {cp.frame for cp in robot.critical_points} == {"link1", "link2", "link3", "link4"}
    for k, q in enumerate(_random_configurations(robot, 3, seed=5)):
        c = coverage(robot, q, surface_samples_per_object=2000, seed=k)
        assert c.share == 1.0 and c.worst == 0.0, c  # analytic samples, not the polyhedra
    o = overhang(robot, spacing=0.003)
    assert o.max <= DEFAULT_OVERHANG + 1e-4 and o.p95 <= P95_BAR


def test_overhang_bound_trades_points_for_tightness():
    tight, loose = _primitive_robot(), _primitive_robot(0.02)
    assert loose.a < tight.a
    o_tight, o_loose = overhang(tight, spacing=0.003), overhang(loose, spacing=0.003)
    assert o_loose.max <= 0.02 + 1e-4 and o_loose.p95 > o_tight.p95
    assert coverage(loose, loose.home, surface_samples_per_object=1000).share == 1.0


def _solid(shape: coal.CollisionGeometry, at=(0.0, 0.0, 0.0)) -> LinkSolid:
    return LinkSolid("body", 0, 0, [Part("shape", shape, pin.SE3(np.eye(3), np.array(at, dtype=float)))])


def _icosphere(radius: float, levels: int) -> coal.BVHModelOBBRSS:
    """A sphere mesh through coal (vertices on the sphere), as URDF meshes are."""
    t = (1 + 5**0.5) / 2
    v = np.array([[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t], [0, -1, -t],
                  [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]], dtype=float)  # fmt: skip
    f = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
                  [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8],
                  [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]])  # fmt: skip
    for _ in range(levels):
        mids, faces = {}, []
        verts = list(v)
        for a, b, c in f:
            m = []
            for i, j in ((a, b), (b, c), (c, a)):
                key = (min(i, j), max(i, j))
                if key not in mids:
                    mids[key] = len(verts)
                    verts.append((verts[i] + verts[j]) / 2)
                m.append(mids[key])
            faces += [[a, m[0], m[2]], [b, m[1], m[0]], [c, m[2], m[1]], m]
        v, f = np.array(verts), np.array(faces)
    v = radius * v / np.linalg.norm(v, axis=1, keepdims=True)
    mesh = coal.BVHModelOBBRSS()
    mesh.beginModel(len(f), len(v))
    mesh.addVertices(v)
    mesh.addTriangles(f.astype(np.int64))
    mesh.endModel()
    return mesh


@pytest.mark.parametrize("kind", ["primitive", "mesh"])
def test_overhang_of_a_sphere_over_a_sphere_is_analytic(kind):
    # A sphere of radius a covered by one of radius R whose centre is e away: on the cover,
    # d = |x − o| has d² uniform on [(R − e)², (R + e)²] (uniform in cos θ), overhang d − a.
    a, R, e = 0.05, 0.07, 0.012
    geometry = coal.Sphere(a) if kind == "primitive" else _icosphere(a, 4)
    sag = 0.0 if kind == "primitive" else a * (1 - math.cos(math.radians(2.4)))  # facets of 4 levels
    values = link_overhang(_solid(geometry), np.array([[e, 0.0, 0.0]]), np.array([R]), spacing=0.0015)
    lo, hi = (R - e) ** 2, (R + e) ** 2
    p95 = math.sqrt(lo + 0.95 * (hi - lo)) - a
    mean = 2 / 3 * ((R + e) ** 3 - (R - e) ** 3) / (hi - lo) - a
    assert values.max() == pytest.approx(R + e - a, abs=2e-5 + sag)
    assert np.percentile(values, 95) == pytest.approx(p95, abs=1e-4 + sag)
    assert values.mean() == pytest.approx(mean, abs=1e-4 + sag)


def test_overhang_box_under_a_sphere_and_the_union_surface():
    # A box (half sides h) under a sphere of radius R at its centre: the farthest point of
    # the sphere is on the axis of the thinnest side, R − h_min beyond; none is inside.
    h = np.array([0.03, 0.045, 0.06])
    R = 0.08
    values = link_overhang(_solid(coal.Box(*(2 * h))), np.zeros((1, 3)), np.array([R]), spacing=0.001)
    assert (
        values.max() == pytest.approx(R - h.min(), abs=1e-5) and values.min() > R - np.linalg.norm(h) - 1e-9
    )
    # two spheres overlapping by a cap of height R − D/2 each: that cap is off the union's surface
    D = 0.06
    kept = len(union_surface(np.array([[0.0, 0, 0], [D, 0, 0]]), np.array([R, R]), 0.001))
    alone = len(union_surface(np.zeros((1, 3)), np.array([R]), 0.001))
    assert kept / (2 * alone) == pytest.approx(1 - (R - D / 2) / (2 * R), abs=2e-3)
    # a point inside the geometry has no overhang: a sphere inside the box
    assert np.all(link_overhang(_solid(coal.Box(*(2 * h))), np.zeros((1, 3)), np.array([0.02]), 0.002) == 0.0)


def test_signed_distance_agrees_with_coal_and_sampling():
    robot = _robot("panda")
    rng = np.random.default_rng(0)
    request = coal.DistanceRequest()
    request.gjk_tolerance = 1e-9
    point, identity = coal.Sphere(0.0), coal.Transform3s()
    solids = link_solids(robot.model, robot.collision_model)
    for solid in [solids[2], solids[8], *link_solids(*_primitive_model())]:
        lo, hi = solid.bounds()
        samples = lo - 0.02 + rng.uniform(size=(300, 3)) * (hi - lo + 0.04)
        sd = solid.signed_distance(samples)
        assert (sd < 0).sum() > 10  # the box around the link holds points inside it
        for part in solid.parts:
            mine = part.signed_distance(samples)
            local = (samples - part.placement.translation) @ part.placement.rotation
            ref = np.array(
                [
                    coal.distance(
                        point,
                        coal.Transform3s(np.eye(3), x),
                        part.geometry,
                        identity,
                        request,
                        coal.DistanceResult(),
                    )  # fmt: skip
                    for x in local
                ]
            )
            if part.is_mesh:  # coal reads a mesh as a triangle soup: the unsigned distance
                np.testing.assert_allclose(np.abs(mine), ref, atol=1e-6)
                continue
            outside = ref > 0  # GJK: exact outside
            np.testing.assert_allclose(mine[outside], ref[outside], atol=1e-6)
            # inside, coal's EPA is off by up to 1.2 cm near a cylinder's caps: dense samples
            # of the true surface instead (the depth is their least distance, to sampling error)
            dense = surface_samples(part.geometry, 200_000, rng)
            for x, d in zip(local[~outside], mine[~outside], strict=True):
                brute = np.linalg.norm(dense - x, axis=1).min()
                assert d < 0 and -d <= brute + 1e-9 and brute + d < 1.5e-3


def test_cache_keeps_and_replaces_links(tmp_path, monkeypatch):
    monkeypatch.setenv("RNNCTL_CACHE_DIR", str(tmp_path))
    model, full = _primitive_model()
    gm = pin.GeometryModel()
    for go in full.geometryObjects[:2]:  # the box and the cylinder: two links
        gm.addGeometryObject(go)
    first = link_covers(model, gm)
    files = sorted((tmp_path / "spheres").glob("*.json"))
    assert all(c.generated for c in first) and len(files) == len(first) == 2
    again = link_covers(model, gm)
    assert not any(c.generated for c in again)
    for a, b in zip(first, again, strict=True):
        np.testing.assert_array_equal(a.centres, b.centres)
        np.testing.assert_array_equal(a.radii, b.radii)
    files[0].write_text("{not json")
    assert sum(c.generated for c in link_covers(model, gm)) == 1
    assert json.loads(files[0].read_text())["radii"]  # written again, whole
    solid = first[0].solid  # other parameters, another key
    assert len({cache_key(solid), cache_key(solid, 0.015), cache_key(solid, spacing=0.02)}) == 3
    monkeypatch.setenv("RNNCTL_CACHE_DIR", "off")
    assert all(c.generated for c in link_covers(model, gm)) and len(files) == 2


def test_shipped_spheres_are_current():
    # load_robot finds every link of the shipped set in the shipped data (no generation at load)
    shipped = sphere_cache.shipped()
    for name in ROBOTS:
        robot = _robot(name)
        for solid in solids_for(robot.model, robot.collision_model):
            assert cache_key(solid) in shipped, f"{name} {solid.link}: run tools/sphere_data.py"
    # and the shipped data is what the generator gives now (two small links afresh)
    for name, link in (("ur5", "wrist_3_link"), ("panda", "panda_leftfinger")):
        robot = _robot(name)
        (solid,) = [s for s in solids_for(robot.model, robot.collision_model) if s.link == link]
        entry = shipped[cache_key(solid)]
        centres, radii = cover_link(solid)
        np.testing.assert_allclose(centres, np.array(entry["centres"]), atol=1e-12)
        np.testing.assert_allclose(radii, np.array(entry["radii"]), atol=1e-12)


def test_generated_point_jacobians_match_finite_differences():
    robot = _robot("kinova")  # continuous joints: q has 9 coordinates, θ̇ has 6
    h = 1e-6
    for q in _random_configurations(robot, 2, seed=3):
        kin = robot.kinematics(q)
        J = kin.point_jacobians.copy()
        for j in range(robot.n):
            e = np.zeros(robot.n)
            e[j] = h
            plus = robot.kinematics(robot.integrate(q, e, 1.0)).points.copy()
            minus = robot.kinematics(robot.integrate(q, -e, 1.0)).points.copy()
            np.testing.assert_allclose(J[:, :, j], (plus - minus) / (2 * h), atol=1e-7)


def test_points_toml_is_exact():
    robot = _robot("z1")
    text = points_toml(robot.critical_points, "header")
    assert text.startswith("# header\n") and "-0.000000" not in text and 'link = "gripperStator"' in text
    pasted = load_robot("z1", critical_points=list(robot.critical_points))
    assert pasted.point_links == robot.point_links
    assert coverage(pasted, pasted.home).share == 1.0
    assert overhang(pasted, spacing=0.01).max <= DEFAULT_OVERHANG + 1e-4


def test_bad_link_and_parameters():
    with pytest.raises(RobotModelError, match="is not a link on the joint"):
        load_robot("z1", critical_points=[CriticalPoint("p", "link06", [0, 0, 0], 0.1, "link02")])
    with pytest.raises(RobotModelError, match="overhang"):
        load_robot("z1", overhang=-0.01)


def test_no_geometry_no_points():
    with pytest.raises(RobotModelError, match="no collision geometry"):
        load_robot("planar4", critical_points="generated")
