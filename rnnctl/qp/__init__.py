"""The velocity-level QP (11): tracking (11b), joint limits (11c), obstacle rows (11d)."""

from rnnctl.qp.class_k import ClassK
from rnnctl.qp.problem import ControlParameters, ControlProblem, TickQP
from rnnctl.qp.targets import Circle, FixedPoint, Target

__all__ = ["Circle", "ClassK", "ControlParameters", "ControlProblem", "FixedPoint", "Target", "TickQP"]
