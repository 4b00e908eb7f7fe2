"""A robot loaded by Pinocchio, reduced to what QP (11) needs.

:class:`Robot` wraps a Pinocchio model and data, the joint limits read from the URDF, a
task frame (the end effector of (1)–(2)) and the critical points A_i of §2.1, each
added to the model as an operational frame. :meth:`Robot.kinematics` returns, for a
configuration θ, the task position x = f(θ), its Jacobian J of (2), and the critical
points with their Jacobians J_ai of (6), all from Pinocchio.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from rnnctl.exceptions import InvalidFrame, InvalidInput, RobotModelError
from rnnctl.robot.critical_points import CriticalPoint


class Kinematics(NamedTuple):
    """Task and critical-point kinematics at one configuration.

    Attributes:
        x: Task position, shape (m,), in [m].
        J: Task Jacobian of (2), shape (m, n).
        points: Critical-point positions A_i, shape (a, m), in [m].
        point_jacobians: Jacobians J_ai of (6), shape (a, m, n).
    """

    x: np.ndarray
    J: np.ndarray
    points: np.ndarray
    point_jacobians: np.ndarray


_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class Robot:
    """Kinematic model of a manipulator with its critical points and task frame.

    Args:
        model: Pinocchio model; only revolute/prismatic joints (nq == nv) are supported.
        critical_points: The points A_i, attached to frames of ``model``.
        task_frame: Name of the frame whose origin (plus ``task_offset``) is tracked.
        task_offset: Offset of the tracked point in the task frame, shape (3,), in [m].
        task_axes: World axes of the task space: ``(0, 1)`` for a planar task (m = 2),
            ``(0, 1, 2)`` for a position task (m = 3). Obstacles live in the same space.
        name: Name used in logs.
    """

    def __init__(
        self,
        model: pin.Model,
        critical_points: Sequence[CriticalPoint],
        task_frame: str,
        task_offset: Sequence[float] = (0.0, 0.0, 0.0),
        task_axes: Sequence[int] = (0, 1, 2),
        name: str | None = None,
    ):
        if model.nq != model.nv:
            raise RobotModelError(
                f"{model.name}: {model.nq=} but {model.nv=}; only revolute and prismatic "
                "joints (nq == nv) are supported"
            )
        axes = tuple(int(a) for a in task_axes)
        if not axes or len(set(axes)) != len(axes) or any(a not in (0, 1, 2) for a in axes):
            raise RobotModelError(f"task_axes must be distinct values among 0, 1, 2, got {task_axes!r}")
        self.model = model.copy()
        self.name = name or model.name
        self.task_axes = axes
        self.critical_points = tuple(critical_points)
        if len({cp.name for cp in self.critical_points}) != len(self.critical_points):
            raise RobotModelError(f"{self.name}: critical point names must be unique")
        valid = [f.name for f in model.frames]
        self.task_frame_id = self._add_point_frame(
            "rnnctl_task", task_frame, task_offset, valid, "task frame"
        )
        self.point_frame_ids = [
            self._add_point_frame(
                f"rnnctl_cp_{cp.name}", cp.frame, cp.offset, valid, f"critical point {cp.name!r}"
            )
            for cp in self.critical_points
        ]
        self.data = self.model.createData()
        self.radii = np.array([cp.radius for cp in self.critical_points])
        self.q_min = np.array(self.model.lowerPositionLimit, dtype=float)
        self.q_max = np.array(self.model.upperPositionLimit, dtype=float)
        self.v_max = np.array(self.model.velocityLimit, dtype=float)
        bad = ~(np.isfinite(self.q_min) & np.isfinite(self.q_max) & (self.q_min < self.q_max))
        if bad.any():
            raise RobotModelError(
                f"{self.name}: joints {np.flatnonzero(bad).tolist()} lack finite position "
                "limits (lower < upper) in the URDF"
            )
        if not np.all(np.isfinite(self.v_max) & (self.v_max > 0)):
            raise RobotModelError(
                f"{self.name}: every joint needs a positive velocity limit, got {self.v_max}"
            )
        self.joint_names = [self.model.names[i] for i in range(1, self.model.njoints)]

    def _add_point_frame(self, new_name, frame, offset, valid, context) -> int:
        if not self.model.existFrame(frame):
            raise InvalidFrame(frame, valid, f"{self.name}: {context}")
        parent = self.model.frames[self.model.getFrameId(frame)]
        offset = np.asarray(offset, dtype=float).reshape(3)
        placement = parent.placement * pin.SE3(np.eye(3), offset)
        return self.model.addFrame(
            pin.Frame(
                new_name, parent.parentJoint, self.model.getFrameId(frame), placement, pin.FrameType.OP_FRAME
            )
        )

    @property
    def n(self) -> int:
        """Number of joints (size of θ̇)."""
        return self.model.nv

    @property
    def m(self) -> int:
        """Dimension of the task and obstacle space."""
        return len(self.task_axes)

    @property
    def a(self) -> int:
        """Number of critical points."""
        return len(self.critical_points)

    def check_configuration(self, q: np.ndarray, name: str = "q") -> np.ndarray:
        """Return ``q`` as a float array of shape (n,), or raise InvalidInput."""
        q = np.asarray(q, dtype=float)
        if q.shape != (self.n,) or not np.all(np.isfinite(q)):
            raise InvalidInput(f"{name} must be {self.n} finite numbers for {self.name}, got {q!r}")
        return q

    def kinematics(self, q: np.ndarray) -> Kinematics:
        """Task position and Jacobian, critical points and their Jacobians at ``q``.

        Args:
            q: Joint angles θ, shape (n,), in [rad].
        """
        model, data, axes = self.model, self.data, list(self.task_axes)
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        fid = self.task_frame_id
        x = data.oMf[fid].translation[axes]
        J = pin.getFrameJacobian(model, data, fid, _LWA)[axes]
        a = len(self.point_frame_ids)
        points = np.empty((a, len(axes)))
        jacs = np.empty((a, len(axes), model.nv))
        for i, pid in enumerate(self.point_frame_ids):
            points[i] = data.oMf[pid].translation[axes]
            jacs[i] = pin.getFrameJacobian(model, data, pid, _LWA)[axes]
        return Kinematics(x, J, points, jacs)

    def positions_3d(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World positions (3-D) of the joints and of the task point, for drawing the arm."""
        pin.forwardKinematics(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        joints = np.array([self.data.oMi[i].translation for i in range(1, self.model.njoints)])
        return joints, self.data.oMf[self.task_frame_id].translation.copy()


def model_from_urdf(path: str | Path) -> pin.Model:
    """Load a kinematic model from a URDF file, with a clear error if that fails."""
    path = Path(path)
    if not path.is_file():
        raise RobotModelError(f"URDF file {str(path)!r} does not exist")
    try:
        return pin.buildModelFromUrdf(str(path))
    except (RuntimeError, ValueError) as exc:
        raise RobotModelError(f"cannot parse URDF {str(path)!r}: {exc}") from exc
