"""Sphere and Cylinder obstacles: signed distance, gradient and witness points."""

from __future__ import annotations

import coal
import numpy as np
import pytest

from rnnctl.exceptions import InvalidInput, ScenarioError
from rnnctl.obstacles import Cylinder, Sphere
from rnnctl.scenario import parse_scenario

AXIS = np.array([1.0, 2.0, 2.0]) / 3.0
SPHERE = Sphere([0.1, -0.2, 0.3], 0.15, velocity=[0.01, 0.0, -0.02])
CYLINDER = Cylinder([-0.13, -0.3, 0.0], 0.15, 2.0)
TILTED = Cylinder([0.2, 0.1, 0.4], 0.1, 0.5, axis=AXIS * 3.0, velocity=[0.0, 0.03, 0.0])


def _frame(axis):
    """An orthonormal basis (e1, e2, axis)."""
    e1 = np.cross(axis, [1.0, 0.0, 0.0])
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(axis, e1), axis


def _cylinder_points(cyl: Cylinder, t: float = 0.0) -> dict[str, np.ndarray]:
    """Points outside, near a cap, near the rim and inside a cylinder (local r, h)."""
    e1, e2, ax = _frame(cyl.axis)
    c, R, H = cyl.center_at(t), cyl.radius, cyl.height / 2
    local = {
        "outside-side": (R + 0.2, 0.3 * H, 0.4),
        "outside-far": (R + 0.5, 1.7 * H, 1.3),
        "near-cap": (0.5 * R, H + 0.01, 2.0),
        "below-cap": (0.3 * R, -H - 0.05, -0.7),
        "near-rim": (R + 0.01, H + 0.02, 0.9),
        "rim-outside": (R + 0.1, -H - 0.1, 2.5),
        "inside-side": (0.9 * R, 0.1 * H, 0.2),
        "inside-cap": (0.2 * R, 0.97 * H, -1.1),
        "inside-centre-ish": (0.4 * R, -0.2 * H, 1.0),
    }
    out = {}
    for name, (r, h, phi) in local.items():
        out[name] = c + r * (np.cos(phi) * e1 + np.sin(phi) * e2) + h * ax
    return out


def _sphere_points() -> dict[str, np.ndarray]:
    c = SPHERE.center
    return {"outside": c + [0.3, 0.1, -0.2], "near": c + [0.0, 0.16, 0.0], "inside": c + [0.05, -0.03, 0.02]}


def _fd_gradient(ob, p, t, eps=1e-6):
    g = np.zeros(3)
    for k in range(3):
        dp = np.zeros(3)
        dp[k] = eps
        g[k] = (
            ob.proximity((p + dp)[None], t).distance[0, 0] - ob.proximity((p - dp)[None], t).distance[0, 0]
        ) / (2 * eps)
    return g


CASES = [(SPHERE, n, p) for n, p in _sphere_points().items()]
CASES += [(CYLINDER, n, p) for n, p in _cylinder_points(CYLINDER).items()]
CASES += [(TILTED, n, p) for n, p in _cylinder_points(TILTED, 0.7).items()]


@pytest.mark.parametrize(
    ("ob", "name", "p"), CASES, ids=[f"{type(c[0]).__name__}-{i}-{c[1]}" for i, c in enumerate(CASES)]
)
def test_gradient_matches_finite_differences(ob, name, p):
    t = 0.7 if ob is TILTED else 0.0
    prox = ob.proximity(p[None], t)
    assert prox.distance.shape == (1, 1) and prox.normal.shape == (1, 1, 3)
    n = prox.normal[0, 0]
    assert np.linalg.norm(n) == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(n, _fd_gradient(ob, p, t), atol=1e-6)
    # The witness is a surface point: at signed distance 0, and p = witness + distance * normal.
    w = prox.witness[0, 0]
    assert abs(ob.proximity(w[None], t).distance[0, 0]) < 1e-12
    np.testing.assert_allclose(w + prox.distance[0, 0] * n, p, atol=1e-12)
    assert (prox.distance[0, 0] < 0) == name.startswith("inside")
    np.testing.assert_allclose(prox.velocity[0, 0], ob.velocity)


def _coal_distance(shape, rotation, center, p):
    req, res = coal.DistanceRequest(), coal.DistanceResult()
    tiny = coal.Sphere(1e-9)
    return (
        coal.distance(
            shape,
            coal.Transform3s(rotation, center),
            tiny,
            coal.Transform3s(np.eye(3), np.asarray(p)),
            req,
            res,
        )
        + 1e-9
    )


