"""Closed-loop kinematic simulation: q(t+Δt) = q(t) ⊕ Δt·θ̇, every tick logged.

One simulator for every controller: :func:`simulate` builds the scenario's problem and a
:class:`~rnnctl.controller.Controller` (any solver), or runs a controller you give it, and
returns the logged :class:`Trajectory` with its :class:`~rnnctl.sim.metrics.Metrics`.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, fields, replace

import numpy as np

from rnnctl.controller import Controller
from rnnctl.exceptions import InvalidInput
from rnnctl.qp.tasks import POSE
from rnnctl.robot.robot import Robot
from rnnctl.scenario import Scenario
from rnnctl.sim.metrics import Metrics, compute_metrics
from rnnctl.solvers import Solver, SolverSpec

#: Largest trajectory log a run may hold in memory [bytes].
MEMORY_BUDGET = 2 * 1024**3


#: Fields of the log that hold flags, and those that hold indices.
FLAGS = ("infeasible", "stopped", "clipped")
INDICES = ("closest_pair", "closest_self_pair", "unavoidable", "dropped")


@dataclass
class Trajectory:
    """Everything sampled at every tick k = 0 … ticks−1 (t = k·Δt).

    Its size follows the robot and the obstacles, not the number of pairs: per tick the
    nearest pair (of each kind) and each body's nearest clearance, never one value per pair.

    Attributes:
        t: (T,) [s]. q: (T, nq) configuration. qdot: (T, n) command [rad/s].
        x: (T, m) task position [m]. xd: (T, m) desired position [m].
        obstacle_points: (T, b, m) obstacles' reference points [m]. (The critical spheres'
        centres follow from q: :meth:`Robot.points_at <rnnctl.robot.Robot.points_at>`.)
        clearance: (T,) the nearest (critical sphere, obstacle) pair's clearance
        |O_j A_i| − r_i [m] (+inf: no obstacle; beyond the activation distance a lower
        bound). closest_points: (T, 2, m) its two surface points (sphere, obstacle) [m].
        closest_pair: (T, 2) its critical point and obstacle primitive (−1: none).
        body_clearance: (T, g) each body's (joint's spheres') nearest obstacle clearance [m].
        self_clearance: (T,) the nearest self pair's clearance |A_i A_k| − r_i − r_k [m]
        (+inf: no self pairs). closest_self_points: (T, 2, 3) its surface points [m].
        closest_self_pair: (T, 2) its two critical points. body_self_clearance: (T, g).
        unavoidable: (T,) rows no θ̇ in the box met. dropped: (T,) pairs left out by the
        row budget. lambda1: (T, mt), lambda2: (T, r) multipliers (−y and z of the
        solution). infeasible, stopped, clipped: (T,) flags of each tick (see
        :class:`~rnnctl.controller.TickInfo`). tick_time: (T,) wall time of kinematics + QP +
        solver [s]. orientation_error: (T,) |log(R_d Rᵀ)| [rad] of a pose task (empty
        otherwise). geometry_clearance: (T,) distance between the robot's collision
        geometry and the obstacles [m] (empty if not measured).
    """

    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    x: np.ndarray
    xd: np.ndarray
    obstacle_points: np.ndarray
    clearance: np.ndarray
    closest_points: np.ndarray
    closest_pair: np.ndarray
    body_clearance: np.ndarray
    self_clearance: np.ndarray
    closest_self_points: np.ndarray
    closest_self_pair: np.ndarray
    body_self_clearance: np.ndarray
    unavoidable: np.ndarray
    dropped: np.ndarray
    lambda1: np.ndarray
    lambda2: np.ndarray
    infeasible: np.ndarray
    stopped: np.ndarray
    clipped: np.ndarray
    tick_time: np.ndarray
    orientation_error: np.ndarray
    geometry_clearance: np.ndarray

    @classmethod
    def allocate(cls, ticks: int, dt: float, controller: Controller, geometry: bool) -> Trajectory:
        """Empty arrays for ``ticks`` ticks of ``controller``; refuse more than the memory budget."""
        shapes = cls.shapes(ticks, controller, geometry)
        need = sum(8 * int(np.prod(s)) for s in shapes.values())
        if need > MEMORY_BUDGET:
            raise InvalidInput(
                f"{ticks} ticks would need {need / 1024**3:.1f} GiB of trajectory log (limit "
                f"{MEMORY_BUDGET / 1024**3:.0f} GiB): shorten the duration or lengthen control_dt"
            )

        def empty(k, s):
            if k in FLAGS:
                return np.zeros(s, dtype=bool)
            if k in INDICES:
                return np.full(s, -1, dtype=np.int64)
            return np.zeros(s)

        arrays = {k: empty(k, s) for k, s in shapes.items()}
        arrays["t"] = np.arange(ticks) * dt
        return cls(**arrays)

    @staticmethod
    def shapes(ticks: int, controller: Controller, geometry: bool) -> dict[str, tuple[int, ...]]:
        p, robot = controller.problem, controller.robot
        m, b = p.space_dim, p.obstacle_count
        mt, r = p.task_rows, p.n_rows
        g = p.bodies.joints.shape[0]
        T = ticks
        return {
            "t": (T,),
            "q": (T, robot.nq),
            "qdot": (T, robot.n),
            "x": (T, 3 if p.task.code == POSE else m),
            "xd": (T, 3 if p.task.code == POSE else m),
            "obstacle_points": (T, b, m),
            "clearance": (T,),
            "closest_points": (T, 2, m),
            "closest_pair": (T, 2),
            "body_clearance": (T, g),
            "self_clearance": (T,),
            "closest_self_points": (T, 2, 3),
            "closest_self_pair": (T, 2),
            "body_self_clearance": (T, g),
            "unavoidable": (T,),
            "dropped": (T,),
            "lambda1": (T, mt),
            "lambda2": (T, r),
            "infeasible": (T,),
            "stopped": (T,),
            "clipped": (T,),
            "tick_time": (T,),
            "orientation_error": (T if p.task.code == POSE else 0,),
            "geometry_clearance": (T if geometry else 0,),
        }

    def head(self, ticks: int) -> Trajectory:
        """The first ``ticks`` ticks (a run that ended early, e.g. a reach at its outcome)."""
        return Trajectory(
            **{k: (v[:ticks] if v.shape[0] == self.t.shape[0] else v) for k, v in self.arrays().items()}
        )

    def arrays(self) -> dict[str, np.ndarray]:
        """The fields as a name → array mapping (for ``trajectory.npz``)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


