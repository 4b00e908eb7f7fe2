"""QP (11): class-K functions (5), targets, tasks, bounds (11c), pair rows (8)–(9)."""

from rnnctl.qp.bodies import SelfCollision
from rnnctl.qp.class_k import ClassK
from rnnctl.qp.problem import ControlParameters, ControlProblem, Posture, TickQP
from rnnctl.qp.targets import CallableTarget, Circle, FixedPoint, Path, Target
from rnnctl.qp.tasks import PoseTask, PositionTask

__all__ = [
    "CallableTarget",
    "Circle",
    "ClassK",
    "ControlParameters",
    "ControlProblem",
    "FixedPoint",
    "Path",
    "PoseTask",
    "PositionTask",
    "Posture",
    "SelfCollision",
    "TickQP",
    "Target",
]
