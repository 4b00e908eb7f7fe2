r"""NEO (Haviland & Corke 2021) in full: slack on the task, manipulability, velocity dampers.

Each tick solves, exactly (DAQP, the Table-1 methods' :class:`~rnnctl.methods.exact.ExactQP`),

.. math::

    \min_{\dot\theta,\,\delta}\ \tfrac12\,\lambda_q|\dot\theta|^2 + \tfrac{1}{2e}|\delta|^2
        - \lambda_m J_m^T\dot\theta
    \quad\text{s.t.}\quad J\dot\theta + \delta = \dot x_d + k(x_d - x)\ (11b),\quad
    J_o\dot\theta \le \xi\frac{d_{ij} - d_s}{d_i - d_s} - n^T\dot O_j\ (d_{ij} < d_i),

    \max(-\dot\theta^+,\ -\eta\tfrac{\rho^-_j - \rho_s}{\rho_i - \rho_s}) \le \dot\theta_j \le
    \min(\dot\theta^+,\ \eta\tfrac{\rho^+_j - \rho_s}{\rho_i - \rho_s}),\qquad |\delta| \le \delta^+,

where e = |x_d − x|₁ is the task error (NEO's weight 1/e: the slack is cheap far from the
path and dear on it), m = √det(J Jᵀ) the manipulability of the task Jacobian J (the task
frame's rows of (11b)) and J_m = ∂m/∂θ its gradient, m·tr((J Jᵀ)⁻¹ H_i Jᵀ) with
H_i = ∂J/∂θ_i from Pinocchio (``computeJointJacobiansTimeVariation`` with θ̇ = e_i, whose
frame Jacobian time variation is then ∂J/∂θ_i); ρ±_j = θ±_j − θ_j are the distances to
the joint limits (a damper acts within ρ_i of a limit); the obstacle rows are NEO's
velocity damper (:mod:`rnnctl.methods.damper`) on rnnctl's critical points (d_ij the
clearance, d_s the scene's d). The command is θ̇; the slack δ is what the task gives up,
so the QP stays feasible where (11) is not; on a tick where even this QP has no solution
(the obstacle dampers against the velocity bounds) it is softened like every exact QP of
rnnctl (:meth:`~rnnctl.solvers.QPSolver.soften`) and the tick is counted infeasible.

Parameters (:data:`PARAMETERS`), from the NEO reference implementation
(``examples/neo.py`` of Peter Corke's robotics-toolbox-python, by J. Haviland: ``Y = 0.01``,
``Q[n:, n:] = (1 / e) * I``, slack bounds ±10, ``joint_velocity_damper(ps=0.05, pi=0.9)``
with gain 1, ``link_collision_damper(..., 0.3, 0.05, 1.0)`` i.e. d_i = 0.3 m, d_s = 0.05 m,
ξ = 1, and ``c = −jacobm()``, i.e. λ_m = 1): λ_q = 0.01, δ⁺ = 10 (task units per second),
ρ_s = 0.05 rad, ρ_i = 0.9 rad, η = 1 rad/s, d_i − d_s = 0.25 m, ξ = 1 m/s, λ_m = 1.
Where rnnctl differs, and why: e is floored at :data:`ERROR_FLOOR` (1e-6 m, slack weight at
most 1e6, rnnctl's own tracking-slack weight), since NEO's 1/e is unbounded on the path;
the task is rnnctl's (position on the task axes, or pose), not NEO's 6-D pose servo; d_s is
the scene's safety distance (NEO's 0.05 m is the iiwa and Panda scenes' d).

Source: J. Haviland and P. Corke, "NEO: A novel expeditious optimisation algorithm for
reactive motion control of manipulators", IEEE Robotics and Automation Letters 6(2),
2021 (its QP: the slack, the manipulability term, the joint and collision dampers).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
import pinocchio as pin
import qpsolvers

from rnnctl.controller import Controller
from rnnctl.exceptions import InvalidInput
from rnnctl.methods._kinematic import check_positive
from rnnctl.methods.damper import DAMPER_GAIN, INFLUENCE_WIDTH, VelocityDamper
from rnnctl.qp.tasks import POSE

#: Floor of the task error e in the slack weight 1/e [m].
ERROR_FLOOR = 1e-6


@dataclass(frozen=True)
class NEOParameters:
    """NEO's parameters (defaults: the reference implementation's, see the module docstring).

    Attributes:
        joint_weight: λ_q, weight of |θ̇|² in the cost.
        manipulability_gain: λ_m, weight of −J_mᵀθ̇ (0: no manipulability term).
        slack_bound: δ⁺, bound of each slack [task units/s].
        joint_stop: ρ_s, closest approach to a joint limit [rad].
        joint_influence: ρ_i, distance to a limit within which its damper acts [rad].
        joint_gain: η of the joint dampers [rad/s].
        damper_gain: ξ of the obstacle dampers [m/s].
        influence_width: d_i − d_s of the obstacle dampers [m].
    """

    joint_weight: float = 0.01
    manipulability_gain: float = 1.0
    slack_bound: float = 10.0
    joint_stop: float = 0.05
    joint_influence: float = 0.9
    joint_gain: float = 1.0
    damper_gain: float = DAMPER_GAIN
    influence_width: float = INFLUENCE_WIDTH

    def __post_init__(self) -> None:
        check_positive(
            "neo", **{f.name: getattr(self, f.name) for f in fields(self) if f.name != "manipulability_gain"}
        )  # noqa: E501
        g = self.manipulability_gain
        if isinstance(g, bool) or not isinstance(g, (int, float)) or not (np.isfinite(g) and g >= 0):
            raise InvalidInput(f"neo manipulability_gain must be a number >= 0, got {g!r}")
        if self.joint_stop >= self.joint_influence:
            raise InvalidInput(
                f"neo joint_stop ({self.joint_stop}) must be below joint_influence ({self.joint_influence})"
            )


#: The parameters of the reference implementation.
PARAMETERS = NEOParameters()


class Manipulability:
    """m = √det(J Jᵀ) of the task frame's rows and its gradient J_m = ∂m/∂θ (Pinocchio).

    Args:
        robot: The :class:`~rnnctl.robot.Robot`.
        rows: Rows of the task frame's LOCAL_WORLD_ALIGNED Jacobian (6, n) that the task
            tracks: the task axes of a position task, all six for a pose.
    """

    def __init__(self, robot, rows):
        self.robot, self.rows = robot, list(rows)
        self.model = robot.model
        self.data = self.model.createData()
        self.frame = robot.task_frame_id

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """J at ``q``, shape (len(rows), n)."""
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        J = pin.getFrameJacobian(self.model, self.data, self.frame, pin.LOCAL_WORLD_ALIGNED)
        return J[self.rows]

    def value(self, q: np.ndarray) -> float:
        """m(q) = √det(J Jᵀ)."""
        J = self.jacobian(q)
        return float(np.sqrt(max(np.linalg.det(J @ J.T), 0.0)))

    def gradient(self, q: np.ndarray) -> tuple[float, np.ndarray]:
        """(m, J_m) at ``q``; J_m has shape (n,)."""
        J = self.jacobian(q)
        JJ = J @ J.T
        m = float(np.sqrt(max(np.linalg.det(JJ), 0.0)))
        try:
            inv = np.linalg.inv(JJ)
        except np.linalg.LinAlgError:  # at a singularity: m = 0, and the pseudo-inverse's gradient
            inv = np.linalg.pinv(JJ)
        K = inv @ J  # tr(inv H Jᵀ) = Σ_ab H_ab (inv J)_ab (inv is symmetric)
        model, data, frame, rows = self.model, self.data, self.frame, self.rows
        n = model.nv
        grad = np.empty(n)
        unit = np.zeros(n)
        for i in range(n):  # ∂J/∂θ_i: the time variation of J along the velocity e_i
            unit[i] = 1.0
            pin.computeJointJacobiansTimeVariation(model, data, q, unit)
            unit[i] = 0.0
            H = pin.getFrameJacobianTimeVariation(model, data, frame, pin.LOCAL_WORLD_ALIGNED)[rows]
            grad[i] = m * float(np.vdot(H, K))
        return m, grad


class NEO(VelocityDamper):
    """NEO's QP per tick (see the module docstring), solved exactly; needs q, so it runs in a
    :class:`NEOController`.

    Args:
        parameters: :class:`NEOParameters` (default :data:`PARAMETERS`).
    """

    name = "neo"

    def __init__(self, parameters: NEOParameters = PARAMETERS, feasibility_tolerance: float = 1e-6):
        if not isinstance(parameters, NEOParameters):
            raise InvalidInput(f"neo parameters must be NEOParameters, got {parameters!r}")
        super().__init__(parameters.damper_gain, parameters.influence_width, feasibility_tolerance)
        self.parameters = parameters
        self.q: np.ndarray | None = None
        self._bound = None

    def describe(self) -> dict:
        p = self.parameters
        return {**super().describe(), **{f.name: getattr(p, f.name) for f in fields(p)}}

    def bind(self, problem) -> None:
        """Set up the manipulability and the QP's arrays for ``problem``'s shapes."""
        robot = problem.robot
        rows = list(range(6)) if problem.task.code == POSE else list(robot.task_axes)
        self.manipulability = Manipulability(robot, rows)
        self.m = float("nan")
        self._bound = None

    def observe(self, q: np.ndarray) -> None:
        """The tick's configuration (the manipulability gradient needs it)."""
        self.q = np.asarray(q, dtype=float)

    def _arrays(self, assembly):
        """NEO's QP in qpsolvers' form over x = [θ̇; δ], views on arrays kept for the run."""
        if self._bound is not None and self._bound[0] is assembly:
            return self._bound[1]
        n, mt, r = assembly.P.shape[0], assembly.A.shape[0], assembly.G.shape[0]
        P = np.zeros((n + mt, n + mt))
        A = np.zeros((mt, n + mt))
        A[:, n:] = np.eye(mt)
        G = np.zeros((r, n + mt))
        problem = qpsolvers.Problem(
            P, np.zeros(n + mt), G if r else None, np.zeros(r) if r else None, A, np.zeros(mt),
            np.zeros(n + mt), np.zeros(n + mt),
        )  # fmt: skip
        self._bound = (assembly, problem)
        return problem

    def _fill(self, assembly, problem) -> None:
        p = self.parameters
        n, mt = assembly.P.shape[0], assembly.A.shape[0]
        e = max(float(np.abs(assembly.task[2, :mt]).sum()), ERROR_FLOOR)
        problem.P[np.arange(n), np.arange(n)] = p.joint_weight
        problem.P[np.arange(n, n + mt), np.arange(n, n + mt)] = 1.0 / e
        problem.q[:] = 0.0
        if p.manipulability_gain > 0:
            self.m, grad = self.manipulability.gradient(self.q)
            problem.q[:n] = -p.manipulability_gain * grad
        problem.A[:, :n] = assembly.A
        problem.b[:] = assembly.b
        if problem.G is not None:
            super().obstacle_bounds(assembly)  # NEO's damper rows in assembly.h
            problem.G[:, :n] = assembly.G
            problem.h[:] = assembly.h
        lb, ub = self.joint_dampers(assembly)
        problem.lb[:n], problem.ub[:n] = lb, ub
        problem.lb[n:], problem.ub[n:] = -p.slack_bound, p.slack_bound

    def joint_dampers(self, assembly) -> tuple[np.ndarray, np.ndarray]:
        """The bounds of θ̇: ±θ̇⁺ and, within ρ_i of a joint limit, NEO's joint damper."""
        p, robot = self.parameters, assembly.robot
        q = self.q[robot.q_index]
        v = robot.v_max
        lb, ub = -v.copy(), v.copy()
        bounded = robot.bounded
        scale = p.joint_gain / (p.joint_influence - p.joint_stop)
        upper = np.where(bounded, robot.q_max - q, np.inf)
        lower = np.where(bounded, q - robot.q_min, np.inf)
        near_up, near_lo = upper < p.joint_influence, lower < p.joint_influence
        ub = np.where(near_up, np.minimum(ub, scale * (upper - p.joint_stop)), ub)
        lb = np.where(near_lo, np.maximum(lb, -scale * (lower - p.joint_stop)), lb)
        ub, lb = np.clip(ub, -v, v), np.clip(lb, -v, v)
        crossed = lb > ub
        mid = 0.5 * (lb + ub)
        return np.where(crossed, mid, lb), np.where(crossed, mid, ub)

    def solve_assembly(self, assembly) -> qpsolvers.Solution:
        if self.q is None:
            raise InvalidInput("neo needs the tick's q: run it in a NEOController (make_controller)")
        problem = self._arrays(assembly)
        self._fill(assembly, problem)
        full = self.step(problem)
        n = assembly.P.shape[0]
        sol = qpsolvers.Solution(assembly.qp())
        sol.found = bool(full.found) and full.x is not None
        sol.x = np.array(full.x[:n]) if sol.found else None
        sol.y = None if full.y is None else np.array(full.y)
        sol.z = None if full.z is None else np.array(full.z)
        sol.extras = {**(full.extras or {}), "slack": None if not sol.found else np.array(full.x[n:])}
        return sol


class NEOController(Controller):
    """A :class:`~rnnctl.controller.Controller` around :class:`NEO`: same box clip, stop
    fallback and metrics; it hands q to NEO before each tick."""

    def __init__(self, problem, solver: NEO | None = None, control_dt: float = 1e-3):
        solver = solver or NEO()
        solver.bind(problem)
        super().__init__(problem, solver, control_dt)

    def step(self, q: np.ndarray, t: float) -> np.ndarray:
        self.solver.observe(q)
        return super().step(q, t)
