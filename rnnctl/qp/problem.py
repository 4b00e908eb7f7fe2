r"""The velocity-level QP (11), assembled in qpsolvers form at a state (θ, t).

.. math::

    \min_{\dot\theta}\ \tfrac12 \dot\theta^T\dot\theta \quad \text{s.t.}\quad
    J\dot\theta = \dot x_d + k(x_d - x)\ (11b),\quad lb \le \dot\theta \le ub\ (11c),\quad
    J_o\dot\theta \le B\ (11d)

so P = I, q = 0, A = J, b = ẋ_d + k(x_d − x), G = J_o, h = B. One
:class:`qpsolvers.Problem` serves the RNN and every QP solver alike.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
import qpsolvers

from rnnctl.exceptions import InvalidInput
from rnnctl.obstacles.obstacle import Obstacle
from rnnctl.qp.class_k import ClassK
from rnnctl.qp.joint_limits import velocity_bounds
from rnnctl.qp.obstacle_rows import obstacle_rows
from rnnctl.qp.targets import Target
from rnnctl.robot.robot import Kinematics, Robot


@dataclass(frozen=True)
class ControlParameters:
    """Parameters of QP (11) (paper §4.1 defaults).

    Attributes:
        gain: k of (11b) in [1/s].
        joint_limit_gain: α of (11c) in [1/s].
        safety_distance: d of (4) in [m].
        class_k: g of (5).
        avoidance: Whether the obstacle rows (11d) are part of the QP.
    """

    gain: float = 8.0
    joint_limit_gain: float = 8.0
    safety_distance: float = 0.1
    class_k: ClassK = field(default_factory=lambda: ClassK.of_kind("linear", 200.0))
    avoidance: bool = True

    def __post_init__(self) -> None:
        for name in ("gain", "joint_limit_gain"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
                raise InvalidInput(f"{name} must be a positive number [1/s], got {value!r}")
        d = self.safety_distance
        if not (isinstance(d, (int, float)) and np.isfinite(d) and d >= 0):
            raise InvalidInput(f"safety_distance must be a number >= 0 [m], got {d!r}")


class TickQP(NamedTuple):
    """QP (11) at one tick and the quantities it was built from.

    Attributes:
        problem: The QP in qpsolvers form; ``G``/``h`` are ``None`` without obstacle rows.
        kinematics: Task and critical-point kinematics at θ.
        xd: Desired task position x_d(t), shape (m,).
        clearance: |O_j A_i| − r_i per obstacle row, shape (a·b,), in [m].
        witness: Obstacle point per row, shape (a·b, m).
    """

    problem: qpsolvers.Problem
    kinematics: Kinematics
    xd: np.ndarray
    clearance: np.ndarray
    witness: np.ndarray


class ControlProblem:
    """Builds QP (11) for a robot, a set of obstacles and a target path.

    Args:
        robot: The manipulator with its critical points.
        obstacles: Obstacles in the robot's task space (dimension ``robot.m``).
        target: Desired path x_d(t), of dimension ``robot.m``.
        parameters: k, α, d, g.
    """

    def __init__(
        self,
        robot: Robot,
        obstacles: Sequence[Obstacle],
        target: Target,
        parameters: ControlParameters | None = None,
    ):
        self.robot = robot
        self.obstacles = list(obstacles)
        self.target = target
        self.parameters = parameters or ControlParameters()
        if target.dim != robot.m:
            raise InvalidInput(
                f"target has dimension {target.dim} but {robot.name}'s task space has {robot.m}"
            )
        for i, ob in enumerate(self.obstacles):
            if ob.dim != robot.m:
                raise InvalidInput(
                    f"obstacle {i} has dimension {ob.dim} but {robot.name}'s task space has {robot.m}"
                )
        self.obstacle_count = sum(ob.count for ob in self.obstacles)
        self._P = np.eye(robot.n)
        self._q = np.zeros(robot.n)

    @property
    def n_rows(self) -> int:
        """Number of obstacle rows a·b (0 without avoidance)."""
        return self.robot.a * self.obstacle_count if self.parameters.avoidance else 0

    def build(self, q: np.ndarray, t: float) -> TickQP:
        """QP (11) at joint angles ``q`` [rad] and time ``t`` [s]."""
        p, robot = self.parameters, self.robot
        kin = robot.kinematics(q)
        xd = self.target.position(t)
        b = self.target.velocity(t) + p.gain * (xd - kin.x)
        lb, ub = velocity_bounds(q, robot.q_min, robot.q_max, robot.v_max, p.joint_limit_gain)
        rows = obstacle_rows(kin, robot.radii, self.obstacles, t, p.safety_distance, p.class_k)
        G, h = (rows.G, rows.h) if p.avoidance and rows.h.size else (None, None)
        problem = qpsolvers.Problem(self._P, self._q, G, h, kin.J, b, lb, ub)
        return TickQP(problem, kin, xd, rows.clearance, rows.witness)
