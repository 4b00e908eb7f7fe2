"""The arms example-robot-data ships, loadable by name (``load_robot("ur5")``).

Each entry is a robot specification table (the keys of a robot spec TOML, see
:mod:`rnnctl.robot.spec`): its URDF and SRDF inside the installed distribution (found
through its RECORD, :func:`~rnnctl.robot.loading.installed_package_file`), the frame a
user expects to track, the joints to lock, and the home configuration: the SRDF's
``group_state`` where it has one, else the posture given here. Critical points are
generated from the collision geometry. Data only: adding an arm is adding an entry.
"""

from __future__ import annotations

import importlib.metadata
from typing import Any

PACKAGE = "example-robot-data"
_ROOT = "robots/"

_UR_HOME = [0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0]  # elbow up, tool pointing down

#: name -> specification table.
ARMS: dict[str, dict[str, Any]] = {
    "panda": {
        "description": "Franka Emika Panda, 7 joints, fingers locked, hand TCP task",
        "urdf": "panda_description/urdf/panda.urdf",
        "srdf": "panda_description/srdf/panda.srdf",
        "home": "default",
        "task_frame": "panda_hand_tcp",
        "locked_joints": ["panda_finger_joint1", "panda_finger_joint2"],
        "locked_positions": [0.0, 0.0],
    },
    "ur3": {
        "description": "Universal Robots UR3, 6 joints, tool0 task (ur3.urdf has no collision geometry)",
        "urdf": "ur_description/urdf/ur3_robot.urdf",
        "home": _UR_HOME,
        "task_frame": "tool0",
    },
    "ur5": {
        "description": "Universal Robots UR5, 6 joints, tool0 task",
        "urdf": "ur_description/urdf/ur5_robot.urdf",
        "srdf": "ur_description/srdf/ur5.srdf",  # no states; its disable_collisions (rnnctl.robot.pairs)
        "home": _UR_HOME,
        "task_frame": "tool0",
    },
    "ur10": {
        "description": "Universal Robots UR10, 6 joints, tool0 task",
        "urdf": "ur_description/urdf/ur10_robot.urdf",
        "home": _UR_HOME,
        "task_frame": "tool0",
    },
    "kinova": {
        "description": "Kinova Jaco j2s6s200, 6 joints (3 continuous), end-effector task",
        "urdf": "kinova_description/robots/kinova.urdf",
        "srdf": "kinova_description/srdf/kinova.srdf",
        "home": "arm_up",  # joint 3 at -1.5707 is outside [0.33, 5.95]: taken as -1.5707 + 2π
        "task_frame": "j2s6s200_end_effector",
    },
    "z1": {
        "description": "Unitree Z1, 6 joints, gripper locked, link06 task",
        "urdf": "z1_description/urdf/z1.urdf",
        "srdf": "z1_description/srdf/z1.srdf",
        "home": "arm_up",  # "home" (all zero) puts joints 2 and 3 on their limits
        "task_frame": "link06",  # "gripperStator" names two frames (joint and link)
        "locked_joints": ["jointGripper"],
        "locked_positions": [0.0],
    },
    "xarm7": {
        "description": "UFactory xArm 7, 7 joints, link_eef task (SRDF home: arm straight up)",
        "urdf": "xarm_description/urdf/xarm7.urdf",
        "srdf": "xarm_description/srdf/xarm7.srdf",
        "home": "home",
        "task_frame": "link_eef",
    },
    "so101": {
        "description": "SO-ARM101 (LeRobot), 5 joints, gripper locked, gripper frame task",
        "urdf": "so_arm_description/urdf/so101.urdf",
        "home": [0.0, 0.0, 0.0, 0.0, 0.0],
        "task_frame": "gripper_frame_link",
        "locked_joints": ["gripper"],
        "locked_positions": [0.0],
    },
}


def catalog_table(name: str) -> dict[str, Any]:
    """The specification table of arm ``name``, with package paths for its files."""
    entry = dict(ARMS[name])
    for key in ("urdf", "srdf"):
        if key in entry:
            entry[key] = {"package": PACKAGE, "path": _ROOT + entry[key]}
    entry.setdefault("name", name)
    return entry


def installed_arms() -> list[str]:
    """Names of the catalogue arms whose URDF the installed example-robot-data has."""
    try:
        files = {str(f) for f in importlib.metadata.distribution(PACKAGE).files or ()}
    except importlib.metadata.PackageNotFoundError:
        return []
    return [n for n, e in ARMS.items() if any(f.endswith(_ROOT + e["urdf"]) for f in files)]
