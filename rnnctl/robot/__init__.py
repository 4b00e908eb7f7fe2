"""Robots: Pinocchio models, critical points (§2.1) and their kinematics (1), (2), (6)."""

from rnnctl.robot.critical_points import CriticalPoint
from rnnctl.robot.distance import Clearance, CollisionClearance, SelfClearance, SelfContact
from rnnctl.robot.loading import available_robots, load_robot, shipped_robots
from rnnctl.robot.pairs import CollisionPairs, default_pairs
from rnnctl.robot.robot import Kinematics, Robot
from rnnctl.robot.spec import RobotSpecError

__all__ = [
    "Clearance",
    "CollisionClearance",
    "CollisionPairs",
    "CriticalPoint",
    "Kinematics",
    "Robot",
    "RobotSpecError",
    "SelfClearance",
    "SelfContact",
    "available_robots",
    "default_pairs",
    "load_robot",
    "shipped_robots",
]
