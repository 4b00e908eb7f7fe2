"""load_robot from names, spec files, URDFs, Pinocchio models and RobotWrappers; spec checks at entry."""

from __future__ import annotations

import math
import re
import tomllib

import numpy as np
import pinocchio as pin
import pytest

from rnnctl import Controller, ControlProblem, FixedPoint
from rnnctl.cli import main
from rnnctl.exceptions import InvalidFrame, RobotModelError
from rnnctl.robot.build import AmbiguousTaskFrame
from rnnctl.robot.catalog import ARMS, installed_arms
from rnnctl.robot.loading import (
    available_robots,
    installed_package_file,
    load_robot,
    models_dir,
    package_dirs,
)
from rnnctl.robot.spec import RobotSpecError

ERD = "example-robot-data"

#: name -> (nq, nv, task frame) as a user of each arm expects them.
EXPECTED = {
    "panda": (7, 7, "panda_hand_tcp"),
    "ur3": (6, 6, "tool0"),
    "ur5": (6, 6, "tool0"),
    "ur10": (6, 6, "tool0"),
    "kinova": (9, 6, "j2s6s200_end_effector"),
    "z1": (6, 6, "link06"),
    "xarm7": (7, 7, "link_eef"),
    "so101": (5, 5, "gripper_frame_link"),
}


def _erd(path: str):
    return installed_package_file(ERD, "robots/" + path)


def test_every_listed_arm_is_installed_and_catalogued():
    assert set(EXPECTED) == set(ARMS)
    assert set(installed_arms()) == set(ARMS)
    assert set(available_robots()) >= set(ARMS) | {"planar4", "iiwa14", "panda", "panda-handplaced"}


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_catalogue_arm(name):
    r = load_robot(name)
    nq, nv, frame = EXPECTED[name]
    assert (r.nq, r.n, r.task_frame, r.m) == (nq, nv, frame, 3)
    assert r.collision_model is not None and r.a > 0
    theta = r.joint_angles(r.home)
    assert np.all((theta >= r.q_min) & (theta <= r.q_max)), "home must lie inside the joint limits"
    kin = r.kinematics(r.home)
    assert np.all(np.isfinite(kin.x)) and np.all(np.isfinite(kin.J))


def test_homes_from_srdf_and_catalogue():
    panda = load_robot("panda")
    np.testing.assert_allclose(panda.home, [0, -0.785398, 0, -2.35619, 0, 1.5707, 0.785398])
    kinova = load_robot("kinova")  # SRDF "arm_up"; joint 3 = -1.5707 lies outside [0.33, 5.95]
    theta = kinova.joint_angles(kinova.home)
    np.testing.assert_allclose(theta, [1.5707, 2.618, -1.5707 + 2 * math.pi, 3.1415, 2.618, 0.0], atol=1e-4)
    assert not np.all(kinova.joint_angles(kinova.neutral()) >= kinova.q_min)  # why it needs a home
    z1 = load_robot("z1")
    np.testing.assert_allclose(z1.home, [0, 0.26178, -0.26178, 0, 0, 0])
    assert load_robot("ur3").source.name == "ur3_robot.urdf"


def test_locked_joints_leave_the_model():
    assert "jointGripper" not in load_robot("z1").joint_names
    assert load_robot("panda").joint_names == [f"panda_joint{i}" for i in range(1, 8)]
    assert load_robot("kinova").bounded.tolist() == [False, True, True, False, True, False]


def test_z1_ambiguous_frame_lists_candidates():
    with pytest.raises(InvalidFrame) as info:
        load_robot("z1", task_frame="gripperStator")
    msg = str(info.value)
    assert "ambiguous" in msg and "2 frames share that name" in msg and "link06" in msg
    assert info.value.frame == "gripperStator"


def test_unknown_robot_lists_the_available_names():
    with pytest.raises(RobotModelError) as info:
        load_robot("ur7")
    for name in ("planar4", "panda", "ur5", "kinova", "z1", "xarm7"):
        assert name in str(info.value)


