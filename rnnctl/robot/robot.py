"""A robot loaded by Pinocchio, reduced to what QP (11) needs.

:class:`Robot` wraps a Pinocchio model (and optionally its collision and visual geometry),
the joint limits read from the URDF, a task frame (the end effector of (1)–(2)) and the
critical points A_i of §2.1, each added to the model as an operational frame.
:meth:`Robot.kinematics` returns, for a configuration q, the task position x = f(θ), its
Jacobian J of (2), and the critical points with their Jacobians J_ai of (6), all from
Pinocchio (:mod:`rnnctl.robot.kinematics`).

Configurations and velocities. q has ``nq`` coordinates and θ̇ has ``n = nv``: revolute and
prismatic joints have one of each; a continuous (unbounded revolute) joint has two
coordinates (cos θ, sin θ) and one velocity. Configurations are advanced with
:meth:`Robot.integrate` (``pinocchio.integrate``); the joint angles θ per velocity
coordinate, which the limits (11c) bound, are :meth:`Robot.joint_angles`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from rnnctl.exceptions import InvalidFrame, InvalidInput, RobotModelError
from rnnctl.robot.critical_points import CriticalPoint
from rnnctl.robot.kinematics import FrameLayout, PinocchioViews, frame_kinematics


class Kinematics(NamedTuple):
    """Task and critical-point kinematics at one configuration.

    Attributes:
        x: Task position on the task axes, shape (m,), in [m].
        J: Its Jacobian (2), shape (m, n).
        points: Critical-point positions A_i on the task axes, shape (a, m), in [m].
        point_jacobians: Jacobians J_ai of (6), shape (a, m, n).
        frame_position: Task point in 3-D, shape (3,), in [m].
        frame_rotation: Task frame orientation in the world, shape (3, 3).
        frame_jacobian: Task frame Jacobian (LOCAL_WORLD_ALIGNED: linear rows, then
            angular), shape (6, n).
    """

    x: np.ndarray
    J: np.ndarray
    points: np.ndarray
    point_jacobians: np.ndarray
    frame_position: np.ndarray
    frame_rotation: np.ndarray
    frame_jacobian: np.ndarray


#: Joint kinds rnnctl controls: one coordinate per velocity (bounded), or (cos, sin).
_BOUNDED, _CONTINUOUS = 1, 2


def _joint_kind(joint) -> int:
    if joint.nq == 1 and joint.nv == 1:
        return _BOUNDED
    if joint.nq == 2 and joint.nv == 1:
        return _CONTINUOUS
    raise RobotModelError(
        f"joint type {joint.shortname()} (nq={joint.nq}, nv={joint.nv}) is not supported; "
        "rnnctl controls revolute, prismatic and continuous joints"
    )


class Robot:
    """Kinematic model of a manipulator with its critical points and task frame.

    Args:
        model: Pinocchio model of revolute, prismatic and continuous joints.
        critical_points: The points A_i, attached to frames of ``model``.
        task_frame: Name of the frame whose origin (plus ``task_offset``) is tracked.
        task_offset: Offset of the tracked point in the task frame, shape (3,), in [m].
        task_axes: World axes of the task space: ``(0, 1)`` for a planar task (m = 2),
            ``(0, 1, 2)`` for a position task (m = 3). Obstacles live in the same space.
        name: Name used in logs.
        collision_model: Optional Pinocchio collision geometry (used to measure the true
            clearance and to generate critical points).
        visual_model: Optional Pinocchio visual geometry (used by the viewer).
        source: Optional path of the URDF the model came from.
        home: Optional default configuration (nq coordinates or n joint angles); the zero
            configuration if not given. Kept as :attr:`home`, shape (nq,).
        srdf: Optional path of the robot's SRDF (its ``disable_collisions`` give the link
            pairs not checked for self-collision, :mod:`rnnctl.robot.pairs`). Kept as
            :attr:`srdf`.

    Raises:
        RobotModelError: An unsupported joint, missing limits, or bad task axes.
        InvalidFrame: ``task_frame`` or a critical point's frame is unknown or ambiguous.
    """

    def __init__(
        self,
        model: pin.Model,
        critical_points: Sequence[CriticalPoint],
        task_frame: str,
        task_offset: Sequence[float] = (0.0, 0.0, 0.0),
        task_axes: Sequence[int] = (0, 1, 2),
        name: str | None = None,
        collision_model: pin.GeometryModel | None = None,
        visual_model: pin.GeometryModel | None = None,
        source: str | Path | None = None,
        home: Sequence[float] | np.ndarray | None = None,
        srdf: str | Path | None = None,
    ):
        if not isinstance(model, pin.Model):
            raise RobotModelError(f"expected a pinocchio.Model, got {type(model).__name__}")
        axes = tuple(int(a) for a in task_axes)
        if not axes or len(set(axes)) != len(axes) or any(a not in (0, 1, 2) for a in axes):
            raise RobotModelError(f"task_axes must be distinct values among 0, 1, 2, got {task_axes!r}")
        offset = np.asarray(task_offset, dtype=float).reshape(-1)
        if offset.shape != (3,) or not np.all(np.isfinite(offset)):
            raise RobotModelError(f"task_offset must be 3 finite numbers [m], got {task_offset!r}")
        self.model = model.copy()
        self.name = name or model.name
        self.task_axes = axes
        self.task_frame = task_frame
        self.collision_model = collision_model
        self._visual_model = visual_model
        self.source = None if source is None else Path(source)
        self.srdf = None if srdf is None else Path(srdf)
        self.critical_points = tuple(critical_points)
        if len({cp.name for cp in self.critical_points}) != len(self.critical_points):
            raise RobotModelError(f"{self.name}: critical point names must be unique")
        self._init_joints()
        self.task_frame_id = self._add_point_frame("rnnctl_task", task_frame, offset, "task frame")
        self.point_frame_ids = [
            self._add_point_frame(f"rnnctl_cp_{cp.name}", cp.frame, cp.offset, f"critical point {cp.name!r}")
            for cp in self.critical_points
        ]
        self.data = self.model.createData()
        self.radii = np.array([cp.radius for cp in self.critical_points], dtype=float)
        self.layout = FrameLayout(self.model, [self.task_frame_id, *self.point_frame_ids])
        self._views = PinocchioViews(self.model, self.data)
        f = len(self.point_frame_ids) + 1
        self._pos, self._jac, self._rot = np.zeros((f, 3)), np.zeros((f, 6, self.n)), np.zeros((3, 3))
        self.home = self.neutral() if home is None else self.configuration(home, "home")

    def _init_joints(self) -> None:
        model = self.model
        kinds, q_index = [], []
        for j in range(1, model.njoints):
            joint = model.joints[j]
            kind = _joint_kind(joint)
            kinds.append(kind)
            q_index.append(joint.idx_q)
        self.joint_kinds = np.array(kinds, dtype=np.int64)
        #: Index in q of each velocity coordinate's angle (bounded joints) or its cos (continuous).
        self.q_index = np.array(q_index, dtype=np.int64)
        self.bounded = self.joint_kinds == _BOUNDED
        self._nq_is_nv = bool(self.bounded.all())  # every joint a plain angle: q ⊕ v = q + v
        lo = np.array(model.lowerPositionLimit, dtype=float)[self.q_index]
        hi = np.array(model.upperPositionLimit, dtype=float)[self.q_index]
        self.q_min = np.where(self.bounded, lo, -np.inf)
        self.q_max = np.where(self.bounded, hi, np.inf)
        self.v_max = np.array(model.velocityLimit, dtype=float)
        bad = self.bounded & ~(np.isfinite(self.q_min) & np.isfinite(self.q_max) & (self.q_min < self.q_max))
        names = [model.names[i] for i in range(1, model.njoints)]
        if bad.any():
            raise RobotModelError(
                f"{self.name}: joints {[names[i] for i in np.flatnonzero(bad)]} lack finite position "
                "limits (lower < upper) in the URDF"
            )
        if not np.all(np.isfinite(self.v_max) & (self.v_max > 0)):
            raise RobotModelError(
                f"{self.name}: every joint needs a positive velocity limit, got {self.v_max}"
            )
        self.joint_names = names

    def _add_point_frame(self, new_name: str, frame: str, offset, context: str) -> int:
        fid = frame_id(self.model, frame, f"{self.name}: {context}")
        parent = self.model.frames[fid]
        placement = parent.placement * pin.SE3(np.eye(3), np.asarray(offset, dtype=float).reshape(3))
        return self.model.addFrame(
            pin.Frame(new_name, parent.parentJoint, fid, placement, pin.FrameType.OP_FRAME)
        )

    @property
    def point_links(self) -> tuple[str, ...]:
        """The URDF link of each critical point: the body frame at or above its frame, shape (a,).

        See :func:`link_of_frame`. Self-collision pairs (:mod:`rnnctl.robot.pairs`) are
        decided on these names.
        """
        return tuple(link_of_frame(self.model, fid) for fid in self.point_frame_ids)

    @property
    def visual_model(self) -> pin.GeometryModel | None:
        """Visual geometry (loaded from the URDF on first use, ~0.5 s for meshes), or None."""
        if self._visual_model is None and self.source is not None:
            from rnnctl.robot.files import visual_from_urdf

            self._visual_model = visual_from_urdf(self.model, self.source)
        return self._visual_model

    @property
    def n(self) -> int:
        """Number of velocity coordinates (size of θ̇)."""
        return self.model.nv

    @property
    def nq(self) -> int:
        """Number of configuration coordinates (size of q; > n with continuous joints)."""
        return self.model.nq

    @property
    def m(self) -> int:
        """Dimension of the task position and obstacle space."""
        return len(self.task_axes)

    @property
    def a(self) -> int:
        """Number of critical points."""
        return len(self.critical_points)

    def neutral(self) -> np.ndarray:
        """The zero configuration (θ = 0 for every joint), shape (nq,)."""
        return np.array(pin.neutral(self.model))

    def configuration(self, values, name: str = "q") -> np.ndarray:
        """A configuration q from nq coordinates, or from n joint angles θ [rad].

        With continuous joints a list of n angles is turned into (cos θ, sin θ) pairs.
        """
        v = _float_vector(values, name)
        if v.shape == (self.nq,):
            return self.check_configuration(v, name)
        if v.shape == (self.n,):
            q = np.empty(self.nq)
            for j, (kind, iq) in enumerate(zip(self.joint_kinds, self.q_index, strict=True)):
                if kind == _BOUNDED:
                    q[iq] = v[j]
                else:
                    q[iq], q[iq + 1] = np.cos(v[j]), np.sin(v[j])
            return q
        raise InvalidInput(
            f"{name} must be {self.nq} coordinates or {self.n} joint angles for {self.name}, "
            f"got {v.shape[0]} values"
        )

    def check_configuration(self, q, name: str = "q") -> np.ndarray:
        """Return ``q`` as a float array of shape (nq,), or raise InvalidInput."""
        q = _float_vector(q, name)
        if q.shape != (self.nq,):
            raise InvalidInput(f"{name} must be {self.nq} finite numbers for {self.name}, got {q.shape[0]}")
        if not self.bounded.all():
            iq = self.q_index[~self.bounded]
            norm = np.hypot(q[iq], q[iq + 1])
            if np.any(np.abs(norm - 1.0) > 1e-6):
                raise InvalidInput(
                    f"{name}: the (cos, sin) pairs of continuous joints must have unit norm, got {norm}"
                )
        return q

    def joint_angles(self, q: np.ndarray) -> np.ndarray:
        """θ per velocity coordinate, shape (n,) [rad] (angles of continuous joints in (−π, π])."""
        q = np.asarray(q, dtype=float)
        theta = q[..., self.q_index].copy()
        if not self.bounded.all():
            iq = self.q_index[~self.bounded]
            theta[..., ~self.bounded] = np.arctan2(q[..., iq + 1], q[..., iq])
        return theta

    def integrate(self, q: np.ndarray, qdot: np.ndarray, dt: float) -> np.ndarray:
        """q ⊕ dt·θ̇ (``pinocchio.integrate``), shape (nq,)."""
        if self._nq_is_nv:
            return q + dt * qdot
        return np.array(pin.integrate(self.model, q, dt * np.asarray(qdot, dtype=float)))

    def compute(self, q: np.ndarray) -> None:
        """Run Pinocchio's joint kinematics at ``q`` (placements and joint Jacobians)."""
        pin.computeJointJacobians(self.model, self.data, q)
        self._views.refresh()

    @property
    def views(self) -> PinocchioViews:
        """The zero-copy views of this robot's Pinocchio data (``J``, ``oMi``)."""
        return self._views

    def kinematics(self, q: np.ndarray) -> Kinematics:
        """Task position and Jacobian, critical points and their Jacobians at ``q``.

        Args:
            q: Configuration, shape (nq,).
        """
        q = np.ascontiguousarray(q, dtype=float)
        self.compute(q)
        L, V = self.layout, self._views
        frame_kinematics(V.J, V.oMi, L.ints, L.floats, self._pos, self._jac, self._rot)
        axes = list(self.task_axes)
        return Kinematics(
            self._pos[0, axes].copy(),
            self._jac[0, axes].copy(),
            self._pos[1:, axes].copy(),
            self._jac[1:, axes].copy(),
            self._pos[0].copy(),
            self._rot.copy(),
            self._jac[0].copy(),
        )

    def positions_3d(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World positions (3-D) of the joints and of the task point, for drawing the arm."""
        q = np.ascontiguousarray(q, dtype=float)
        pin.forwardKinematics(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        joints = np.array([self.data.oMi[i].translation for i in range(1, self.model.njoints)])
        return joints, self.data.oMf[self.task_frame_id].translation.copy()


def _float_vector(values, name: str) -> np.ndarray:
    try:
        v = np.asarray(values, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInput(f"{name} must be a vector of numbers, got {values!r}") from exc
    if v.ndim != 1 or not np.all(np.isfinite(v)):
        raise InvalidInput(f"{name} must be a 1-D vector of finite numbers, got {values!r}")
    return v


def link_of_frame(model: pin.Model, frame: int) -> str:
    """The URDF link a frame is fixed to: the first BODY frame at or above it.

    Walks ``Frame.parentFrame`` from ``frame`` (itself included) to a BODY frame on the same
    Pinocchio joint. A JOINT frame's parent is the link *before* the joint, which moves
    with another joint: for it (and for a walk that leaves the joint) the answer is the
    body the joint moves (the BODY frame whose parent is that joint's frame). A model
    without body frames on that joint (built in code, not from a URDF) gives the joint's name.

    Args:
        frame: Index of the frame in ``model.frames``.
    """
    joint = model.frames[frame].parentJoint
    f = frame
    while True:
        fr = model.frames[f]
        if fr.parentJoint != joint:
            break
        if fr.type == pin.FrameType.BODY:
            return fr.name
        if fr.type == pin.FrameType.JOINT or f == fr.parentFrame:
            break
        f = fr.parentFrame
    for fr in model.frames:  # the body the joint moves
        if (
            fr.type == pin.FrameType.BODY
            and fr.parentJoint == joint
            and model.frames[fr.parentFrame].type == pin.FrameType.JOINT
        ):
            return fr.name
    for fr in model.frames:
        if fr.type == pin.FrameType.BODY and fr.parentJoint == joint:
            return fr.name
    return model.names[joint]


def frame_id(model: pin.Model, name: str, context: str = "") -> int:
    """The id of the frame called ``name``; InvalidFrame if unknown or ambiguous."""
    matches = [i for i, f in enumerate(model.frames) if f.name == name]
    if len(matches) == 1:
        return matches[0]
    valid = sorted({f.name for f in model.frames})
    if not matches:
        raise InvalidFrame(name, valid, context)
    kinds = ", ".join(
        f"{model.frames[i].type.name.lower()} frame on joint {model.names[model.frames[i].parentJoint]!r}"
        for i in matches
    )
    raise InvalidFrame(name, valid, context, ambiguous=f"{len(matches)} frames share that name ({kinds})")


def model_from_urdf(path: str | Path) -> pin.Model:
    """Load a kinematic model from a URDF file, with a clear error if that fails."""
    path = Path(path)
    if not path.is_file():
        raise RobotModelError(f"URDF file {str(path)!r} does not exist")
    try:
        return pin.buildModelFromUrdf(str(path))
    except (RuntimeError, ValueError) as exc:
        raise RobotModelError(f"cannot parse URDF {str(path)!r}: {exc}") from exc
