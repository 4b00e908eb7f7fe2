r"""Frame kinematics (1), (2), (6) read out of Pinocchio without a binding call per frame.

One ``pinocchio.computeJointJacobians(model, data, q)`` per tick computes the joint
placements ``data.oMi`` and the joint Jacobians ``data.J`` (6 × nv, spatial velocities in
the world frame at the world origin). Both live in the C++ ``Data`` object; numpy views
onto that memory (:class:`PinocchioViews`) give them to compiled code at no cost. For a
point p rigidly attached to joint j (a critical point A_i, or the task frame),

.. math::

    p = R_j\,o + t_j, \qquad
    J_p[:, c] = \begin{cases} J_{lin}[:, c] + J_{ang}[:, c] \times p & c \in \mathrm{supp}(j)\\
    0 & \text{otherwise}\end{cases}

which is Pinocchio's ``getFrameJacobian(..., LOCAL_WORLD_ALIGNED)`` (tested to 1e-12);
supp(j) are the velocity columns of j and its ancestors.
"""

from __future__ import annotations

import ctypes

import numpy as np
import pinocchio as pin
from numba import njit

from rnnctl.exceptions import RobotModelError


class PinocchioViews:
    """Zero-copy numpy views of ``data.J`` and ``data.oMi`` of one Pinocchio ``Data``.

    ``oMi`` is viewed as shape (njoints, 12): the rotation column-major (9) then the
    translation (3), Pinocchio's memory layout of ``SE3`` in a ``std::vector``. The
    layout is checked against the bindings at construction; where it does not hold (a
    different Pinocchio build), :meth:`refresh` copies through the bindings instead.

    Args:
        model: The Pinocchio model.
        data: Its data; it must outlive the views (kept as an attribute).
    """

    def __init__(self, model: pin.Model, data: pin.Data):
        self.model, self.data = model, data
        self.J = data.J  # a view: eigenpy returns Eigen members by reference
        n = model.njoints
        pin.computeJointJacobians(model, data, pin.randomConfiguration(_bounded(model)))
        self.zero_copy = False
        base = data.oMi[0].rotation.ctypes.data
        try:
            buf = (ctypes.c_double * (12 * n)).from_address(base)
            view = np.ctypeslib.as_array(buf).reshape(n, 12)
            self.zero_copy = self.J.flags.f_contiguous and not self.J.flags.owndata and _matches(view, data)
        except (ValueError, TypeError):
            view = None
        self.oMi = view if self.zero_copy else np.zeros((n, 12))
        if not self.zero_copy:
            self.J = np.asfortranarray(np.zeros((6, model.nv)))

    def refresh(self) -> None:
        """Copy ``data.J`` and ``data.oMi`` into the arrays where views are not possible."""
        if self.zero_copy:
            return
        self.J[:] = self.data.J
        for i in range(self.model.njoints):
            M = self.data.oMi[i]
            self.oMi[i, :9] = M.rotation.reshape(-1, order="F")
            self.oMi[i, 9:] = M.translation


def _bounded(model: pin.Model) -> pin.Model:
    """A copy of ``model`` with finite limits, so ``randomConfiguration`` is defined."""
    m = model.copy()
    lo, hi = np.array(m.lowerPositionLimit), np.array(m.upperPositionLimit)
    bad = ~(np.isfinite(lo) & np.isfinite(hi))
    lo[bad], hi[bad] = -1.0, 1.0
    m.lowerPositionLimit, m.upperPositionLimit = lo, hi
    return m


def _matches(view: np.ndarray, data: pin.Data) -> bool:
    for i in range(view.shape[0]):
        M = data.oMi[i]
        if not (
            np.array_equal(view[i, :9].reshape(3, 3, order="F"), M.rotation)
            and np.array_equal(view[i, 9:], M.translation)
        ):
            return False
    return True


def support_mask(model: pin.Model, joint: int) -> np.ndarray:
    """Velocity columns moved by ``joint`` and its ancestors, shape (nv,), as uint8."""
    mask = np.zeros(model.nv, dtype=np.uint8)
    j = joint
    while j > 0:
        jm = model.joints[j]
        mask[jm.idx_v : jm.idx_v + jm.nv] = 1
        j = model.parents[j]
    return mask


