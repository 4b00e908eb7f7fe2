r"""The one assembly of QP (11), compiled: kinematics → (11b) → (11c) → (11d) → cost.

.. math::

    \min_{\dot\theta}\ \tfrac12 (\dot\theta - \dot\theta_p)^T W (\dot\theta - \dot\theta_p)
    \quad\text{s.t.}\quad J\dot\theta = b\ (11b),\quad lb \le \dot\theta \le ub\ (11c),\quad
    J_o\dot\theta \le B\ (11d)

With W = I and θ̇_p = 0 (the defaults) this is the paper's ½|θ̇|². An optional posture
objective sets W = diag(w) and θ̇_p = k_p (θ_rest − θ) on bounded joints.

:class:`Assembly` owns the buffers of one controller (two flat arrays, laid out by
:mod:`rnnctl.qp.buffers`); :func:`assemble` fills them in one compiled call from
Pinocchio's joint data (:mod:`rnnctl.robot.kinematics`) and the problem's packed target
and obstacles. The QP is then, in qpsolvers' form, P = diag(W), q = −W θ̇_p and A, b, G, h,
lb, ub: views, no copies. Every solver — the RNN and the QP baselines — reads these arrays,
and nothing else in the package builds (11).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import qpsolvers
from numba import njit

from rnnctl.exceptions import InvalidInput, NumericalError
from rnnctl.qp import buffers as B
from rnnctl.qp.buffers import (
    H_F,
    H_KCODE,
    H_MO,
    H_MT,
    H_N,
    H_NQ,
    H_NTAX,
    H_OAX,
    H_POSTURE,
    H_R,
    H_ROWS,
    H_TASK,
    H_TAX,
    H_W,
    N_HEADER,
    P_ALPHA,
    P_DT,
    P_GAIN,
    P_KGAIN,
    P_KSLOPE,
    P_POSTURE_GAIN,
    P_SAFETY,
    unpack,
)
from rnnctl.qp.class_k import CUSTOM
from rnnctl.qp.joint_limits import velocity_bounds
from rnnctl.qp.obstacle_rows import CLEAR, MARGIN, WITNESS, finish_rows, obstacle_rows
from rnnctl.qp.tasks import POSE, task_rows
from rnnctl.robot.kinematics import frame_kinematics
from rnnctl.robot.robot import Kinematics
from rnnctl.solvers.rnn_kernels import workspace_size

#: Status codes of :func:`assemble`.
OK, BAD_Q, BAD_QP = 0, 1, 2


@njit(cache=True)
def assemble(q, t, J, oMi, ib, fb, target, prims):
    """Fill QP (11) at configuration ``q`` and time ``t`` [s]; Pinocchio has run at ``q``.

    Args:
        q: Configuration, shape (nq,).
        J, oMi: Pinocchio's ``data.J`` and joint placements (:class:`PinocchioViews`).
        ib, fb: The controller's buffers (:mod:`rnnctl.qp.buffers`): settings, frame layout,
            joint limits, radii and cost in; kinematics, the QP and the rows' geometry out.
        target: Packed target (:mod:`rnnctl.qp.targets`).
        prims: Obstacle primitives (B, WIDTH) (:mod:`rnnctl.obstacles.proximity`).

    Returns:
        :data:`OK`, :data:`BAD_Q` (q not finite) or :data:`BAD_QP` (the QP is not finite).
    """
    return assemble_views(q, t, J, oMi, ib, target, prims, unpack(ib, fb))


@njit(cache=True)
def assemble_views(q, t, J, oMi, ib, target, prims, views):
    """:func:`assemble` on the views of :func:`~rnnctl.qp.buffers.unpack` (cut once per tick)."""
    for k in range(q.shape[0]):
        if not np.isfinite(q[k]):
            return BAD_Q
    (params, frames_f, joints, radii, cost, pos, jac, rot, A, b, G, h, box, qlin, rows, task, _, _, _,
     frames_i, _, oaxes, taxes) = views  # fmt: skip
    n = J.shape[1]
    frame_kinematics(J, oMi, frames_i, frames_f, pos, jac, rot)
    task_rows(ib[H_TASK], taxes, params[P_GAIN], pos, rot, jac, target, t, A, b, task)
    velocity_bounds(q, joints, params[P_ALPHA], box[0], box[1])
    for j in range(n):
        qlin[j] = 0.0
    if ib[H_POSTURE]:
        for j in range(n):
            if joints[j, 1] > 0.0:
                qlin[j] = -cost[0, j] * params[P_POSTURE_GAIN] * (cost[1, j] - q[int(joints[j, 0])])
    if rows.shape[0]:
        obstacle_rows(
            pos, jac, oaxes, radii, prims, t, params[P_SAFETY], params[P_DT], ib[H_KCODE], params[P_KGAIN],
            params[P_KSLOPE], G, h, rows,
        )  # fmt: skip
    if not (_finite(A, b) and _finite(G, h)):
        return BAD_QP
    return OK


@njit(cache=True)
def _finite(M, v):
    for i in range(M.shape[0]):
        if not np.isfinite(v[i]):
            return False
        for j in range(M.shape[1]):
            if not np.isfinite(M[i, j]):
                return False
    return True


class TickQP(NamedTuple):
    """QP (11) at one tick and the quantities it was built from (copies).

    Attributes:
        problem: The QP in qpsolvers form; ``G``/``h`` are ``None`` without obstacle rows.
        kinematics: Task and critical-point kinematics at q.
        xd: Desired task position x_d(t), shape (m,) (3 for a pose task).
        clearance: |O_j A_i| − r_i per obstacle row, shape (a·b,), in [m].
        witness: Obstacle point per row, shape (a·b, m).
    """

    problem: qpsolvers.Problem
    kinematics: Kinematics
    xd: np.ndarray
    clearance: np.ndarray
    witness: np.ndarray


class Assembly:
    """Buffers and packed settings of QP (11) for one controller of a :class:`ControlProblem`.

    The problem's target and obstacle tables are read by reference, so online updates
    (``problem.set_target``, ``problem.update_obstacles``) reach the next tick.

    Args:
        problem: The :class:`~rnnctl.qp.ControlProblem`.
        control_dt: The controller's period Δt [s], for the discrete-time cap of g (0: none).

    Attributes:
        ib, fb: The two flat buffers (:mod:`rnnctl.qp.buffers`); every array below is a view.
        P, q, A, b, G, h, lb, ub: The QP in qpsolvers' form (G, h have 0 rows without
            obstacle rows). ``P`` is dense diag(W).
        rows: Geometry of each (critical point, obstacle primitive) pair, (a·B, 12):
            distance, clearance |O A| − r_i, D, normal, witness, obstacle velocity (3 each;
            2-D uses the first two).
        task: x_d, ẋ_d and the task error x_d − x, (3, 6).
        pos, jac, rot: Frame positions (1 + a, 3), Jacobians (1 + a, 6, n) and the task
            frame's orientation (3, 3) of the latest tick.
        params: The float settings (slots ``P_*`` of :mod:`rnnctl.qp.buffers`).
    """

    def __init__(self, problem, control_dt: float = 0.0):
        robot, par = problem.robot, problem.parameters
        self.problem, self.robot = problem, robot
        n, f = robot.n, robot.a + 1
        mt, r, mo = problem.task_rows, problem.n_rows, problem.space_dim
        header = np.zeros(N_HEADER, dtype=np.int64)
        header[H_N], header[H_NQ], header[H_F], header[H_MT], header[H_R] = n, robot.nq, f, mt, r
        header[H_ROWS], header[H_W] = robot.a * problem.obstacle_count, workspace_size(mt + r, n)
        header[H_TASK], header[H_MO], header[H_KCODE] = problem.task.code, mo, par.class_k.code
        posture = problem.posture
        header[H_POSTURE] = int(posture is not None and posture.configuration is not None)
        axes = (0, 1, 2) if mo == 3 else robot.task_axes
        header[H_OAX : H_OAX + mo] = axes
        header[H_NTAX] = len(robot.task_axes)
        header[H_TAX : H_TAX + len(robot.task_axes)] = robot.task_axes
        self.ib, self.fb = B.allocate(header)
        (self.params, frames_f, self.joints, radii, self.cost, self.pos, self.jac, self.rot, self.A,
         self.b, self.G, self.h, self.box, self.qlin, self.rows, self.task, self.C, self.dmu, self.fw,
         frames_i, self.iw, self.oaxes, self.taxes) = unpack(self.ib, self.fb)  # fmt: skip
        frames_i[:], frames_f[:] = robot.layout.ints, robot.layout.floats
        radii[:] = robot.radii
        self.joints[:] = np.column_stack(
            [
                robot.q_index,
                robot.bounded,
                np.nan_to_num(robot.q_min),
                np.nan_to_num(robot.q_max),
                robot.v_max,
            ]
        )
        self.joints[:, 2:4] = np.where(robot.bounded[:, None], self.joints[:, 2:4], 0.0)
        self.cost[:] = problem.cost
        p = self.params
        p[P_GAIN], p[P_ALPHA], p[P_SAFETY] = par.gain, par.joint_limit_gain, par.safety_distance
        self.control_dt = float(control_dt)  # the controller's period; P_DT is its compiled mirror
        p[P_DT] = self.control_dt if par.discrete_time else 0.0
        p[P_KGAIN], p[P_KSLOPE] = par.class_k.gain, par.class_k.slope
        p[P_POSTURE_GAIN] = 0.0 if posture is None else posture.gain
        self.custom_class_k = par.class_k if par.class_k.code == CUSTOM else None
        self.lb, self.ub = self.box[0], self.box[1]
        self.P = np.diag(problem.cost[0])
        self.q = self.qlin
        self.views = robot.views
        self._gvals = np.zeros(self.rows.shape[0])
        self._qp: qpsolvers.Problem | None = None
        problem.attach(self)  # meshes and point clouds: their rows' geometry comes from the problem

    def fill(self, q: np.ndarray, t: float) -> int:
        """Assemble (11) at ``q`` (float64, shape (nq,)) and ``t`` [s]; Pinocchio must have run.

        Returns:
            The status of :func:`assemble`.
        """
        p, V = self.problem, self.views
        p.prepare(t)
        status = assemble(q, t, V.J, V.oMi, self.ib, self.fb, p.target_packed, p.prims)
        self.finish(status)
        return status

    def finish(self, status: int) -> None:
        """The part of the assembly done in Python: B of (8) for a user's class-K callable."""
        if self.custom_class_k is not None and self.G.shape[0] and status == OK:
            finite = np.isfinite(self.rows[:, MARGIN])
            self._gvals[finite] = self.custom_class_k(np.abs(self.rows[finite, MARGIN]))
            finish_rows(self.rows, self._gvals, self.params[P_DT], self.h)

    def qp(self) -> qpsolvers.Problem:
        """The assembled QP as a :class:`qpsolvers.Problem` of views (G, h None without rows).

        The same object every call: its arrays are views of the buffers, which every tick
        overwrites (copy it, or use :meth:`snapshot`, to keep one tick's QP).
        """
        if self._qp is None:
            G, h = (self.G, self.h) if self.G.shape[0] else (None, None)
            self._qp = qpsolvers.Problem(self.P, self.qlin, G, h, self.A, self.b, self.lb, self.ub)
        return self._qp

    def kinematics(self) -> Kinematics:
        """The latest tick's kinematics (copies) on the task axes."""
        axes = list(self.robot.task_axes)
        return Kinematics(
            self.pos[0, axes].copy(),
            self.jac[0, axes].copy(),
            self.pos[1:, axes].copy(),
            self.jac[1:, axes].copy(),
            self.pos[0].copy(),
            self.rot.copy(),
            self.jac[0].copy(),
        )

    def tick_qp(self, q: np.ndarray, t: float) -> TickQP:
        """Run Pinocchio, assemble, and return the tick's QP and geometry as copies."""
        q = self.robot.check_configuration(q)
        q = np.ascontiguousarray(q, dtype=float)
        self.robot.compute(q)
        check_status(self.fill(q, t), q, t)
        return self.snapshot()

    def snapshot(self) -> TickQP:
        """The latest assembled QP and geometry, as copies."""
        qp = self.qp()
        copy = qpsolvers.Problem(
            *(None if x is None else np.array(x) for x in (qp.P, qp.q, qp.G, qp.h, qp.A, qp.b, qp.lb, qp.ub))
        )
        mo = self.problem.space_dim
        xd = self.task[0, : (3 if self.problem.task.code == POSE else self.robot.m)].copy()
        return TickQP(
            copy,
            self.kinematics(),
            xd,
            self.rows[:, CLEAR].copy(),
            self.rows[:, WITNESS : WITNESS + mo].copy(),
        )


def check_status(status: int, q: np.ndarray, t: float) -> None:
    """Raise the error a non-:data:`OK` status of :func:`assemble` stands for."""
    if status == BAD_Q:
        raise InvalidInput(f"q must be finite, got {q.tolist()}")
    if status == BAD_QP:
        raise NumericalError(
            f"QP (11) has non-finite entries at t = {t} (q = {q.tolist()}): check the target, "
            "the obstacles and the class-K function"
        )
