"""Any other backend installed for qpsolvers (DAQP, quadprog, Clarabel, …), called per tick.

These have no persistent workspace in qpsolvers' interface (active-set solvers such as
DAQP and quadprog are cheap to call afresh); they serve as extra baselines and as the
high-accuracy reference θ̇* of the benchmark.
"""

from __future__ import annotations

import numpy as np
import qpsolvers

from rnnctl.exceptions import SolverError
from rnnctl.solvers.base import live_rows
from rnnctl.solvers.qp_solver import QPSolver, Workspace

_TOLERANCE_NAMES = {  # the generic eps_abs in each backend's own words
    "clarabel": {"tol_gap_abs": None, "tol_feas": None},
    "daqp": {},  # active-set: exact up to round-off
    "quadprog": {},
}


class _QpsolversWorkspace(Workspace):
    def __init__(self, backend: str, eps_abs: float | None):
        self.backend = backend
        self.kwargs = {}
        if eps_abs is not None:
            self.kwargs = {k: eps_abs for k in _TOLERANCE_NAMES.get(backend, {})}

    def solve(self, problem: qpsolvers.Problem) -> qpsolvers.Solution:
        # No time limit of their own: QPSolver.solve_in_budget checks the time after the call.
        return qpsolvers.solve_problem(problem, solver=self.backend, **self.kwargs)


class QpsolversBackend(QPSolver):
    """QP (11) through ``qpsolvers.solve_problem`` with the named backend."""

    def __init__(
        self,
        backend: str,
        settings: str = "high",
        feasibility_tolerance: float = 1e-6,
        time_limit: float = 0.01,
    ):
        if backend not in qpsolvers.available_solvers:
            raise SolverError(
                f"QP solver {backend!r} is not installed; available: {', '.join(qpsolvers.available_solvers)}"
            )
        self.name = backend
        self.backend = backend
        super().__init__(settings, feasibility_tolerance, time_limit)

    def make_workspace(self, problem: qpsolvers.Problem, kind: str) -> Workspace:
        return _QpsolversWorkspace(self.backend, self.eps_abs)

    def step(self, problem: qpsolvers.Problem) -> qpsolvers.Solution:
        """Solve the live rows only (an unused row slot, 1e10 from its bound, costs an
        interior-point solver its accuracy); multipliers come back in ``problem``'s rows."""
        live, index = live_rows(problem)
        sol = super().step(live)
        if live is not problem:
            z = np.zeros(problem.G.shape[0])
            if sol.z is not None and index.size:
                z[index] = sol.z[: index.size]
            sol.problem, sol.z = problem, z
        return sol