def test_urdf_path_default_task_frame_is_the_chain_end_or_refused_with_candidates():
    iiwa = load_robot(models_dir() / "iiwa14.urdf")  # a serial chain with one end link
    assert iiwa.task_frame == "flange" == load_robot("iiwa14").task_frame
    with pytest.raises(AmbiguousTaskFrame) as info:  # the Kinova's two finger tips beside its end effector
        load_robot(_erd("kinova_description/robots/kinova.urdf"))
    assert "j2s6s200_end_effector" in info.value.candidates and len(info.value.candidates) == 3
    with pytest.raises(AmbiguousTaskFrame) as info:  # ee_link and tool0 both end the chain
        load_robot(_erd("ur_description/urdf/ur5_robot.urdf"))
    assert info.value.candidates == ["ee_link", "tool0"] and "candidates: ee_link, tool0" in str(info.value)
    assert info.value.key == "task_frame"
    with pytest.raises(AmbiguousTaskFrame, match=r"end joints panda_finger_joint1, panda_finger_joint2"):
        load_robot(_erd("panda_description/urdf/panda.urdf"))  # fingers unlocked: two chain ends
    with pytest.raises(AmbiguousTaskFrame) as info:  # fingers locked: fixed links branch off the hand
        load_robot(
            _erd("panda_description/urdf/panda.urdf"),
            locked_joints=["panda_finger_joint1", "panda_finger_joint2"],
        )
    assert set(info.value.candidates) == {"panda_leftfinger", "panda_rightfinger", "panda_hand_tcp"}
    r = load_robot(_erd("ur_description/urdf/ur5_robot.urdf"), task_frame="tool0")
    assert r.task_frame == "tool0" and r.n == 6


def test_joints_keeps_only_the_named_joints_and_locks_the_rest_at_home():
    full = load_robot("panda")
    kept = ["panda_joint1", "panda_joint2", "panda_joint4"]
    r = load_robot("panda", joints=kept)
    assert r.joint_names == kept and r.n == 3
    np.testing.assert_allclose(r.home, full.home[[0, 1, 3]])
    # the locked joints sit at the SRDF home: the same posture gives the same task point
    np.testing.assert_allclose(r.kinematics(r.home).x, full.kinematics(full.home).x, atol=1e-12)
    ur5 = load_robot("ur5")  # its home is a vector of the 6 joints: the locked ones stay there
    ur = load_robot("ur5", joints=["shoulder_pan_joint", "elbow_joint"])
    np.testing.assert_allclose(ur.kinematics(ur.home).x, ur5.kinematics(ur5.home).x, atol=1e-12)
    urdf = _erd("ur_description/urdf/ur5_robot.urdf")
    two = load_robot(urdf, task_frame="tool0", joints=["shoulder_lift_joint", "elbow_joint"])
    q = np.zeros(6)  # no home given: the others at 0 (inside their limits)
    q[1:3] = -0.4, 0.7
    np.testing.assert_allclose(two.kinematics(q[1:3]).x, ur5.kinematics(q).x, atol=1e-12)
    with pytest.raises(RobotSpecError, match=r"\[joints\] joints \['nope'\] do not exist.*panda_joint7"):
        load_robot("panda", joints=["nope"])
    with pytest.raises(RobotSpecError, match=r"both kept .* and locked"):
        load_robot("panda", joints=["panda_finger_joint1"])


def test_limit_overrides_are_applied_and_validated():
    base = load_robot("panda")
    r = load_robot("panda", position_limits={"panda_joint1": [-1.0, 1.0]}, velocity_limits=[0.5] * 7)
    assert (r.q_min[0], r.q_max[0]) == (-1.0, 1.0)
    np.testing.assert_array_equal(r.q_min[1:], base.q_min[1:])
    np.testing.assert_array_equal(r.v_max, np.full(7, 0.5))
    np.testing.assert_array_equal(base.v_max, load_robot("panda").v_max)  # nothing shared changed
    problem = ControlProblem(r, [], FixedPoint(r.kinematics(r.home).x + [0.3, 0.0, 0.0]))
    qdot = Controller(problem, "rnn", 1e-3).step(r.home, 0.0)
    assert np.all(np.abs(qdot) <= 0.5 + 1e-12) and np.abs(qdot).max() > 0.4  # the new limit binds
    bad = [
        (dict(velocity_limits=[1.0, 2.0]), "velocity_limits", "expected 7 entries, one per joint"),
        (dict(velocity_limits={"panda_joint1": 0.0}), "velocity_limits", "positive finite"),
        (dict(position_limits={"panda_joint1": [1.0, -1.0]}), "position_limits", "lower < upper"),
        (dict(position_limits=[[0.0, np.nan]] * 7), "position_limits", "entry 0"),
        (dict(position_limits={"nope": [0.0, 1.0]}), "position_limits", "'nope' is not a joint"),
        (dict(position_limits=[[-1.0, 1.0, 2.0]] * 7), "position_limits", "[lower, upper]"),
        (dict(velocity_limits="fast"), "velocity_limits", "a list (one entry per joint) or a table"),
    ]
    for kw, key, words in bad:
        with pytest.raises(RobotSpecError) as info:
            load_robot("panda", **kw)
        assert info.value.key == key and words in str(info.value), str(info.value)


