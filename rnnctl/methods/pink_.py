r"""pink (Caron et al.) as an external peer: ``pink.solve_ik`` with spherical barriers.

Per tick, on a copy of the robot's Pinocchio model with one fixed frame per obstacle
point (moved to the obstacle's position at t), pink solves

.. math::

    \min_{\Delta q}\ \|J_x\Delta q + \gamma\,e\|^2 + \text{pink's damping and safe-displacement
    terms}\quad\text{s.t.}\quad \tfrac{\partial h_{ij}}{\partial q}\tfrac{\Delta q}{\Delta t}
    \ge -\kappa\,\frac{h_{ij}}{1 + |h_{ij}|},\quad h_{ij} = |A_i - O_j|^2 - d_{min,ij}^2,

plus pink's configuration and velocity limits, with DAQP, and returns θ̇ = Δq/Δt. The task
is pink's ``FrameTask`` on rnnctl's task frame (position cost 1, orientation cost 0, its
target orientation the current one) with gain γ = kΔt, i.e. the feedback k(x_d − x) of
(11b) without the feed-forward ẋ_d (a pink task is a cost on the pose error). Each
(critical point A_i, obstacle point O_j) pair is one ``BodySphericalBarrier`` with
d_min = r_i + R_j + d (R_j the sphere's radius, 0 for a point) and gain κ (default 200,
pink's own gain function h/(1 + |h|)); critical points fixed to the base get none
(:func:`moving_points`). pink's barriers see no obstacle velocity.

pink 4.4 expresses distances between frame origins only: point sets and spheres map onto
it, cylinders, boxes and capsules do not (their nearest point moves over the surface):
:class:`PinkUnsupported` is raised for them and the sweep records the run as skipped.
pink's safe-displacement cost is off (gain 0; pink's default is 3): for
``BodySphericalBarrier`` it is a Tikhonov term 3/|∂h/∂q|² · |Δq|² per barrier, which at
Δt = 2 ms outweighs the task cost |JΔq + γe|² by orders of magnitude (Δq ~ 1e-3 rad), and
with it the arm hardly tracks (max error p50 0.37 m on a first 8-scene sweep).

A ``NoSolutionFound`` from pink is a tick where the solver gave nothing usable: the
controller stops the arm (``stopped`` tick), as for every other solver.

Sources: S. Caron et al., pink (github.com/stephane-caron/pink) 4.4, ``solve_ik`` and
``BodySphericalBarrier``; Needs the optional extra ``rnnctl[peers]`` (``pin-pink``).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import qpsolvers

from rnnctl.controller import Controller
from rnnctl.exceptions import RnnctlError
from rnnctl.obstacles.point_set import PointSet
from rnnctl.obstacles.sphere import Sphere
from rnnctl.solvers.base import Solver

#: Barrier gain κ (the value the issue tried on the paper's scenarios).
BARRIER_GAIN = 200.0


class PinkUnsupported(RnnctlError):
    """pink cannot express this scene (an obstacle kind, or pink is not installed)."""


class PinkPeer(Solver):
    """``pink.solve_ik`` on the controller's robot, target and obstacles.

    Args:
        barrier_gain: κ of every barrier (default :data:`BARRIER_GAIN`).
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

    def bind(self, problem) -> None:
        """Build pink's model (obstacle frames), barriers and task for ``problem``."""
        import pink

        robot, d = problem.robot, problem.parameters.safety_distance
        radii = []
        for k, ob in enumerate(problem.obstacles):
            if isinstance(ob, PointSet):
                radii += [0.0] * ob.count
            elif isinstance(ob, Sphere):
                radii.append(ob.radius)
            else:
                raise PinkUnsupported(
                    f"pink 4.4 cannot express obstacle {k} ({type(ob).__name__}): its barriers measure "
                    "distances between frame origins (points and spheres only)"
                )
        self.problem = problem
        self.model = robot.model.copy()
        self.obstacle_frames = [
            self.model.addFrame(
                pin.Frame(f"rnnctl_obstacle_{j}", 0, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME)
            )
            for j in range(len(radii))
        ]
        self.data = self.model.createData()
        self.axes = list(robot.task_axes) if problem.space_dim != 3 else [0, 1, 2]
        self.task = pink.FrameTask("rnnctl_task", position_cost=1.0, orientation_cost=0.0)
        self.barriers = [
            pink.barriers.BodySphericalBarrier(
                (f"rnnctl_cp_{cp.name}", f"rnnctl_obstacle_{j}"),
                d_min=cp.radius + radii[j] + d,
                gain=self.barrier_gain,
                safe_displacement_gain=self.safe_displacement_gain,
            )
            for cp in moving_points(robot)
            for j in range(len(radii))
        ]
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

        points = self.problem.reference_points(self.t)
        for fid, p in zip(self.obstacle_frames, points, strict=True):
            full = np.zeros(3)
            full[self.axes] = p
            self.model.frames[fid].placement = pin.SE3(np.eye(3), full)
        config = pink.Configuration(self.model, self.data, self.q, copy_data=False)
        goal = np.array(assembly.pos[0])
        m = len(self.axes)
        goal[self.axes] = assembly.task[0, :m]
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


def moving_points(robot) -> list:
    """The critical points whose Jacobian is not identically zero (checked at 3 random q).

    A point fixed to the base (e.g. on the iiwa's and the Panda's shoulder axis) gets no
    barrier: its distance cannot change, and pink's safe-displacement weight divides by
    |∂h/∂q|² = 0 (NaN in the QP).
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
        solver.bind(problem)
        super().__init__(problem, solver, control_dt)

    def step(self, q: np.ndarray, t: float) -> np.ndarray:
        self.solver.observe(q, t)
        return super().step(q, t)
