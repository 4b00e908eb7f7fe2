"""planar4: Pinocchio kinematics vs finite differences, URDF generator, limits, errors."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from rnnctl.exceptions import InvalidFrame, RobotModelError
from rnnctl.robot import load_robot
from rnnctl.robot.loading import models_dir

FD_STEP = 1e-6


@pytest.fixture(scope="module")
def robot():
    return load_robot("planar4")


def _fd_jacobian(fun, q: np.ndarray, h: float = FD_STEP) -> np.ndarray:
    """Central differences of fun(q) (any shape) along each joint; result (..., n)."""
    cols = []
    for j in range(q.size):
        e = np.zeros_like(q)
        e[j] = h
        cols.append((fun(q + e) - fun(q - e)) / (2 * h))
    return np.stack(cols, axis=-1)


def test_shapes(robot):
    kin = robot.kinematics(np.zeros(4))
    assert (robot.n, robot.m, robot.a) == (4, 2, 7)
    assert kin.x.shape == (2,)
    assert kin.J.shape == (2, 4)
    assert kin.points.shape == (7, 2)
    assert kin.point_jacobians.shape == (7, 2, 4)


def test_jacobians_match_finite_differences(robot):
    rng = np.random.default_rng(20190101)
    for _ in range(12):
        q = rng.uniform(-3.0, 3.0, size=4)
        kin = robot.kinematics(q)
        # Copy: kinematics() may return views of the shared Pinocchio data.
        J, Ja = kin.J.copy(), kin.point_jacobians.copy()
        J_fd = _fd_jacobian(lambda qq: robot.kinematics(qq).x.copy(), q)
        Ja_fd = _fd_jacobian(lambda qq: robot.kinematics(qq).points.copy(), q)
        np.testing.assert_allclose(J, J_fd, atol=1e-7, rtol=0)
        np.testing.assert_allclose(Ja, Ja_fd, atol=1e-7, rtol=0)


def test_kinematics_outputs_are_not_aliased(robot):
    """A second call must not change arrays returned by a first one."""
    k1 = robot.kinematics(np.zeros(4))
    x1, p1 = k1.x.copy(), k1.points.copy()
    robot.kinematics(np.array([1.0, -0.5, 0.3, 0.2]))
    np.testing.assert_array_equal(k1.x, x1)
    np.testing.assert_array_equal(k1.points, p1)


def test_closed_form_positions(robot):
    """Against the planar closed form: link i of 0.3 m at cumulative angle θ1+…+θi."""
    rng = np.random.default_rng(7)
    for _ in range(10):
        q = rng.uniform(-3.0, 3.0, size=4)
        phi = np.cumsum(q)
        u = np.stack([np.cos(phi), np.sin(phi)], axis=1)  # link directions
        joints = np.vstack([np.zeros(2), np.cumsum(0.3 * u, axis=0)])  # joint1..4 origins, ee
        expected = []
        for i in range(4):
            if i > 0:
                expected.append(joints[i])  # A2, A4, A6 at joints 2-4
            expected.append(joints[i] + 0.15 * u[i])  # A1, A3, A5, A7 at link middles
        kin = robot.kinematics(q)
        np.testing.assert_allclose(kin.points, np.array(expected), atol=1e-12)
        np.testing.assert_allclose(kin.x, joints[4], atol=1e-12)


def test_positions_at_zero(robot):
    kin = robot.kinematics(np.zeros(4))
    np.testing.assert_allclose(kin.points[:, 0], 0.15 * np.arange(1, 8), atol=1e-12)
    np.testing.assert_allclose(kin.points[:, 1], 0.0, atol=1e-12)
    np.testing.assert_allclose(kin.x, [1.2, 0.0], atol=1e-12)
    assert [cp.name for cp in robot.critical_points] == [f"A{i}" for i in range(1, 8)]


def test_shipped_urdf_equals_generator():
    from rnnctl.models.planar import planar_urdf

    shipped = (models_dir() / "planar4.urdf").read_text()
    assert shipped == planar_urdf()


def test_limits_read_from_urdf(robot):
    np.testing.assert_array_equal(robot.q_min, -3.0 * np.ones(4))
    np.testing.assert_array_equal(robot.q_max, 3.0 * np.ones(4))
    np.testing.assert_array_equal(robot.v_max, np.ones(4))
    root = ET.parse(models_dir() / "planar4.urdf").getroot()
    limits = [j.find("limit") for j in root.iter("joint") if j.get("type") == "revolute"]
    assert len(limits) == 4
    for lim in limits:
        assert float(lim.get("lower")) == -3.0
        assert float(lim.get("upper")) == 3.0
        assert float(lim.get("velocity")) == 1.0


def test_generator_parameters_reach_the_model(tmp_path):
    from rnnctl.models.planar import planar_urdf

    (tmp_path / "arm.urdf").write_text(planar_urdf(n_links=3, link_length=0.5, q_max=2.0, v_max=0.5))
    (tmp_path / "arm.toml").write_text(
        'urdf = "arm.urdf"\ntask_frame = "ee"\ntask_axes = [0, 1]\n'
        '[[critical_points]]\nname = "A1"\nframe = "link1"\noffset = [0.25, 0.0, 0.0]\n'
    )
    r = load_robot(tmp_path / "arm.toml")
    assert r.n == 3
    np.testing.assert_array_equal(r.q_max, [2.0] * 3)
    np.testing.assert_array_equal(r.v_max, [0.5] * 3)
    kin = r.kinematics(np.zeros(3))
    np.testing.assert_allclose(kin.x, [1.5, 0.0], atol=1e-12)
    np.testing.assert_allclose(kin.points, [[0.25, 0.0]], atol=1e-12)
    with pytest.raises(ValueError):
        planar_urdf(n_links=0)


def test_unknown_robot_name():
    with pytest.raises(RobotModelError, match="planar4"):
        load_robot("no-such-robot")


def test_missing_spec_file(tmp_path):
    with pytest.raises(RobotModelError, match="does not exist"):
        load_robot(tmp_path / "nope.toml")


def test_missing_urdf(tmp_path):
    (tmp_path / "r.toml").write_text(
        'urdf = "missing.urdf"\ntask_frame = "ee"\n[[critical_points]]\nname = "A1"\nframe = "link1"\n'
    )
    with pytest.raises(RobotModelError, match="missing.urdf"):
        load_robot(tmp_path / "r.toml")


def test_malformed_urdf(tmp_path):
    (tmp_path / "bad.urdf").write_text("<robot name='x'><link>")
    (tmp_path / "r.toml").write_text(
        'urdf = "bad.urdf"\ntask_frame = "ee"\n[[critical_points]]\nname = "A1"\nframe = "link1"\n'
    )
    with pytest.raises(RobotModelError):
        load_robot(tmp_path / "r.toml")


@pytest.mark.parametrize("where", ["critical_point", "task_frame"])
def test_unknown_frame_lists_valid_frames(tmp_path, where):
    urdf = models_dir() / "planar4.urdf"
    cp_frame, task_frame = ("nosuchframe", "ee") if where == "critical_point" else ("link1", "nosuchframe")
    (tmp_path / "r.toml").write_text(
        f'urdf = "{urdf}"\ntask_frame = "{task_frame}"\n'
        f'[[critical_points]]\nname = "A1"\nframe = "{cp_frame}"\n'
    )
    with pytest.raises(InvalidFrame) as info:
        load_robot(tmp_path / "r.toml")
    msg = str(info.value)
    assert "nosuchframe" in msg
    for frame in ("base", "link1", "link4", "ee", "joint1"):
        assert frame in msg
    assert info.value.frame == "nosuchframe"
    assert "ee" in info.value.valid
    assert isinstance(info.value, RobotModelError)
