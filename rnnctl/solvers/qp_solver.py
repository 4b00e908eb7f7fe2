"""Shared logic of the exact QP solvers: hard QP (11) first, softened QP if infeasible.

Each backend keeps two persistent workspaces (one for (11), one for the softened problem
of :mod:`rnnctl.solvers.softening`), set up on the first tick and updated in place on
the following ones, warm-started from the previous tick, with setup outside the timer.

Budget. Every tick has a time budget (``time_limit``; by default :meth:`QPSolver.default_budget`, see
:class:`~rnnctl.solvers.SolverSpec`) shared by its solves (hard, then softened; the hard
one gets at most :data:`HARD_SHARE` of it), and every solver an iteration cap. The budget
counts the CPU time of the controller's thread (:func:`time.thread_time`). How it acts is
the budget mode of :mod:`rnnctl.budget`, read when the solver is built:

- ``realtime``: ProxQP's outer-iteration cap is set from the time left; OSQP, DAQP,
  quadprog and Clarabel are bounded by their iteration caps and checked after the call. A
  solve that ends past the budget failed; if the softened solve fails too, the robot is
  told to stop (inside the box) and the tick is counted as stopped. CPU time still moves
  with the machine's load (caches, frequency, the clock's granularity), so such a tick's
  outcome does.
- ``offline``: the hard solve gets :data:`HARD_SHARE` of the budget and the softened one
  all of it, as fixed allowances that ProxQP turns into an outer-iteration cap at a fixed
  cost per iteration; the clock never fails a solve. The outcome of every tick is then a
  function of its QP alone.
"""

from __future__ import annotations

import time
from abc import abstractmethod

import numpy as np
import qpsolvers

from rnnctl.budget import budget_mode
from rnnctl.exceptions import InvalidInput
from rnnctl.solvers.base import Solver
from rnnctl.solvers.softening import restrict_solution, softened_problem

#: Generic accuracy presets, mapped by each backend onto its own parameters.
SETTINGS_PRESETS = {
    "default": {"eps_abs": None},  # the solver's own defaults
    "high": {"eps_abs": 1e-9},
}


#: The clock of the budget: CPU time of the calling thread [s].
clock = time.thread_time
#: Share of a tick's time budget that the hard QP (11) may use (the softened solve gets the rest).
HARD_SHARE = 0.4
#: The floor of a default budget [s].
MIN_BUDGET = 1e-3


class Workspace:
    """A backend's persistent solver instance for problems of one shape.

    Attributes:
        time_limit: CPU-time budget of one solve [s] (set by the owning solver).
    """

    time_limit: float = 0.01

    @abstractmethod
    def solve(self, problem: qpsolvers.Problem) -> qpsolvers.Solution:
        """Update the workspace with ``problem``'s data and solve, warm-started."""


