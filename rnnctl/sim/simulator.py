"""Closed-loop kinematic simulation: θ(t+Δt) = θ(t) + Δt·θ̇, every tick logged."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from rnnctl.controller import Controller
from rnnctl.robot.robot import Robot
from rnnctl.scenario import Scenario
from rnnctl.solvers import Solver, make_solver


@dataclass
class Trajectory:
    """Everything sampled at every tick k = 0 … ticks−1 (t = k·Δt).

    Attributes:
        t: (T,) [s]. q: (T, n) [rad]. qdot: (T, n) command [rad/s].
        x: (T, m) task position [m]. xd: (T, m) desired position [m].
        critical_points: (T, a, m) [m]. obstacle_points: (T, b, m) obstacles' reference
        points [m]. clearance: (T, a·b) |O_j A_i| − r_i per pair [m]. witness_points:
        (T, a·b, m) obstacle point of each pair [m]. lambda1: (T, m), lambda2: (T, r)
        multipliers (−y and z of the solution). infeasible: (T,) bool. tick_time: (T,)
        wall time of kinematics + QP + solver [s].
    """

    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    x: np.ndarray
    xd: np.ndarray
    critical_points: np.ndarray
    obstacle_points: np.ndarray
    clearance: np.ndarray
    witness_points: np.ndarray
    lambda1: np.ndarray
    lambda2: np.ndarray
    infeasible: np.ndarray
    tick_time: np.ndarray

    def arrays(self) -> dict[str, np.ndarray]:
        """The fields as a name → array mapping (for ``trajectory.npz``)."""
        return dict(self.__dict__)


@dataclass
class SimulationResult:
    """A finished run: the scenario, the solver, the trajectory and its metrics."""

    scenario: Scenario
    robot: Robot
    solver: Solver
    trajectory: Trajectory
    metrics: dict
    wall_time: float


def simulate(
    scenario: Scenario,
    solver: str | Solver = "rnn",
    settings: str = "high",
    progress: Callable[[int, int], None] | None = None,
) -> SimulationResult:
    """Run ``scenario`` in closed loop with ``solver`` and return the logged trajectory.

    Args:
        scenario: The experiment (robot, q0, target, obstacles, duration).
        solver: A solver name (``rnn``, ``rnn-paper``, ``osqp``, ``proxqp``, …) or instance.
        settings: Accuracy preset of QP solvers (``high`` or ``default``).
        progress: Called as ``progress(tick, ticks)`` every 1000 ticks.
    """
    from rnnctl.sim.metrics import compute_metrics

    robot = scenario.load_robot()
    problem = scenario.control_problem(robot)
    if isinstance(solver, str):
        rnn_settings = scenario.rnn if solver == "rnn" else None
        solver = make_solver(solver, scenario.control_dt, rnn_settings, settings)
    controller = Controller(problem, solver, scenario.control_dt)
    dt = scenario.control_dt
    ticks = int(round(scenario.duration / dt)) + 1
    n, m, a = robot.n, robot.m, robot.a
    rows = a * problem.obstacle_count
    r = problem.n_rows
    b = problem.obstacle_count
    log = Trajectory(
        t=np.arange(ticks) * dt,
        q=np.empty((ticks, n)),
        qdot=np.empty((ticks, n)),
        x=np.empty((ticks, m)),
        xd=np.empty((ticks, m)),
        critical_points=np.empty((ticks, a, m)),
        obstacle_points=np.empty((ticks, b, m)),
        clearance=np.empty((ticks, rows)),
        witness_points=np.empty((ticks, rows, m)),
        lambda1=np.zeros((ticks, m)),
        lambda2=np.zeros((ticks, r)),
        infeasible=np.zeros(ticks, bool),
        tick_time=np.empty(ticks),
    )
    q = scenario.q0.astype(float).copy()
    start = time.perf_counter()
    for k in range(ticks):
        t = k * dt
        t0 = time.perf_counter()
        qdot = controller.step(q, t)
        log.tick_time[k] = time.perf_counter() - t0
        tick, sol = controller.last_qp, controller.last_solution
        log.q[k], log.qdot[k] = q, qdot
        log.x[k], log.xd[k] = tick.kinematics.x, tick.xd
        log.critical_points[k] = tick.kinematics.points
        if b:
            log.obstacle_points[k] = np.concatenate([ob.reference_points(t) for ob in problem.obstacles])
            log.clearance[k], log.witness_points[k] = tick.clearance, tick.witness
        if sol.y is not None:
            log.lambda1[k] = -np.asarray(sol.y)[:m]
        if r and sol.z is not None:
            log.lambda2[k] = np.asarray(sol.z)[:r]
        log.infeasible[k] = bool((sol.extras or {}).get("infeasible", False))
        q = q + dt * qdot
        if progress is not None and k % 1000 == 0:
            progress(k, ticks)
    wall = time.perf_counter() - start
    metrics = compute_metrics(scenario, robot, solver, log, wall)
    return SimulationResult(scenario, robot, solver, log, metrics, wall)
