"""The control tick: kinematics → QP (11) → solver → joint velocity command θ̇.

A :class:`Controller` is what a user's own control loop calls::

    controller = Controller(problem, "rnn", control_dt=1e-3)
    qdot = controller.step(q, t)       # once per tick
"""

from __future__ import annotations

import numpy as np
import qpsolvers

from rnnctl.exceptions import InvalidInput
from rnnctl.qp.problem import ControlProblem, TickQP
from rnnctl.solvers import Solver, make_solver


class Controller:
    """Kinematic controller of Xu, Zhou & Li (2019) around any solver of QP (11).

    Args:
        problem: The QP builder (robot, obstacles, target, parameters).
        solver: A :class:`~rnnctl.solvers.Solver` or a name for
            :func:`~rnnctl.solvers.make_solver` (default ``"rnn"``).
        control_dt: Control period in [s].

    Attributes:
        last_qp: The QP of the latest tick (with its kinematics and clearances).
        last_solution: The solver's result on it.
    """

    def __init__(self, problem: ControlProblem, solver: Solver | str = "rnn", control_dt: float = 1e-3):
        if not (isinstance(control_dt, (int, float)) and np.isfinite(control_dt) and control_dt > 0):
            raise InvalidInput(f"control_dt must be a positive number [s], got {control_dt!r}")
        self.problem = problem
        self.control_dt = float(control_dt)
        self.solver = make_solver(solver, control_dt) if isinstance(solver, str) else solver
        self.last_qp: TickQP | None = None
        self.last_solution: qpsolvers.Solution | None = None

    def reset(self) -> None:
        """Forget the solver's state (the RNN's network state, warm starts)."""
        self.solver.reset()

    def step(self, q: np.ndarray, t: float) -> np.ndarray:
        """Joint velocity command θ̇ [rad/s] at joint angles ``q`` [rad] and time ``t`` [s].

        The command is always finite and inside the velocity limits: if a solver returns
        nothing usable, the robot is told to stop (clipped into the joint-limit box).
        """
        q = self.problem.robot.check_configuration(q)
        tick = self.problem.build(q, float(t))
        sol = self.solver.step(tick.problem)
        self.last_qp, self.last_solution = tick, sol
        lb, ub = tick.problem.lb, tick.problem.ub
        x = sol.x if sol.x is not None and np.all(np.isfinite(sol.x)) else np.zeros_like(lb)
        return np.clip(x, lb, ub)
