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
    H_B,
    H_F,
    H_KCODE,
    H_MO,
    H_MT,
    H_N,
    H_NC,
    H_NE,
    H_NG,
    H_NK,
    H_NP,
    H_NQ,
    H_NQP,
    H_NTAX,
    H_OAX,
    H_OBST,
    H_POSTURE,
    H_R,
    H_ROWS,
    H_SELF,
    H_TASK,
    H_TAX,
    H_W,
    N_HEADER,
    P_ACTIVATION,
    P_ALPHA,
    P_DT,
    P_GAIN,
    P_KGAIN,
    P_KSLOPE,
    P_POSTURE_GAIN,
    P_SAFETY,
    P_SELF_MARGIN,
    P_UNAVOIDABLE,
    unpack,
)
from rnnctl.qp.class_k import CUSTOM
from rnnctl.qp.joint_limits import velocity_bounds
from rnnctl.qp.obstacle_rows import (
    CLEAR,
    KIND,
    MARGIN,
    PAIR_B,
    UNAVOIDABLE,
    WITNESS,
    finish_rows,
    pair_rows,
    relax_unavoidable,
)
from rnnctl.qp.tasks import POSE, task_rows
from rnnctl.robot.kinematics import frame_kinematics, frame_positions, task_kinematics
from rnnctl.robot.robot import Kinematics
from rnnctl.solvers.rnn_kernels import workspace_size

#: Status codes of :func:`assemble`.
OK, BAD_Q, BAD_QP = 0, 1, 2


@njit(cache=True)
def assemble(q, t, J, oMi, ib, fb, target, prims, ext):
    """Fill QP (11) at configuration ``q`` and time ``t`` [s]; Pinocchio has run at ``q``.

    Args:
        q: Configuration, shape (nq,).
        J, oMi: Pinocchio's ``data.J`` and joint placements (:class:`PinocchioViews`).
        ib, fb: The controller's buffers (:mod:`rnnctl.qp.buffers`): settings, frame layout,
            joint limits, radii, pair tables and cost in; kinematics, the QP and the pairs'
            geometry out.
        target: Packed target (:mod:`rnnctl.qp.targets`).
        prims: Obstacle primitives (B, WIDTH) (:mod:`rnnctl.obstacles.proximity`).
        ext: Geometry of the EXTERNAL primitives per critical point, (a, E, 10).

    Returns:
        :data:`OK`, :data:`BAD_Q` (q not finite) or :data:`BAD_QP` (the QP is not finite).
    """
    return assemble_views(q, t, J, oMi, ib, target, prims, ext, unpack(ib, fb))