def test_spec_file_keys_joints_and_limits(tmp_path):
    spec = tmp_path / "p.toml"
    spec.write_text(
        'urdf = { package = "example-robot-data", path = "robots/ur_description/urdf/ur5_robot.urdf" }\n'
        'task_frame = "tool0"\njoints = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint"]\n'
        "velocity_limits = [1.0, 1.5, 2.0]\n[position_limits]\nelbow_joint = [-2.0, 2.0]\n"
    )
    r = load_robot(spec)
    assert r.n == 3 and r.v_max.tolist() == [1.0, 1.5, 2.0] and (r.q_min[2], r.q_max[2]) == (-2.0, 2.0)


def test_pinocchio_model_and_robot_wrapper():
    urdf = _erd("ur_description/urdf/ur5_robot.urdf")
    model = pin.buildModelFromUrdf(str(urdf))
    geom = pin.buildGeomFromUrdf(
        model, str(urdf), pin.GeometryType.COLLISION, package_dirs=package_dirs(urdf)
    )
    reference = load_robot("ur5")
    r = load_robot(model, geometry_model=geom, task_frame="tool0")
    assert [(p.frame, p.radius) for p in r.critical_points] == [
        (p.frame, p.radius) for p in reference.critical_points
    ]
    wrapper = pin.RobotWrapper.BuildFromURDF(str(urdf), package_dirs(urdf))
    r = load_robot(wrapper, task_frame="tool0", task_offset=[0.0, 0.0, 0.1])
    q = reference.home
    np.testing.assert_allclose(
        r.kinematics(q).x,
        reference.kinematics(q).frame_position + reference.kinematics(q).frame_rotation @ [0, 0, 0.1],
        atol=1e-12,
    )
    with pytest.raises(RobotSpecError, match="no collision geometry"):
        load_robot(model, task_frame="tool0")  # no geometry: points cannot be generated
    with pytest.raises(RobotModelError, match="expected a robot name"):
        load_robot(42)


@pytest.mark.parametrize(
    ("overrides", "key", "message"),
    [
        ({"task_offset": [math.nan, 0, 0]}, "task_offset", "expected 3 finite numbers [m], got [nan, 0, 0]"),
        ({"task_offset": [0.0, 0.0]}, "task_offset", "expected 3 finite numbers [m], got [0.0, 0.0]"),
        ({"task_axes": [0, 3]}, "task_axes", "expected a list of integers among 0, 1, 2"),
        ({"point_spacing": -0.1}, "point_spacing", "expected a positive number [m], got -0.1"),
        ({"point_spacing": math.inf}, "point_spacing", "expected a finite number [m], got inf"),
        ({"home": [0.0] * 5}, "home", "must be 6 coordinates or 6 joint angles"),
        ({"home": [0.0, 0.0, 4.0, 0.0, 0.0, 0.0]}, "home", "'elbow_joint' at 4 rad is outside its limits"),
        ({"locked_joints": ["wrist"]}, "locked_joints", "joint 'wrist' does not exist in the model"),
        ({"locked_joints": ["wrist_3_joint"], "locked_positions": [True]}, "locked_positions", "finite"),
        (
            {"extra_points": [{"name": "x", "frame": "tool0", "radius": math.nan}]},
            "extra_points[0].radius",
            "nan",
        ),
        (
            {"critical_points": [{"name": "x", "frame": "tool0", "size": 1}]},
            "critical_points[0].size",
            "unknown",
        ),
    ],
)
def test_bad_overrides_name_the_key(overrides, key, message):
    with pytest.raises(RobotSpecError) as info:
        load_robot("ur5", **overrides)
    assert info.value.key == key
    assert f"[{key}]" in str(info.value) and message in str(info.value)


def _spec(tmp_path, text: str):
    path = tmp_path / "arm.toml"
    path.write_text(f'urdf = "{models_dir() / "iiwa14.urdf"}"\ntask_frame = "flange"\n' + text)
    return path


