"""A fast control tick: Pinocchio kinematics, then one compiled kernel for QP (11) + RNN (15).

:class:`FastController` gives the same θ̇ as ``Controller(problem, "rnn")`` (to round-off)
for point-set obstacles, the shipped class-K kinds and circle / fixed-point targets, but
with no Python between the kinematics and the command: Pinocchio fills the frame
Jacobians and positions (``computeJointJacobians`` + ``updateFramePlacements`` +
``getFrameJacobian``), and :func:`rnnctl.fast.kernels.tick` assembles (11b)–(11d) into
preallocated buffers and advances the network with ``newton_steps``.

:class:`BatchedFastController` steps many independent arms (same robot, target and
obstacles; per-arm gains, safety distance and class-K gain) in one kernel call, for
parameter sweeps.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from rnnctl.exceptions import InvalidInput
from rnnctl.fast import kernels
from rnnctl.obstacles.point_set import PointSet
from rnnctl.qp.problem import ControlProblem
from rnnctl.qp.targets import Circle, FixedPoint
from rnnctl.solvers.rnn import RNNSettings
from rnnctl.solvers.rnn_kernels import workspace_size

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass(frozen=True)
class _Spec:
    """Everything of a ControlProblem the kernel needs, as arrays."""

    axes: np.ndarray
    q_min: np.ndarray
    q_max: np.ndarray
    v_max: np.ndarray
    center: np.ndarray
    tu: np.ndarray
    tv: np.ndarray
    radius: float
    omega: float
    phase: float
    radii: np.ndarray
    obs0: np.ndarray
    obs_vel: np.ndarray
    k_code: int
    k_slope: float
    rows: int


def _spec(problem: ControlProblem) -> _Spec:
    robot, p = problem.robot, problem.parameters
    m = robot.m
    target = problem.target
    if isinstance(target, Circle):
        center, tu, tv = target.center, target.u, target.v
        radius, omega, phase = target.radius, target.omega, target.phase
    elif isinstance(target, FixedPoint):
        center, tu, tv = target.point, np.zeros(m), np.zeros(m)
        radius, omega, phase = 0.0, 0.0, 0.0
    else:
        raise InvalidInput(
            f"the fast controller supports circle and point targets, got {type(target).__name__}"
        )
    points, vels = [], []
    for ob in problem.obstacles:
        if not isinstance(ob, PointSet):
            raise InvalidInput(
                f"the fast controller supports point-set obstacles only, got {type(ob).__name__}"
            )
        points.append(ob.points0)
        vels.append(np.broadcast_to(ob.velocity, ob.points0.shape))
    obs0 = np.ascontiguousarray(np.concatenate(points)) if points else np.zeros((0, m))
    obs_vel = np.ascontiguousarray(np.concatenate(vels)) if vels else np.zeros((0, m))
    if p.class_k.kind not in kernels.CLASS_K_CODES:
        raise InvalidInput(
            f"the fast controller supports class-K kinds {', '.join(kernels.CLASS_K_CODES)}, "
            f"got {p.class_k.kind!r}"
        )
    return _Spec(
        np.array(robot.task_axes, dtype=np.int64),
        robot.q_min.copy(),
        robot.q_max.copy(),
        robot.v_max.copy(),
        np.array(center, float),
        np.array(tu, float),
        np.array(tv, float),
        float(radius),
        float(omega),
        float(phase),
        np.array(robot.radii, float),
        obs0,
        obs_vel,
        kernels.CLASS_K_CODES[p.class_k.kind],
        float(p.class_k.slope),
        problem.n_rows,
    )


def _check_settings(settings: RNNSettings, control_dt: float) -> float:
    if settings.variant != "newton":
        raise InvalidInput(f"the fast controller runs the 'newton' RNN variant, got {settings.variant!r}")
    if not (np.isfinite(control_dt) and control_dt > 0):
        raise InvalidInput(f"control_dt must be positive [s], got {control_dt!r}")
    return settings.implicit_scale * settings.epsilon / (control_dt / settings.substeps)


def _pack(
    sp: _Spec, params, settings: RNNSettings, reg: float, alpha=None, gain=None, safety=None, k_gain=None
) -> np.ndarray:
    """The packed float vector of :func:`rnnctl.fast.kernels.tick` (per-arm values override)."""
    scalars = [
        params.joint_limit_gain if alpha is None else alpha,
        params.gain if gain is None else gain,
        sp.radius,
        sp.omega,
        sp.phase,
        params.safety_distance if safety is None else safety,
        params.class_k.gain if k_gain is None else k_gain,
        sp.k_slope,
        settings.tracking_leak,
        settings.safety_leak,
        settings.tolerance,
        reg,
    ]
    return np.concatenate(
        [
            sp.q_min,
            sp.q_max,
            sp.v_max,
            sp.center,
            sp.tu,
            sp.tv,
            sp.radii,
            sp.obs0.ravel(),
            sp.obs_vel.ravel(),
            np.array(scalars, dtype=float),
        ]
    )


def _pack_ints(sp: _Spec, settings: RNNSettings) -> np.ndarray:
    n, m, a, b = sp.q_min.shape[0], sp.axes.shape[0], sp.radii.shape[0], sp.obs0.shape[0]
    return np.array([n, m, a, b, sp.k_code, settings.substeps, *sp.axes], dtype=np.int64)


def _work_size(sp: _Spec) -> tuple[int, int]:
    """(rows k of C, length of the work vector)."""
    n, m, a, b = sp.q_min.shape[0], sp.axes.shape[0], sp.radii.shape[0], sp.obs0.shape[0]
    k = m + sp.rows
    return k, 2 * k + 3 * n + a * b + workspace_size(k, n) + 2


class FastController:
    """Controller(problem, "rnn") with a compiled tick.

    Args:
        problem: The QP builder; point-set obstacles, a circle or point target and a
            shipped class-K kind are required (InvalidInput otherwise).
        settings: RNN settings (``newton`` variant); :class:`RNNSettings` defaults if omitted.
        control_dt: Control period Δt in [s].

    Attributes:
        clearance: |O_j A_i| − r_i of the latest tick, shape (a·b,), in [m].
    """

    def __init__(
        self, problem: ControlProblem, settings: RNNSettings | None = None, control_dt: float = 1e-3
    ):
        self.problem = problem
        self.settings = settings or RNNSettings()
        self.control_dt = float(control_dt)
        self._reg = _check_settings(self.settings, self.control_dt)
        self._spec = _spec(problem)
        robot = problem.robot
        self._model, self._data = robot.model, robot.model.createData()
        self._fids = [robot.task_frame_id, *robot.point_frame_ids]
        n, a = robot.n, robot.a
        sp = self._spec
        k, size = _work_size(sp)
        self._Jf = np.zeros((len(self._fids), 6, n))
        self._Pf = np.zeros((len(self._fids), 3))
        self._sf = _pack(sp, problem.parameters, self.settings, self._reg)
        self._si = _pack_ints(sp, self.settings)
        self._C, self._w = np.zeros((k, n)), np.zeros(size)
        e = 2 * k + 2 * n
        self._lb, self._ub = self._w[2 * k : 2 * k + n], self._w[2 * k + n : e]
        ab = a * sp.obs0.shape[0]
        self.clearance = self._w[e : e + ab]
        self._qdot = self._w[e + ab : e + ab + n]
        self.reset()

    def reset(self) -> None:
        """Forget the network state (λ1, λ2 = 0)."""
        self.lam = np.zeros(self._C.shape[0])

    def kinematics(self, q: np.ndarray) -> None:
        """Fill the frame Jacobians and positions at ``q`` [rad] with Pinocchio."""
        model, data, Jf, Pf = self._model, self._data, self._Jf, self._Pf
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        oMf = data.oMf
        for k, fid in enumerate(self._fids):
            Jf[k] = pin.getFrameJacobian(model, data, fid, _LWA)
            Pf[k] = oMf[fid].translation

    def step(self, q: np.ndarray, t: float) -> np.ndarray:
        """Joint velocity command θ̇ [rad/s] at ``q`` [rad] (float64, shape (n,)) and ``t`` [s].

        The returned array is an internal buffer, overwritten by the next call.
        """
        self.kinematics(q)
        kernels.tick(q, float(t), self._Jf, self._Pf, self._sf, self._si, self.lam, self._C, self._w)
        return self._qdot

    @property
    def steps(self) -> int:
        """Implicit steps taken in the latest tick."""
        return int(self._w[-2])

    @property
    def residual(self) -> float:
        """KKT residual ‖P(λ + ∇φ) − λ‖∞ after the latest tick."""
        return float(self._w[-1])


class BatchedFastController:
    """N independent copies of a :class:`FastController` problem, stepped in one kernel call.

    The arms share the robot, target, obstacles and RNN settings; each has its own state
    and, for parameter sweeps, its own k, α, d and class-K gain.

    Args:
        problem: The QP builder (as for :class:`FastController`); its parameters are the
            default of every arm.
        count: Number of arms N.
        settings: RNN settings (``newton`` variant).
        control_dt: Control period Δt in [s].
        gain, joint_limit_gain, safety_distance, class_k_gain: Optional per-arm values,
            shape (N,) (k [1/s], α [1/s], d [m], K of g).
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
        if not (isinstance(count, int) and count >= 1):
            raise InvalidInput(f"count must be an integer >= 1, got {count!r}")
        self.problem, self.count = problem, count
        self.settings = settings or RNNSettings()
        self.control_dt = float(control_dt)
        self._reg = _check_settings(self.settings, self.control_dt)
        self._spec = _spec(problem)
        p = problem.parameters

        def per_arm(value, default, name, nonneg=False):
            arr = (
                np.full(count, float(default)) if value is None else np.array(value, dtype=float).reshape(-1)
            )
            if (
                arr.shape != (count,)
                or not np.all(np.isfinite(arr))
                or np.any(arr < 0 if nonneg else arr <= 0)
            ):
                raise InvalidInput(
                    f"{name} must be {count} finite {'non-negative' if nonneg else 'positive'} "
                    f"numbers, got {value!r}"
                )
            return arr

        self.gain = per_arm(gain, p.gain, "gain")
        self.joint_limit_gain = per_arm(joint_limit_gain, p.joint_limit_gain, "joint_limit_gain")
        self.safety_distance = per_arm(safety_distance, p.safety_distance, "safety_distance", nonneg=True)
        self.class_k_gain = per_arm(class_k_gain, p.class_k.gain, "class_k_gain")
        robot = problem.robot
        self._model, self._data = robot.model, robot.model.createData()
        self._fids = [robot.task_frame_id, *robot.point_frame_ids]
        n, a = robot.n, robot.a
        sp = self._spec
        k, size = _work_size(sp)
        f = len(self._fids)
        self._Jf, self._Pf = np.zeros((count, f, 6, n)), np.zeros((count, f, 3))
        self._sf = np.stack(
            [
                _pack(
                    sp,
                    p,
                    self.settings,
                    self._reg,
                    self.joint_limit_gain[i],
                    self.gain[i],
                    self.safety_distance[i],
                    self.class_k_gain[i],
                )
                for i in range(count)
            ]
        )
        self._si = _pack_ints(sp, self.settings)
        self._C, self._w = np.zeros((count, k, n)), np.zeros((count, size))
        e = 2 * k + 2 * n
        ab = a * sp.obs0.shape[0]
        self.clearance = self._w[:, e : e + ab]
        self._qdot = self._w[:, e + ab : e + ab + n]
        self.reset()

    def reset(self) -> None:
        """Forget every arm's network state."""
        self.lam = np.zeros((self.count, self._C.shape[1]))

    def kinematics(self, q: np.ndarray) -> None:
        """Frame Jacobians and positions of every arm, q of shape (N, n) [rad], by Pinocchio."""
        model, data, Jf, Pf, fids = self._model, self._data, self._Jf, self._Pf, self._fids
        cjj, ufp, gfj = pin.computeJointJacobians, pin.updateFramePlacements, pin.getFrameJacobian
        oMf = data.oMf
        for p in range(self.count):
            cjj(model, data, q[p])
            ufp(model, data)
            Jp, Pp = Jf[p], Pf[p]
            for k, fid in enumerate(fids):
                Jp[k] = gfj(model, data, fid, _LWA)
                Pp[k] = oMf[fid].translation

    def solve(self, q: np.ndarray, t: float) -> np.ndarray:
        """The kernel part of a step (QP assembly + RNN), on the kinematics already filled."""
        kernels.tick_batch(q, float(t), self._Jf, self._Pf, self._sf, self._si, self.lam, self._C, self._w)
        return self._qdot

    @property
    def steps(self) -> np.ndarray:
        """Implicit steps taken by each arm in the latest step, shape (N,)."""
        return self._w[:, -2].astype(np.int64)

    def step(self, q: np.ndarray, t: float) -> np.ndarray:
        """Commands θ̇ of shape (N, n) [rad/s] for joint angles ``q`` of shape (N, n) [rad] at ``t`` [s].

        The returned array is an internal buffer, overwritten by the next call.
        """
        q = np.ascontiguousarray(q, dtype=float)
        if q.shape != self._qdot.shape:
            raise InvalidInput(f"q must have shape {self._qdot.shape}, got {q.shape}")
        self.kinematics(q)
        return self.solve(q, t)