@njit(cache=True)
def assemble_views(q, t, J, oMi, ib, target, prims, ext, v):
    """:func:`assemble` on the views of :func:`~rnnctl.qp.buffers.unpack` (cut once per tick)."""
    for k in range(q.shape[0]):
        if not np.isfinite(q[k]):
            return BAD_Q
    params, joints, cost, pos, jac, A, b, G, h = v.params, v.joints, v.cost, v.pos, v.jac, v.A, v.b, v.G, v.h
    qlin, box = v.qlin, v.box
    n = J.shape[1]
    frame_positions(oMi, v.frames_i, v.frames_f, pos)
    task_kinematics(J, oMi, v.frames_i, v.frames_f, pos, jac, v.rot)
    task_rows(ib[H_TASK], v.taxes, params[P_GAIN], pos, v.rot, jac, target, t, A, b, v.task)
    velocity_bounds(q, joints, params[P_ALPHA], box[0], box[1])
    for j in range(n):
        qlin[j] = 0.0
    if ib[H_POSTURE]:
        for j in range(n):
            if joints[j, 1] > 0.0:
                qlin[j] = -cost[0, j] * params[P_POSTURE_GAIN] * (cost[1, j] - q[int(joints[j, 0])])
    if v.near.shape[0]:
        pair_rows(ib, v, J, oMi, prims, ext, t, ib[H_OBST] != 0, ib[H_SELF] != 0, G, h)
    if ib[H_KCODE] != CUSTOM:
        params[P_UNAVOIDABLE] = relax_unavoidable(G, h, box, v.rows)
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
        problem: The QP in qpsolvers form; ``G``/``h`` are ``None`` without pair rows.
        kinematics: Task and critical-point kinematics at q.
        xd: Desired task position x_d(t), shape (m,) (3 for a pose task).
        clearance: Clearance of the pair in each row (11d) [m], shape (R,) (+inf: an
            inactive row).
        witness: B's nearest point of each row's pair [m], shape (R, m).
        pairs: Each row's pair: kind (−1 none, 0 obstacle, 1 self), A's sphere, B's index
            (obstacle primitive or sphere), shape (R, 3), int.
        unavoidable: Which rows are unavoidable (relaxed), shape (R,), bool.
    """

    problem: qpsolvers.Problem
    kinematics: Kinematics
    xd: np.ndarray
    clearance: np.ndarray
    witness: np.ndarray
    pairs: np.ndarray
    unavoidable: np.ndarray


class Assembly:
    """Buffers and packed settings of QP (11) for one controller of a :class:`ControlProblem`.

    The problem's target and obstacle tables are read by reference, so online updates
    (``problem.set_target``, ``problem.update_obstacles``) reach the next tick.

    Args:
        problem: The :class:`~rnnctl.qp.ControlProblem`.
        control_dt: The controller's period Δt [s], for the discrete-time cap of g (0: none).

    Attributes:
        ib, fb: The two flat buffers (:mod:`rnnctl.qp.buffers`); every array below is a view.
        P, q, A, b, G, h, lb, ub: The QP in qpsolvers' form (G, h have R rows, the pair-row
            slots, or 0 without pair rows). ``P`` is dense diag(W).
        rows: Geometry of each slot's pair, (R, 16) (columns in
            :mod:`rnnctl.qp.obstacle_rows`): distance, clearance, D, normal, witness, B's
            velocity, the pair (kind, A, B) and the unavoidable flag.
        near: Per critical sphere, the nearest obstacle clearance [m] and primitive, the
            nearest self clearance [m] and sphere, (a, 4) (index −1: a lower bound).
        closest: The nearest obstacle pair and self pair of the tick, (2, 9): A's and B's
            surface points, clearance, A, B (:mod:`rnnctl.qp.buffers` ``CL_*``).
        task: x_d, ẋ_d and the task error x_d − x, (3, 6).
        pos, jac, rot: Frame positions (1 + a, 3), Jacobians (1 + a, 6, n) (of the task
            frame and of the spheres in rows) and the task frame's orientation (3, 3).
        params: The float settings (slots ``P_*`` of :mod:`rnnctl.qp.buffers`).
    """

    def __init__(self, problem, control_dt: float = 0.0):
        robot, par = problem.robot, problem.parameters
        self.problem, self.robot = problem, robot
        n, f = robot.n, robot.a + 1
        mt, r, mo = problem.task_rows, problem.n_rows, problem.space_dim
        tables = problem.bodies
        header = np.zeros(N_HEADER, dtype=np.int64)
        header[H_N], header[H_NQ], header[H_F], header[H_MT], header[H_R] = n, robot.nq, f, mt, r
        header[H_ROWS], header[H_W] = r, workspace_size(mt + r, n)
        header[H_TASK], header[H_MO], header[H_KCODE] = problem.task.code, mo, par.class_k.code
        posture = problem.posture
        header[H_POSTURE] = int(posture is not None and posture.configuration is not None)
        axes = (0, 1, 2) if mo == 3 else robot.task_axes
        header[H_OAX : H_OAX + mo] = axes
        header[H_NTAX] = len(robot.task_axes)
        header[H_TAX : H_TAX + len(robot.task_axes)] = robot.task_axes
        header[H_B], header[H_NG], header[H_NP] = (
            problem.obstacle_count,
            tables.joints.shape[0],
            tables.self_pairs.shape[0],
        )
        header[H_NQP], header[H_NK] = tables.group_pairs.shape[0], problem.pair_keys
        header[H_NC], header[H_NE] = max(4 * r, 64) if r else 0, problem.external_count
        header[H_OBST], header[H_SELF] = int(problem.obstacle_rows), int(problem.self_rows)
        self.ib, self.fb = B.allocate(header)
        v = self.views_ = unpack(self.ib, self.fb)
        self.params, self.joints, self.cost, self.pos, self.jac, self.rot = (
            v.params, v.joints, v.cost, v.pos, v.jac, v.rot,
        )  # fmt: skip
        self.A, self.b, self.G, self.h, self.box, self.qlin = v.A, v.b, v.G, v.h, v.box, v.qlin
        self.rows, self.task, self.C, self.dmu, self.fw, self.iw = v.rows, v.task, v.C, v.dmu, v.fw, v.iw
        self.near, self.closest, self.oaxes, self.taxes = v.near, v.closest, v.oaxes, v.taxes
        v.frames_i[:], v.frames_f[:] = robot.layout.ints, robot.layout.floats
        v.radii[:] = robot.radii
        v.group[:], v.gstart[:], v.gmembers[:] = tables.group, tables.start, tables.members
        v.gbound[:] = tables.bounds
        v.spairs[:], v.gpairs[:], v.gpstart[:] = tables.self_pairs, tables.group_pairs, tables.pair_start
        v.ext_col[:] = problem.external_columns
        self.reset_slots()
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
        p[P_ACTIVATION] = par.activation_distance
        p[P_SELF_MARGIN] = problem.self_collision.margin
        self.custom_class_k = par.class_k if par.class_k.code == CUSTOM else None
        self.lb, self.ub = self.box[0], self.box[1]
        self.P = np.diag(problem.cost[0])
        self.q = self.qlin
        self.views = robot.views
        self.ext = problem.external_geometry
        self._gvals = np.zeros(self.rows.shape[0])
        self._qp: qpsolvers.Problem | None = None

    def reset_slots(self) -> None:
        """Forget which pair holds which row slot (a new run assigns them afresh)."""
        v = self.views_
        v.slot_key[:] = -1
        v.key_slot[:] = -1
        v.seen[:] = 0
        v.fresh[:] = 0
        v.jstamp[:] = 0

    @property
    def unavoidable(self) -> int:
        """How many rows of the latest tick no θ̇ in the box meets (relaxed; see
        :func:`~rnnctl.qp.obstacle_rows.relax_unavoidable`)."""
        return int(self.params[P_UNAVOIDABLE])

    def relax_unavoidable(self) -> int:
        """Flag and relax the unavoidable rows of the current h (after a method rewrote it)."""
        count = relax_unavoidable(self.G, self.h, self.box, self.rows)
        self.params[P_UNAVOIDABLE] = count
        return count

    def fill(self, q: np.ndarray, t: float) -> int:
        """Assemble (11) at ``q`` (float64, shape (nq,)) and ``t`` [s]; Pinocchio must have run.

        Returns:
            The status of :func:`assemble`.
        """
        p, V = self.problem, self.views
        p.prepare(t)
        status = assemble(q, t, V.J, V.oMi, self.ib, self.fb, p.target_packed, p.prims, self.ext)
        self.finish(status)
        return status

    def finish(self, status: int) -> None:
        """The part of the assembly done in Python: B of (8) for a user's class-K callable."""
        if self.custom_class_k is not None and self.G.shape[0] and status == OK:
            finite = np.isfinite(self.rows[:, MARGIN])
            self._gvals[finite] = self.custom_class_k(np.abs(self.rows[finite, MARGIN]))
            finish_rows(self.rows, self._gvals, self.params[P_DT], self.h)
            self.relax_unavoidable()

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
        """The latest tick's kinematics (copies) on the task axes, every critical point's
        Jacobian included (the tick computes only those its rows use)."""
        V, v = self.views, self.views_
        frame_kinematics(V.J, V.oMi, v.frames_i, v.frames_f, self.pos, self.jac, self.rot)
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
            self.rows[:, KIND : PAIR_B + 1].astype(np.int64),
            self.rows[:, UNAVOIDABLE] > 0,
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
