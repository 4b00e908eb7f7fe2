"""Robots: Pinocchio models, critical points (§2.1) and their kinematics (1), (2), (6)."""

from rnnctl.robot.critical_points import CriticalPoint
from rnnctl.robot.loading import load_robot, shipped_robots
from rnnctl.robot.robot import Kinematics, Robot

__all__ = ["CriticalPoint", "Kinematics", "Robot", "load_robot", "shipped_robots"]