@dataclass
class FastRun:
    """A closed-loop run of the fast controller.

    Attributes:
        t: (T,) [s]. q: (T, n) [rad]. qdot: (T, n) [rad/s]. min_clearance: (T,) smallest
        clearance per tick [m] (inf without obstacles). wall_time: whole loop [s].
    """

    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    min_clearance: np.ndarray
    wall_time: float


def simulate_fast(scenario, settings: RNNSettings | None = None, duration: float | None = None) -> FastRun:
    """Closed loop θ(t+Δt) = θ(t) + Δt·θ̇ of ``scenario`` with a :class:`FastController`.

    Args:
        scenario: A :class:`~rnnctl.scenario.Scenario` with point-set obstacles.
        settings: RNN settings (the scenario's if omitted).
        duration: Simulated time in [s] (the scenario's if omitted).
    """
    robot = scenario.load_robot()
    problem = scenario.control_problem(robot)
    ctl = FastController(problem, settings or scenario.rnn, scenario.control_dt)
    dt = scenario.control_dt
    ticks = int(round((duration or scenario.duration) / dt)) + 1
    n = robot.n
    qs, qds = np.empty((ticks, n)), np.empty((ticks, n))
    clear = np.empty((ticks, ctl.clearance.size))
    q = scenario.q0.astype(float).copy()
    step, clearance = ctl.step, ctl.clearance
    start = time.perf_counter()
    for k in range(ticks):
        qd = step(q, k * dt)
        qs[k] = q
        qds[k] = qd
        clear[k] = clearance
        q = q + dt * qd
    wall = time.perf_counter() - start
    min_clear = clear.min(axis=1) if clear.shape[1] else np.full(ticks, np.inf)
    return FastRun(np.arange(ticks) * dt, qs, qds, min_clear, wall)
