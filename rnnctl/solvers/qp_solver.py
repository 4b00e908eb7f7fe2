"""Shared logic of the exact QP solvers: hard QP (11) first, softened QP if infeasible.

Each backend keeps two persistent workspaces (one for (11), one for the softened problem
of :mod:`rnnctl.solvers.softening`), set up on the first tick and updated in place on
the following ones, warm-started from the previous tick, with setup outside the timer.
"""

from __future__ import annotations

import time
from abc import abstractmethod

import numpy as np
import qpsolvers

from rnnctl.exceptions import InvalidInput
from rnnctl.solvers.base import Solver
from rnnctl.solvers.softening import restrict_solution, softened_problem

#: Generic accuracy presets, mapped by each backend onto its own parameters.
SETTINGS_PRESETS = {
    "default": {"eps_abs": None},  # the solver's own defaults
    "high": {"eps_abs": 1e-9},
}


class Workspace:
    """A backend's persistent solver instance for problems of one shape."""

    @abstractmethod
    def solve(self, problem: qpsolvers.Problem) -> qpsolvers.Solution:
        """Update the workspace with ``problem``'s data and solve, warm-started."""


class QPSolver(Solver):
    """Base of the QP-solver baselines.

    Args:
        settings: ``"default"`` (the solver's own tolerances) or ``"high"`` (1e-9).
        feasibility_tolerance: A hard solution with primal residual above this, in the
            problem's units, counts as infeasible and triggers the softened solve.
    """

    def __init__(self, settings: str = "high", feasibility_tolerance: float = 1e-6):
        if settings not in SETTINGS_PRESETS:
            raise InvalidInput(f"settings must be one of {', '.join(SETTINGS_PRESETS)}, got {settings!r}")
        self.settings = settings
        self.eps_abs = SETTINGS_PRESETS[settings]["eps_abs"]
        self.feasibility_tolerance = feasibility_tolerance
        self.reset()

    def reset(self) -> None:
        self._workspaces: dict[tuple, Workspace] = {}
        self.last_feasible = True

    def describe(self) -> dict:
        return {
            "name": self.name,
            "settings": self.settings,
            "eps_abs": self.eps_abs,
            "feasibility_tolerance": self.feasibility_tolerance,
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

    def solve_hard(self, problem: qpsolvers.Problem) -> qpsolvers.Solution:
        """Solve QP (11) as posed (cold-started right after an infeasible tick)."""
        return self._workspace(problem, "hard" if self.last_feasible else "hard-cold").solve(problem)

    def step(self, problem: qpsolvers.Problem) -> qpsolvers.Solution:
        start = time.perf_counter()
        sol = self.solve_hard(problem)
        feasible = sol.found and sol.x is not None and sol.primal_residual() <= self.feasibility_tolerance
        if not feasible:
            soft_problem = softened_problem(problem)
            soft = self._workspace(soft_problem, "soft").solve(soft_problem)
            sol = restrict_solution(problem, soft)
            if not sol.found or sol.x is None or not np.all(np.isfinite(sol.x)):
                # Never leave the robot without a command: stop inside the box.
                sol.x = np.clip(np.zeros(problem.P.shape[0]), problem.lb, problem.ub)
                sol.found = False
        self.last_feasible = feasible
        sol.extras = {**(sol.extras or {}), "infeasible": not feasible}
        sol.solve_time = time.perf_counter() - start
        return sol