@dataclass
class SimulationResult:
    """A finished run: the scenario, the controller, the trajectory and its metrics."""

    scenario: Scenario
    robot: Robot
    solver: Solver
    trajectory: Trajectory
    metrics: Metrics
    wall_time: float
    controller: Controller | None = None


def simulate(
    scenario: Scenario,
    solver: str | SolverSpec | Solver | None = None,
    settings: str = "high",
    progress: Callable[[int, int], None] | None = None,
    controller: Controller | None = None,
    geometry: bool | None = None,
    monitor=None,
) -> SimulationResult:
    """Run ``scenario`` in closed loop and return the logged trajectory and metrics.

    Args:
        scenario: The experiment (robot, q0, target, obstacles, duration).
        solver: A solver name (``rnn``, ``rnn-paper``, ``osqp``, ``proxqp``, …), a
            :class:`SolverSpec` or a solver; None: the scenario's default (its
            ``[controller]`` variant). Names take the scenario's RNN settings.
        settings: Accuracy preset of QP solvers (``high`` or ``default``) for a name.
        progress: Called as ``progress(tick, ticks)`` every 1000 ticks and at the end.
        controller: Run this controller instead (its problem must be the scenario's).
        geometry: Measure the clearance of the robot's collision geometry every tick
            (coal); None: when the robot has collision geometry and the obstacles are shapes;
            or a meter (``distance(q, t)``) to call instead.
        monitor: Called around every tick (``before(t, q)``, ``after(k, t, q, log)`` → end the
            run; ``metrics()`` → entries added to the metrics); None: a
            :class:`~rnnctl.reach.monitor.ReachMonitor` if the scenario has ``[reach]``.
    """
    if controller is None:
        robot = scenario.load_robot()
        problem = scenario.control_problem(robot)
        spec = scenario.solver_spec(solver, settings) if not isinstance(solver, Solver) else solver
        controller = Controller(problem, spec, scenario.control_dt)
    problem, robot = controller.problem, controller.robot
    dt = controller.control_dt
    ticks = scenario.ticks(dt)
    if monitor is None and getattr(scenario, "reach", None) is not None:
        from rnnctl.reach.monitor import ReachMonitor

        monitor = ReachMonitor(scenario, controller)
    if monitor is not None and geometry is None:
        geometry = getattr(monitor, "meter", None) or None
    meter = _geometry_meter(controller, geometry)
    log = Trajectory.allocate(ticks, dt, controller, meter is not None)
    q0 = robot.configuration(scenario.q0, "q0")
    compile_time = _warm_up(controller, q0)
    ran = _run(controller, q0, log, meter, progress, monitor)
    if ran < ticks:
        log = log.head(ran)
    wall = float(log.tick_time.sum())
    metrics = compute_metrics(scenario.name, controller, log, scenario.steady_after, wall, compile_time)
    if monitor is not None:
        metrics = replace(metrics, **monitor.metrics())
    return SimulationResult(scenario, robot, controller.solver, log, metrics, wall, controller)


