"""Many independent arms of one problem, stepped in one compiled call (parameter sweeps).

:class:`BatchedController` runs N copies of ``Controller(problem, "rnn")`` — same robot,
target and obstacles, one network state per arm, and per-arm k, α, d and class-K gain —
with Pinocchio arm by arm and the fused tick of :mod:`rnnctl.tick` for all arms at once,
spread over the CPU cores.
"""

from __future__ import annotations

import os

import numba
import numpy as np
import pinocchio as pin

from rnnctl.exceptions import InvalidInput
from rnnctl.qp.assembly import OK, Assembly, check_status
from rnnctl.qp.buffers import FLOAT_SEGMENTS, P_ALPHA, P_GAIN, P_KGAIN, P_SAFETY, P_STEPS, offsets
from rnnctl.qp.problem import ControlProblem
from rnnctl.solvers.rnn import RNN, RNNSettings
from rnnctl.tick import RNNTick, rnn_tick_batch

# The batched kernel's threading layer: numba's own work queue, whose idle workers sleep. GNU
# OpenMP, numba's default where libgomp is installed, keeps its workers spinning after every
# parallel call: on the shared 2-core machine (load ~14) that cost 8.1 µs of CPU per arm-step
# against 4.3 µs (1,000 planar arms, 2 threads; 4.2 µs on one thread) and 46–78 ms of wall time
# per call against 8.6 ms. Only before the first parallel call, and not over a user's choice.
if "NUMBA_THREADING_LAYER" not in os.environ:
    numba.config.THREADING_LAYER = "workqueue"


def _per_arm(value, default: float, count: int, name: str, nonneg: bool = False) -> np.ndarray:
    arr = np.full(count, float(default)) if value is None else np.asarray(value, dtype=float).reshape(-1)
    bad = arr.shape != (count,) or not np.all(np.isfinite(arr)) or np.any(arr < 0 if nonneg else arr <= 0)
    if bad:
        kind = "non-negative" if nonneg else "positive"
        raise InvalidInput(f"{name} must be {count} finite {kind} numbers, got {value!r}")
    return arr


class BatchedController:
    """N arms of ``problem`` driven by the RNN, one compiled call per step.

    Args:
        problem: The QP builder shared by the arms.
        count: Number of arms N.
        settings: RNN settings (the ``newton`` or ``paper`` variant).
        control_dt: Control period Δt in [s].
        gain, joint_limit_gain, safety_distance, class_k_gain: Optional per-arm values,
            shape (N,) (k [1/s], α [1/s], d [m], K of g); the problem's by default.
    """

    def __init__(
        self,
        problem: ControlProblem,
        count: int,
        settings: RNNSettings | None = None,
        control_dt: float = 1e-3,
        gain=None,
        joint_limit_gain=None,
        safety_distance=None,
        class_k_gain=None,
    ):
        if not (isinstance(count, (int, np.integer)) and not isinstance(count, bool) and count >= 1):
            raise InvalidInput(f"count must be an integer >= 1, got {count!r}")
        if problem.parameters.class_k.kind == "custom":
            raise InvalidInput("the batched controller needs a shipped class-K kind, not a callable")
        if problem.has_external:
            why = "their rows are filled in Python, for one arm"
            raise InvalidInput(f"the batched controller cannot run meshes or point clouds ({why})")
        self.problem, self.count = problem, int(count)
        self.control_dt = float(control_dt)
        self.robot = problem.robot
        self.assembly = Assembly(problem, self.control_dt)
        self._settings = settings or RNNSettings()
        p = problem.parameters
        a = self.assembly
        gain_ = _per_arm(gain, p.gain, count, "gain")
        alpha_ = _per_arm(joint_limit_gain, p.joint_limit_gain, count, "joint_limit_gain")
        safety_ = _per_arm(safety_distance, p.safety_distance, count, "safety_distance", True)
        kgain_ = _per_arm(class_k_gain, p.class_k.gain, count, "class_k_gain")
        self._arm = RNNTick(a, RNN(self._settings, self.control_dt))
        V = self.robot.views
        self.J = np.repeat(np.asarray(V.J)[None], count, axis=0)
        self.oMi = np.repeat(np.asarray(V.oMi)[None], count, axis=0)
        self.ib = np.repeat(a.ib[None], count, axis=0)
        self.fb = np.repeat(a.fb[None], count, axis=0)
        o = offsets(a.ib)
        rows, near = FLOAT_SEGMENTS.index("rows"), FLOAT_SEGMENTS.index("near")
        self.rows = self.fb[:, o[rows] : o[rows + 1]].reshape(count, -1, a.rows.shape[1])
        self.near = self.fb[:, o[near] : o[near + 1]].reshape(count, -1, a.near.shape[1])
        self._ib0 = a.ib.copy()  # the tables, and no pair in any row slot
        self.params = self.fb[:, : a.params.shape[0]]  # params is the first segment
        self.params[:, P_GAIN] = gain_
        self.params[:, P_ALPHA] = alpha_
        self.params[:, P_SAFETY] = safety_
        self.params[:, P_KGAIN] = kgain_
        self.out = np.zeros((count, self.robot.n))
        self.status = np.zeros(count, dtype=np.int64)
        self.reset()

    def reset(self) -> None:
        """Forget every arm's network state (and which pair holds which row slot)."""
        a = self.assembly
        self.ib[:] = self._ib0
        self.lam = np.zeros((self.count, a.A.shape[0] + a.G.shape[0]))
        self.out[:] = 0.0

    @property
    def clearance(self) -> np.ndarray:
        """Each critical sphere's nearest-obstacle clearance of the latest step per arm, shape
        (N, a) [m] (beyond the activation distance a lower bound)."""
        return self.near[:, :, 0]

    @property
    def steps(self) -> np.ndarray:
        """Implicit steps taken by each arm in the latest step, shape (N,)."""
        return self.params[:, P_STEPS].astype(np.int64)

    def kinematics(self, q: np.ndarray) -> None:
        """Pinocchio's joint data of every arm (q of shape (N, nq)), copied into the batch."""
        model, data, V = self.robot.model, self.robot.data, self.robot.views
        cjj = pin.computeJointJacobians
        for p in range(self.count):
            cjj(model, data, q[p])
            V.refresh()
            self.J[p] = V.J
            self.oMi[p] = V.oMi

    def solve(self, q: np.ndarray, t: float) -> np.ndarray:
        """The compiled part of a step (assembly + RNN for all arms) on the kinematics filled."""
        p = self.problem
        p.prepare(t)
        rnn_tick_batch(
            q, float(t), self.J, self.oMi, self.ib, self.fb, p.target_packed, p.prims, self.assembly.ext,
            self.lam, self.out, self.status,
        )  # fmt: skip
        bad = np.flatnonzero(self.status != OK)
        if bad.size:
            check_status(int(self.status[bad[0]]), q[bad[0]], t)
        return self.out

    def step(self, q: np.ndarray, t: float) -> np.ndarray:
        """Commands θ̇ of shape (N, n) [rad/s] at configurations ``q`` (N, nq) and ``t`` [s].

        The returned array is an internal buffer, overwritten by the next call.
        """
        q = np.ascontiguousarray(q, dtype=float)
        if q.shape != (self.count, self.robot.nq):
            raise InvalidInput(f"q must have shape {(self.count, self.robot.nq)}, got {q.shape}")
        if not np.isfinite(q).all():
            raise InvalidInput("q must be finite")
        self.kinematics(q)
        return self.solve(q, t)
