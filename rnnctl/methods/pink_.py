r"""pink (Caron et al.) as an external peer: ``pink.solve_ik`` with a clearance barrier.

Per tick, pink solves

.. math::

    \min_{\Delta q}\ \|J_x\Delta q + \gamma\,e\|^2 + \text{pink's damping}
    \quad\text{s.t.}\quad \frac{\partial h_{ij}}{\partial q}\frac{\Delta q}{\Delta t}
    \ge -\kappa\,h_{ij},\quad h_{ij} = |O_j A_i| - r_i - d,

plus pink's configuration and velocity limits, with DAQP, and returns θ̇ = Δq/Δt. The task
is pink's ``FrameTask`` on rnnctl's task frame (position cost 1, orientation cost 0, its
target orientation the current one) with gain γ = kΔt, i.e. the feedback k(x_d − x) of
(11b) without the feed-forward ẋ_d (a pink task is a cost on the pose error).

The barrier is a ``pink.barriers.Barrier`` (:class:`ClearanceBarrier`) whose h and ∂h/∂q
are those of rnnctl's obstacle rows at the tick: h = D (clearance − d − margin) and
∂h/∂q = n_ijᵀ J_{A_i}, for the :data:`PAIRS` nearest pairs whose point can move. pink's
class-K term is linear, κh with κ = 200 /s (the paper's g = 200|D|), and it sees no
obstacle velocity. So pink gets the same body model and the same distances as every other
method, for every obstacle kind rnnctl has. pink's own barriers do not serve here: 4.4's
``BodySphericalBarrier`` measures distances between frame origins (points and spheres only,
no cylinder), and its ``SelfCollisionBarrier`` on a collision model of the points' spheres
and the obstacles' coal shapes gives the same rows but costs 5 ms a tick in Python (one
``getJointJacobian`` and ``np.allclose`` per pair): 15 s per 5 s scene.

pink's safe-displacement cost is off (gain 0): it is a Tikhonov term r/|∂h/∂q|² · |Δq|²,
which at Δt = 2 ms outweighs the task cost |JΔq + γe|² by orders of magnitude (Δq ~ 1e-3
rad), and with it the arm hardly tracks (max error p50 0.37 m on a first 8-scene sweep).

A ``NoSolutionFound`` from pink is a tick where the solver gave nothing usable: the
controller stops the arm (``stopped`` tick), as for every other solver.

Sources: S. Caron et al., pink (github.com/stephane-caron/pink) 4.4, ``solve_ik`` and
``barriers.Barrier``; needs the optional extra ``rnnctl[peers]`` (``pin-pink``; ``make
install`` has it).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import qpsolvers

from rnnctl.controller import Controller
from rnnctl.exceptions import RnnctlError
from rnnctl.qp.obstacle_rows import MARGIN
from rnnctl.qp.tasks import POSE
from rnnctl.solvers.base import Solver

#: Barrier gain κ [1/s] (the paper's K1 = 200 of g = 200|D|).
BARRIER_GAIN = 200.0
#: Pairs (critical point, obstacle primitive) pink's barrier keeps each tick: the nearest; a
#: farther pair cannot bind (its row asks ḣ ≥ −κh, κh in metres per second).
PAIRS = 16


class PinkUnsupported(RnnctlError):
    """pink cannot express this scene (an obstacle kind, or pink is not installed)."""


class PinkPeer(Solver):
    """``pink.solve_ik`` on the controller's robot, target and obstacles.

    Args:
        barrier_gain: κ of the collision barrier [1/s] (default :data:`BARRIER_GAIN`).
        safe_displacement_gain: pink's safe-displacement cost gain (default 0: off; see the
            module docstring).
        damping: pink's Tikhonov damping (pink's default 1e-12).
        qp_solver: Backend of ``solve_ik`` (default ``"daqp"``).
    """

    name = "pink"

    def __init__(
        self,
        barrier_gain: float = BARRIER_GAIN,
        safe_displacement_gain: float = 0.0,
        damping: float = 1e-12,
        qp_solver: str = "daqp",
    ):
        try:
            import pink  # noqa: F401
        except ImportError as exc:
            raise PinkUnsupported("pink is not installed: pip install 'rnnctl[peers]'") from exc
        self.barrier_gain, self.safe_displacement_gain = float(barrier_gain), float(safe_displacement_gain)
        self.damping, self.qp_solver = float(damping), qp_solver
        self.q, self.t = None, 0.0
        self.failures = 0

    def describe(self) -> dict:
        import pink

        return {
            "name": self.name,
            "pink": pink.__version__,
            "barrier_gain": self.barrier_gain,
            "safe_displacement_gain": self.safe_displacement_gain,
            "damping": self.damping,
            "qp_solver": self.qp_solver,
        }

    def bind(self, problem, control_dt: float) -> None:
        """Build pink's task and the clearance barrier for ``problem``."""
        import pink

        robot = problem.robot
        self.problem, self.dt = problem, float(control_dt)
        self.model, self.data = robot.model, robot.model.createData()
        self.axes = list(robot.task_axes) if problem.space_dim != 3 else [0, 1, 2]
        self.pose = problem.task.code == POSE  # a pose task tracks R_d too (the target's, packed)
        self.task = pink.FrameTask(
            "rnnctl_task", position_cost=1.0, orientation_cost=1.0 if self.pose else 0.0
        )
        self.task.gain = problem.parameters.gain * self.dt
        rows = robot.a * problem.obstacle_count  # + the self pairs: their rows are pair rows too
        rows += problem.bodies.self_pairs.shape[0] if problem.self_rows else 0
        self.barriers = [clearance_barrier(min(PAIRS, rows), self.barrier_gain)] if rows else []
        self._solution = None

    def observe(self, q: np.ndarray, t: float) -> None:
        """The tick's configuration and time (pink needs q, not only the kinematics)."""
        self.q, self.t = np.asarray(q, dtype=float), float(t)

    def reset(self) -> None:
        self.failures = 0

    def step(self, problem: qpsolvers.Problem) -> qpsolvers.Solution:
        raise PinkUnsupported("pink runs inside a PinkController (it needs q and t)")

    def solve_assembly(self, assembly) -> qpsolvers.Solution:
        import pink
        from pink.exceptions import NoSolutionFound

        for barrier in self.barriers:
            barrier.select(assembly)
        config = pink.Configuration(self.model, self.data, self.q, copy_data=False)
        goal = np.array(assembly.pos[0])
        m = len(self.axes)
        goal[self.axes] = assembly.task[0, :m]
        if self.pose:  # R_d of this tick (the assembly has evaluated the target: a callable's too)
            rotation = self.problem.target_packed[3:12].reshape(3, 3, order="F").copy()
        else:
            rotation = config.get_transform_frame_to_world("rnnctl_task").rotation
        self.task.set_target(pin.SE3(rotation, goal))
        dt = assembly.control_dt  # the controller's period
        self.task.gain = self.problem.parameters.gain * dt
        for barrier in self.barriers:  # obstacles move while q may not: drop pink's q-keyed cache
            barrier._Barrier__q_cache = None
        if self._solution is None:
            self._solution = qpsolvers.Solution(assembly.qp())
        sol = self._solution
        try:
            sol.x = pink.solve_ik(
                config,
                [self.task],
                dt,
                solver=self.qp_solver,
                damping=self.damping,
                barriers=self.barriers,
            )
            sol.found = bool(np.all(np.isfinite(sol.x)))
        except NoSolutionFound:
            self.failures += 1
            sol.x, sol.found = None, False
        sol.extras = {"infeasible": not sol.found}
        return sol