def _warm_up(controller: Controller, q0: np.ndarray) -> float:
    """One tick before the loop (compiles or loads the kernels), then a reset; its wall time."""
    start = time.perf_counter()
    controller.step(q0, 0.0)
    controller.reset()
    return time.perf_counter() - start


def _geometry_meter(controller: Controller, geometry):
    if geometry is False:
        return None
    if hasattr(geometry, "distance"):
        return geometry
    from rnnctl.sim.geometry import GeometryMeter

    return GeometryMeter.for_controller(controller, required=bool(geometry))


def _run(controller: Controller, q: np.ndarray, log: Trajectory, meter, progress, monitor=None) -> int:
    """The closed loop; the number of ticks run (fewer than the log's if the monitor ended it)."""
    problem, robot, asm = controller.problem, controller.robot, controller.assembly
    info = controller.info
    dt = controller.control_dt
    ticks = log.t.shape[0]
    axes = list(robot.task_axes) if problem.space_dim != 3 else [0, 1, 2]
    m = log.x.shape[1]
    pose = problem.task.code == POSE
    b = problem.obstacle_count
    # Views of the assembly's buffers (overwritten in place every tick), read once per tick;
    # task axes that are not one contiguous range take fancy indexing, a copy per tick.
    contiguous = axes == list(range(axes[0], axes[-1] + 1))
    cols = slice(axes[0], axes[-1] + 1) if contiguous else axes
    x_now = asm.pos[0] if pose else (asm.pos[0, cols][:m] if contiguous else None)
    xd, near, closest = asm.task[0, :m], asm.near, asm.closest
    group, ngroups = problem.bodies.group, problem.bodies.joints.shape[0]
    for k in range(ticks):
        t = float(log.t[k])
        if monitor is not None:
            monitor.before(t, q)
        qdot = controller.step(q, t)
        log.tick_time[k] = info.solve_time
        log.q[k], log.qdot[k] = q, qdot
        log.x[k] = x_now if x_now is not None else asm.pos[0, axes][:m]
        log.xd[k] = xd
        if b:
            log.obstacle_points[k] = problem.reference_points(t)
        _log_pairs(log, k, near, closest, group, ngroups, axes)
        log.unavoidable[k], log.dropped[k] = info.unavoidable, info.dropped
        log.lambda1[k], log.lambda2[k] = controller.multipliers
        log.infeasible[k], log.stopped[k], log.clipped[k] = info.infeasible, info.stopped, info.clipped
        if pose:
            log.orientation_error[k] = np.linalg.norm(asm.task[2, 3:6])
        if meter is not None:
            log.geometry_clearance[k] = meter.distance(q, t)
        if monitor is not None and monitor.after(k, t, q, log):
            if progress is not None:
                progress(k + 1, k + 1)
            return k + 1
        q = robot.integrate(q, qdot, dt)
        if progress is not None and (k % 1000 == 0 or k == ticks - 1):
            progress(k + 1, ticks)
    return ticks


def _log_pairs(log: Trajectory, k: int, near, closest, group, ngroups: int, axes) -> None:
    """Tick k's nearest pairs (from the assembly's ``near`` and ``closest``) into the log."""
    from rnnctl.qp.buffers import CL_A, CL_B, CL_CLEAR, CL_IA, CL_IB
    from rnnctl.qp.obstacle_rows import NEAR_OBSTACLE, NEAR_SELF

    if near.shape[0]:
        body = np.full(ngroups, np.inf)
        np.minimum.at(body, group, near[:, NEAR_OBSTACLE])
        log.body_clearance[k] = body
        body = np.full(ngroups, np.inf)
        np.minimum.at(body, group, near[:, NEAR_SELF])
        log.body_self_clearance[k] = body
    obst, own = closest[0], closest[1]
    log.clearance[k] = np.min(near[:, NEAR_OBSTACLE]) if near.shape[0] else np.inf
    log.closest_points[k, 0] = obst[CL_A : CL_A + 3][axes]
    log.closest_points[k, 1] = obst[CL_B : CL_B + 3][axes]
    log.closest_pair[k] = obst[CL_IA], obst[CL_IB]
    log.self_clearance[k] = own[CL_CLEAR]
    log.closest_self_points[k, 0] = own[CL_A : CL_A + 3]
    log.closest_self_points[k, 1] = own[CL_B : CL_B + 3]
    log.closest_self_pair[k] = own[CL_IA], own[CL_IB]
