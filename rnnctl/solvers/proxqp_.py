"""ProxSuite baseline: a reused dense ``proxqp.dense.QP`` with box constraints, warm-started.

ProxSuite 0.8.0 crashes (segfault) if ``initial_guess = WARM_START_WITH_PREVIOUS_RESULT``
is set after ``init()``, or if ``update()`` runs before the first ``solve()`` with that
guess; so the guess is set before ``init()`` and the first tick solves right after it.
"""

from __future__ import annotations

import numpy as np
import qpsolvers
from proxsuite import proxqp

from rnnctl.solvers.qp_solver import QPSolver, Workspace

_BIG = 1e20  # ProxSuite takes no infinite bounds
MAX_ITERATIONS = 300
SOFT_MAX_ITERATIONS = 100_000


class _ProxQPWorkspace(Workspace):
    def __init__(
        self,
        problem: qpsolvers.Problem,
        eps_abs: float | None,
        warm: bool = True,
        max_iter: int = MAX_ITERATIONS,
    ):
        self.n = problem.P.shape[0]
        self.n_eq = problem.A.shape[0]
        self.n_in = 0 if problem.G is None else problem.G.shape[0]
        self.qp = proxqp.dense.QP(self.n, self.n_eq, self.n_in, True)
        self.qp.settings.initial_guess = (
            proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
            if warm
            else proxqp.InitialGuess.NO_INITIAL_GUESS
        )
        if eps_abs is not None:
            self.qp.settings.eps_abs = eps_abs
            self.qp.settings.eps_rel = 0.0
        self.qp.settings.verbose = False
        # Warm-started from an infeasible tick, ProxQP needs its whole default budget
        # (10,000 iterations, ~0.1 s) to report infeasibility; feasible ticks converge in
        # tens. Past MAX_ITERATIONS the tick is treated as infeasible and the softened QP
        # (always feasible, same optimum when (11) is feasible) is solved instead.
        self.qp.settings.max_iter = max_iter
        self.initialised = False

    def _data(self, problem: qpsolvers.Problem):
        if self.n_in:
            C, lo, up = problem.G, np.full(self.n_in, -_BIG), problem.h
        else:
            C, lo, up = None, None, None
        lb = np.maximum(problem.lb, -_BIG)
        ub = np.minimum(problem.ub, _BIG)
        return problem.P, problem.q, problem.A, problem.b, C, lo, up, lb, ub

    def solve(self, problem: qpsolvers.Problem) -> qpsolvers.Solution:
        H, g, A, b, C, lo, up, lb, ub = self._data(problem)
        if not self.initialised:
            self.qp.init(H, g, A, b, C, lo, up, lb, ub)
            self.initialised = True
        else:
            self.qp.update(None, g, A, b, C, lo, up, lb, ub)
        self.qp.solve()
        res = self.qp.results
        status = res.info.status
        sol = qpsolvers.Solution(problem)
        sol.found = status == proxqp.QPSolverOutput.PROXQP_SOLVED
        if sol.found:
            sol.x = np.array(res.x)
            sol.y = np.array(res.y)
            z = np.array(res.z)
            sol.z = z[: self.n_in] if self.n_in else None
            sol.z_box = z[self.n_in :]
        sol.extras = {"status": str(status), "iterations": int(res.info.iter)}
        return sol


class ProxQPSolver(QPSolver):
    """QP (11) by ProxSuite's dense ProxQP, one reused workspace per problem shape."""

    name = "proxqp"

    def make_workspace(self, problem: qpsolvers.Problem, kind: str) -> Workspace:
        # The softened QP (weights 1e6, 1e9) is always feasible but ill-conditioned: it
        # gets a large budget (≈10,000 iterations seen from inside the safety distance).
        budget = SOFT_MAX_ITERATIONS if kind == "soft" else MAX_ITERATIONS
        return _ProxQPWorkspace(problem, self.eps_abs, warm=kind != "hard-cold", max_iter=budget)

    def solve_hard(self, problem: qpsolvers.Problem) -> qpsolvers.Solution:
        """QP (11); a warm-started "infeasible" verdict is checked again from a cold start.

        From a poor warm start (the previous tick's QP far from this one) ProxQP can
        declare a feasible QP primal infeasible within a few iterations; a cold start
        (a handful of iterations on a truly infeasible QP) settles it.
        """
        sol = super().solve_hard(problem)
        if not sol.found and self.last_feasible:
            sol = self._workspace(problem, "hard-cold").solve(problem)
        return sol