def clearance_barrier(dim: int, gain: float):
    """A :class:`ClearanceBarrier` (built on first use: pink is optional)."""
    import pink

    global ClearanceBarrier
    if ClearanceBarrier is None:

        class ClearanceBarrier(pink.barriers.Barrier):
            """pink barrier h = D of the ``dim`` nearest obstacle rows of the tick (see the module).

            :meth:`select` picks the rows from the tick's assembly before pink evaluates the
            barrier: finite D, a point that can move (a row of zeros is no constraint pink can
            keep), the nearest first; unused slots repeat the farthest chosen row.
            """

            def __init__(self, dim: int, gain: float):
                super().__init__(dim, gain=gain, safe_displacement_gain=0.0)
                self.h, self.jacobian = np.zeros(dim), None

            def select(self, assembly) -> None:
                D, G = assembly.rows[:, MARGIN], assembly.G
                usable = np.isfinite(D) & (np.abs(G).max(axis=1) > 0) if G.shape[0] else np.zeros(0, bool)
                order = np.flatnonzero(usable)
                order = order[np.argsort(D[order], kind="stable")][: self.dim]
                if not order.size:  # nothing near: a constraint that cannot bind
                    self.h, self.jacobian = np.full(self.dim, 1e3), np.zeros((self.dim, G.shape[1]))
                    return
                order = np.concatenate([order, np.full(self.dim - order.size, order[-1])])
                self.h, self.jacobian = D[order].copy(), -G[order]  # ∂h/∂q = nᵀJ_A = −(row of G)

            def compute_barrier(self, configuration) -> np.ndarray:
                return self.h

            def compute_jacobian(self, configuration) -> np.ndarray:
                return self.jacobian

    return ClearanceBarrier(dim, gain)


ClearanceBarrier = None


def moving_points(robot) -> list:
    """The critical points whose Jacobian is not identically zero (checked at 3 random q).

    A point fixed to the base (e.g. on the iiwa's shoulder axis) gets no barrier pair: its
    distance cannot change, and pink's safe-displacement weight divides by |∂h/∂q|² = 0
    (NaN in the QP).
    """
    rng = np.random.default_rng(0)
    lo, hi = np.where(robot.bounded, robot.q_min, -np.pi), np.where(robot.bounded, robot.q_max, np.pi)
    moving = np.zeros(robot.a, dtype=bool)
    for _ in range(3):
        kin = robot.kinematics(robot.configuration(rng.uniform(lo, hi)))
        moving |= np.abs(kin.point_jacobians).max(axis=(1, 2)) > 1e-9
    return [cp for cp, keep in zip(robot.critical_points, moving, strict=True) if keep]


class PinkController(Controller):
    """A :class:`~rnnctl.controller.Controller` around :class:`PinkPeer`: same box clip,
    stop fallback and metrics; it hands q and t to pink before each tick."""

    def __init__(self, problem, solver: PinkPeer | None = None, control_dt: float = 1e-3):
        solver = solver or PinkPeer()
        solver.bind(problem, control_dt)
        super().__init__(problem, solver, control_dt)

    def step(self, q: np.ndarray, t: float) -> np.ndarray:
        self.solver.observe(q, t)
        return super().step(q, t)