class FrameLayout:
    """Where each tracked point sits: its parent joint and its placement in that joint.

    Row 0 is the task frame, rows 1… the critical points (as added to the model). A point on
    a frame fixed to the world (parent joint 0: the base and what is welded to it) has an
    empty support mask, hence a zero Jacobian, and its placement is its world position
    (``oMi[0]`` is the identity); the task frame must move.

    Attributes:
        ints: Shape (f, 1 + nv), int64: the parent joint, then the support mask (the
            velocity columns the frame depends on: 1, else 0).
        floats: Shape (f, 12): the frame's rotation in the joint frame, column-major (9),
            then its origin in the joint frame (3) [m].
    """

    def __init__(self, model: pin.Model, frame_ids: list[int]):
        f = len(frame_ids)
        self.ints = np.zeros((f, 1 + model.nv), dtype=np.int64)
        self.floats = np.zeros((f, 12))
        for k, fid in enumerate(frame_ids):
            frame = model.frames[fid]
            if frame.parentJoint == 0 and k == 0:
                raise RobotModelError(f"frame {frame.name!r} is fixed to the world: it cannot be controlled")
            self.ints[k, 0] = frame.parentJoint
            self.ints[k, 1:] = support_mask(model, frame.parentJoint)
            self.floats[k, :9] = frame.placement.rotation.reshape(-1, order="F")
            self.floats[k, 9:] = frame.placement.translation


@njit(cache=True)
def frame_positions(oMi, frames_i, frames_f, pos):
    """World positions of every frame of a :class:`FrameLayout` into ``pos`` (f, 3) [m]."""
    for k in range(frames_i.shape[0]):
        M = oMi[frames_i[k, 0]]
        for r in range(3):
            s = M[9 + r]
            for c in range(3):
                s += M[3 * c + r] * frames_f[k, 9 + c]
            pos[k, r] = s


@njit(cache=True)
def point_jacobian(J, frames_i, k, pos, jac):
    """Linear rows of frame ``k``'s LOCAL_WORLD_ALIGNED Jacobian into ``jac[k, :3]`` (pos filled).

    A frame on joint 0 (fixed to the world) has a zero Jacobian (its support is empty).
    """
    px, py, pz = pos[k, 0], pos[k, 1], pos[k, 2]
    for c in range(J.shape[1]):
        if frames_i[k, 1 + c]:
            wx, wy, wz = J[3, c], J[4, c], J[5, c]
            jac[k, 0, c] = J[0, c] + wy * pz - wz * py
            jac[k, 1, c] = J[1, c] + wz * px - wx * pz
            jac[k, 2, c] = J[2, c] + wx * py - wy * px
        else:
            jac[k, 0, c] = jac[k, 1, c] = jac[k, 2, c] = 0.0


@njit(cache=True)
def task_kinematics(J, oMi, frames_i, frames_f, pos, jac, task_rot):
    """Frame 0 (the task frame): its 6-row Jacobian (linear, then angular) and orientation;
    ``pos[0]`` must be filled (:func:`frame_positions`)."""
    point_jacobian(J, frames_i, 0, pos, jac)
    for c in range(J.shape[1]):
        on = frames_i[0, 1 + c] != 0
        for r in range(3):
            jac[0, 3 + r, c] = J[3 + r, c] if on else 0.0
    M = oMi[frames_i[0, 0]]
    for r in range(3):
        for c in range(3):
            s = 0.0
            for p in range(3):
                s += M[3 * p + r] * frames_f[0, 3 * c + p]
            task_rot[r, c] = s


@njit(cache=True)
def frame_kinematics(J, oMi, frames_i, frames_f, pos, jac, task_rot):
    """Positions and LOCAL_WORLD_ALIGNED Jacobians of every frame of a :class:`FrameLayout`.

    The per-tick assembly computes every position but only the Jacobians its rows use
    (:func:`frame_positions`, :func:`point_jacobian`); this fills all of them.

    Args:
        J: Pinocchio's ``data.J``, shape (6, nv) (linear rows first).
        oMi: Joint placements, shape (njoints, 12) (see :class:`PinocchioViews`).
        frames_i, frames_f: The :class:`FrameLayout` arrays.
        pos: Output, frame positions, shape (f, 3), in [m].
        jac: Output, frame Jacobians, shape (f, 6, nv): linear rows of every frame; the
            angular rows are filled for frame 0 (the task frame) only.
        task_rot: Output, orientation of frame 0 in the world, shape (3, 3).
    """
    frame_positions(oMi, frames_i, frames_f, pos)
    task_kinematics(J, oMi, frames_i, frames_f, pos, jac, task_rot)
    for k in range(1, frames_i.shape[0]):
        point_jacobian(J, frames_i, k, pos, jac)