class QPSolver(Solver):
    """Base of the QP-solver baselines.

    Args:
        settings: ``"default"`` (the solver's own tolerances) or ``"high"`` (1e-9).
        feasibility_tolerance: A hard solution with primal residual above this, in the
            problem's units, counts as infeasible and triggers the softened solve.
        time_limit: CPU-time budget of a tick [s].

    Attributes:
        offline: The budget acts as fixed iteration caps, never as a clock
            (:mod:`rnnctl.budget`'s ``offline`` mode when the solver was built).
    """

    def __init__(self, settings: str = "high", feasibility_tolerance: float = 1e-6, time_limit: float = 0.01):
        if settings not in SETTINGS_PRESETS:
            raise InvalidInput(f"settings must be one of {', '.join(SETTINGS_PRESETS)}, got {settings!r}")
        if not (isinstance(time_limit, (int, float)) and np.isfinite(time_limit) and time_limit > 0):
            raise InvalidInput(f"time_limit must be a positive number of seconds, got {time_limit!r}")
        self.settings = settings
        self.eps_abs = SETTINGS_PRESETS[settings]["eps_abs"]
        self.feasibility_tolerance = feasibility_tolerance
        self.time_limit = float(time_limit)
        self.offline = budget_mode() == "offline"
        self.reset()

    #: Default budget per tick, in control periods (:meth:`default_budget`).
    budget_periods = 8.0

    @classmethod
    def default_budget(cls, control_dt: float) -> float:
        """The default CPU-time budget of a tick [s]: :attr:`budget_periods` control
        periods, and at least :data:`MIN_BUDGET`."""
        return max(cls.budget_periods * float(control_dt), MIN_BUDGET)

    def reset(self) -> None:
        self._workspaces: dict[tuple, Workspace] = {}
        self.last_feasible = True
        self._deadline = np.inf

    def describe(self) -> dict:
        return {
            "name": self.name,
            "settings": self.settings,
            "eps_abs": self.eps_abs,
            "feasibility_tolerance": self.feasibility_tolerance,
            "time_limit_s": self.time_limit,
            "budget": "offline" if self.offline else "realtime",
        }

    @abstractmethod
    def make_workspace(self, problem: qpsolvers.Problem, kind: str) -> Workspace:
        """A new workspace for problems shaped like ``problem``.

        ``kind`` is ``"hard"`` (QP (11), warm-started), ``"hard-cold"`` (QP (11) right
        after an infeasible tick, where the previous iterate is no useful guess) or
        ``"soft"`` (the softened QP).
        """

    def _workspace(self, problem: qpsolvers.Problem, kind: str) -> Workspace:
        G = problem.G
        key = (kind, problem.P.shape[0], problem.A.shape[0], 0 if G is None else G.shape[0])
        ws = self._workspaces.get(key)
        if ws is None:
            ws = self._workspaces[key] = self.make_workspace(problem, kind)
        return ws

    def solve_in_budget(self, problem: qpsolvers.Problem, kind: str) -> qpsolvers.Solution:
        """Solve with the workspace of ``kind`` in what is left of this tick's time budget.

        A hard solve may use at most :data:`HARD_SHARE` of the budget, so that the
        softened solve (which gives the command when (11) is infeasible) always has time;
        some solvers spend their whole allowance before they declare a QP infeasible.
        Setting up a new workspace (first tick, new shape) does not count against it.
        """
        before = clock()
        ws = self._workspace(problem, kind)
        if not np.isfinite(self._deadline):  # called outside a tick: the whole budget, no share
            ws.time_limit = self.time_limit
            return ws.solve(problem)
        if self.offline:  # fixed allowances, whatever the clock says
            ws.time_limit = self.time_limit * (1.0 if kind == "soft" else HARD_SHARE)
            return ws.solve(problem)
        self._deadline += clock() - before
        now = clock()
        deadline = self._deadline
        if kind != "soft":
            deadline = min(deadline, now + HARD_SHARE * self.time_limit)
        ws.time_limit = max(deadline - now, 1e-6)
        sol = ws.solve(problem)
        if clock() > deadline:
            sol.found = False
            sol.extras = {**(sol.extras or {}), "status": "time limit"}
        return sol

    def within_budget(self, begin: float) -> bool:
        """Whether a solve begun at ``clock() == begin`` ended within the tick's budget
        (always, offline: the clock never fails a solve there)."""
        return self.offline or clock() - begin <= self.time_limit

    def solve_hard(self, problem: qpsolvers.Problem) -> qpsolvers.Solution:
        """Solve QP (11) as posed (cold-started right after an infeasible tick)."""
        return self.solve_in_budget(problem, "hard" if self.last_feasible else "hard-cold")

    def step(self, problem: qpsolvers.Problem) -> qpsolvers.Solution:
        start = time.perf_counter()
        self._deadline = clock() + self.time_limit
        sol = self.solve_hard(problem)
        feasible = sol.found and sol.x is not None and sol.primal_residual() <= self.feasibility_tolerance
        if feasible:
            self.last_feasible = True
            self._deadline = np.inf
            sol.extras = {**(sol.extras or {}), "infeasible": False}
        else:
            sol = self.soften(problem)
        sol.solve_time = time.perf_counter() - start
        return sol

    def soften(self, problem: qpsolvers.Problem) -> qpsolvers.Solution:
        """The command of a tick where (11) is infeasible: the softened QP, in what is left
        of the tick's budget, restricted to θ̇; "stop" (inside the box) if that fails too."""
        soft = self.solve_in_budget(softened_problem(problem), "soft")
        sol = restrict_solution(problem, soft)
        if not sol.found or sol.x is None or not np.all(np.isfinite(sol.x)):
            # Never leave the robot without a command: stop inside the box.
            sol.x = np.clip(np.zeros(problem.P.shape[0]), problem.lb, problem.ub)
            sol.found = False
        self.last_feasible = False
        self._deadline = np.inf
        sol.extras = {**(sol.extras or {}), "infeasible": True}
        return sol