def test_distance_matches_coal_outside():
    rng = np.random.default_rng(3)
    s = coal.Sphere(SPHERE.radius)
    for _ in range(50):
        p = SPHERE.center + rng.uniform(-1, 1, 3)
        d = SPHERE.proximity(p[None], 0.0).distance[0, 0]
        if d > 1e-3:
            assert d == pytest.approx(_coal_distance(s, np.eye(3), SPHERE.center, p), abs=1e-7)
    for cyl, t in ((CYLINDER, 0.0), (TILTED, 0.7)):
        e1, e2, ax = _frame(cyl.axis)
        rot = np.column_stack([e1, e2, ax])
        shape = coal.Cylinder(cyl.radius, cyl.height)
        points = [p for n, p in _cylinder_points(cyl, t).items() if not n.startswith("inside")]
        points += list(cyl.center_at(t) + rng.uniform(-1.5, 1.5, (60, 3)))
        checked = 0
        for p in points:
            d = cyl.proximity(np.asarray(p)[None], t).distance[0, 0]
            if d > 1e-3:
                assert d == pytest.approx(_coal_distance(shape, rot, cyl.center_at(t), p), abs=1e-6)
                checked += 1
        assert checked > 30


def test_point_on_axis_has_a_unit_normal():
    p = CYLINDER.center + [0.0, 0.0, 0.2]
    prox = CYLINDER.proximity(p[None], 0.0)
    assert prox.distance[0, 0] == pytest.approx(-0.15)
    assert np.linalg.norm(prox.normal[0, 0]) == pytest.approx(1.0)
    assert prox.normal[0, 0] @ CYLINDER.axis == pytest.approx(0.0)


def test_moving_shapes_and_reference_points():
    np.testing.assert_allclose(SPHERE.reference_points(2.0), [SPHERE.center + 2.0 * SPHERE.velocity])
    assert SPHERE.count == CYLINDER.count == 1
    assert CYLINDER.reference_points(1.0).shape == (1, 3)


@pytest.mark.parametrize(
    "bad",
    [
        lambda: Sphere([0, 0], 0.1),
        lambda: Sphere([0, 0, 0], -1.0),
        lambda: Cylinder([0, 0, 0], 0.1, 0.0),
        lambda: Cylinder([0, 0, 0], 0.1, 1.0, axis=[0, 0, 0]),
        lambda: Cylinder([0, 0, 0], 0.1, 1.0, velocity=[1, 2]),
    ],
)
def test_bad_shapes_raise(bad):
    with pytest.raises(InvalidInput):
        bad()


def _scenario(obstacle):
    return {
        "robot": "iiwa14",
        "q0": [0.0] * 7,
        "target": {"center": [0.0, -0.6, 0.1], "radius": 0.1, "angular_velocity": 0.5},
        "obstacles": [obstacle],
    }


def test_scenario_kinds():
    s = parse_scenario(
        _scenario({"kind": "cylinder", "center": [0, 0, 0], "radius": 0.1, "height": 1.0}), "x.toml"
    )
    assert isinstance(s.obstacles[0], Cylinder)
    s = parse_scenario(
        _scenario({"kind": "sphere", "center": [0, 0, 1], "radius": 0.1, "velocity": [0, 0, 1]}), "x.toml"
    )
    assert isinstance(s.obstacles[0], Sphere)


@pytest.mark.parametrize(
    ("entry", "key"),
    [
        ({"kind": "sphere", "center": [0, 0], "radius": 0.1}, "obstacles[0].center"),
        ({"kind": "sphere", "center": [0, 0, 0], "radius": -0.1}, "obstacles[0].radius"),
        ({"kind": "sphere", "center": [0, 0, 0]}, "obstacles[0].radius"),
        ({"kind": "cylinder", "center": [0, 0, 0], "radius": 0.1}, "obstacles[0].height"),
        (
            {"kind": "cylinder", "center": [0, 0, 0], "radius": 0.1, "height": 1, "axis": [0, 0, 0]},
            "obstacles[0].axis",
        ),
        (
            {"kind": "cylinder", "center": [0, 0, 0], "radius": 0.1, "height": 1, "colour": "red"},
            "obstacles[0].colour",
        ),
    ],
)
def test_scenario_errors_name_file_and_key(entry, key):
    with pytest.raises(ScenarioError) as info:
        parse_scenario(_scenario(entry), "bad.toml")
    assert info.value.key == key and "bad.toml" in str(info.value)