@pytest.mark.parametrize(
    ("text", "key", "message"),
    [
        ("task_offset = [nan, 0, 0]\n", "task_offset", "expected 3 finite numbers [m], got [nan, 0, 0]"),
        ("task_offset = [0, inf, 0]\n", "task_offset", "got [0, inf, 0]"),
        ('task_offset = ["a", 0, 0]\n', "task_offset", "expected 3 finite numbers"),
        ("point_spacing = true\n", "point_spacing", "expected a finite number [m], got true"),
        ("critical_points = 3\n", "critical_points", "expected an array of tables"),
        ('home = "ready"\n', "home", "names the SRDF state 'ready' but gives no srdf"),
        ("colour = 1\n", "colour", "unknown key"),
        (
            "[[critical_points]]\nname = 'A'\nframe = 'link4'\noffset = [0, nan, 0]\n",
            "critical_points[0].offset",
            "got [0, nan, 0]",
        ),
        (
            "[[critical_points]]\nname = 'A'\nframe = 'link4'\nradius = -1\n",
            "critical_points[0].radius",
            ">= 0",
        ),
    ],
)
def test_spec_files_checked_at_entry(tmp_path, text, key, message):
    path = _spec(tmp_path, text)
    with pytest.raises(RobotSpecError) as info:
        load_robot(path)
    assert str(info.value).startswith(f"{path}: [{key}] ")
    assert message in str(info.value)


def test_generated_and_hand_written_points_mix(tmp_path):
    text = 'critical_points = "generated"\n[[extra_points]]\nname = "tip"\nframe = "flange"\nradius = 0.03\n'
    r = load_robot(_spec(tmp_path, text))
    generated = load_robot(_spec(tmp_path, ""))  # no critical_points key: generated too
    assert r.a == generated.a + 1 and r.critical_points[-1].name == "tip"
    assert generated.a > 9  # more than the 9 hand-placed points of iiwa14.toml
    clash = text + f'[[extra_points]]\nname = "{generated.critical_points[0].name}"\nframe = "flange"\n'
    with pytest.raises(RobotModelError, match="unique"):
        load_robot(_spec(tmp_path, clash))


def test_spec_srdf_state(tmp_path):
    srdf = _erd("z1_description/srdf/z1.srdf")
    text = (
        f'urdf = "{_erd("z1_description/urdf/z1.urdf")}"\nsrdf = "{srdf}"\ntask_frame = "link06"\n'
        'locked_joints = ["jointGripper"]\n'
    )
    (tmp_path / "z.toml").write_text(text + 'home = "arm_up"\n')
    np.testing.assert_allclose(load_robot(tmp_path / "z.toml").home, [0, 0.26178, -0.26178, 0, 0, 0])
    (tmp_path / "z.toml").write_text(text + 'home = "folded"\n')
    with pytest.raises(
        RobotSpecError, match=r"\[home\] SRDF state 'folded' not in z1.srdf; its states: arm_up, home"
    ):
        load_robot(tmp_path / "z.toml")


def _cli(argv, capsys) -> tuple[int, str, str]:
    try:
        code = main(argv)
    except SystemExit as exc:
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize(
    ("argv", "fragment"),
    [
        (["robot", "ur7"], "unknown robot 'ur7'"),
        (["robot", "z1", "--points", "--spacing", "nan"], "[point_spacing] expected a finite number"),
        (["robot", "panda", "--figure", "/no/such/folder/p.png"], "does not exist"),
    ],
)
def test_cli_errors_are_one_line(argv, fragment, capsys):
    code, out, err = _cli(argv, capsys)
    assert code == 2 and fragment in err
    assert err.count("\n") == 1 and err.startswith("rnnctl: error: ") and "Traceback" not in err


def test_cli_ambiguous_frame_one_line(tmp_path, capsys):
    path = tmp_path / "z.toml"
    path.write_text(
        f'urdf = "{_erd("z1_description/urdf/z1.urdf")}"\ntask_frame = "gripperStator"\n'
        'locked_joints = ["jointGripper"]\n'
    )
    code, out, err = _cli(["robot", str(path)], capsys)
    assert code == 2 and re.search(r"\[task_frame\]: frame 'gripperStator' is ambiguous", err)
    assert err.count("\n") == 1


def test_cli_points_are_a_spec_block(tmp_path, capsys):
    code, out, err = _cli(["robot", "z1", "--points"], capsys)
    assert code == 0 and "coverage: 100.00%" in out
    points = tomllib.loads(out)["critical_points"]
    robot = load_robot("z1")
    assert len(points) == robot.a
    for p, cp in zip(points, robot.critical_points, strict=True):
        assert (p["name"], p["frame"], p["radius"]) == (cp.name, cp.frame, cp.radius)
        np.testing.assert_allclose(p["offset"], cp.offset, atol=5e-7)
    pasted = load_robot("z1", critical_points=points)
    np.testing.assert_allclose(pasted.radii, robot.radii)


def test_cli_robots_lists_arms(capsys):
    code, out, err = _cli(["robots"], capsys)
    assert code == 0
    for name, (nq, nv, frame) in EXPECTED.items():
        assert re.search(rf"^  {re.escape(name)}\s+{nq}/{nv}\s+{frame}\s+\d+", out, re.M), name
