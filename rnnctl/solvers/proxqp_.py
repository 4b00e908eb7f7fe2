"""ProxSuite baseline: a reused dense ``proxqp.dense.QP`` with box constraints, warm-started.

ProxSuite 0.8.0 crashes (segfault) if ``initial_guess = WARM_START_WITH_PREVIOUS_RESULT``
is set after ``init()``, or if ``update()`` runs before the first ``solve()`` with that
guess; so the guess is set before ``init()`` and every ``init()``/``update()`` is followed
by a ``solve()``.
"""

from __future__ import annotations

import numpy as np
import qpsolvers
from proxsuite import proxqp

from rnnctl.solvers.qp_solver import QPSolver, Workspace, clock

_BIG = 1e20  # ProxSuite takes no infinite bounds
#: Inner iterations allowed per outer (ALM) iteration. ProxSuite has no time limit, so the
#: outer cap of each solve is set from the time left and the measured cost of an inner
#: iteration. Unbounded, the softened QP of a scene where avoidance is impossible
#: (d = 1 m) ran 28 million inner iterations (675 s) in one tick; the shipped scenarios'
#: solves take 3–105 inner iterations (warm-started). The cap allows the solve the time
#: left divided by the running mean cost of an outer iteration.
INNER_ITERATIONS = 100
#: Outer iterations allowed per kind of solve (the time left may allow fewer). A cold hard
#: solve of a feasible QP converges in a few; of an infeasible one it may run out without a
#: verdict, and the softened QP is solved instead.
OUTER_ITERATIONS = {"hard": 100, "hard-cold": 30, "soft": 300}
#: First estimate of the cost of an outer iteration [s], refined by every solve (realtime
#: budget mode).
OUTER_COST = 1e-4
#: The fixed cost of an outer iteration that turns a solve's allowance into its cap in the
#: offline budget mode (:mod:`rnnctl.budget`), so that the cap does not depend on how fast
#: the machine was [s]: measured means 1.4e-5 (softened QP), 1.8e-5 (cold) and 6.4e-5 (warm
#: hard QP) on multi-obstacle on the shared machine at load ~10; with the default budget
#: (4 ms) the caps of :data:`OUTER_ITERATIONS` then bind.
OFFLINE_OUTER_COST = 1e-5


class _ProxQPWorkspace(Workspace):
    """One dense ProxQP instance; ``fresh`` re-initialises it on every solve (a cold start)."""

    def __init__(
        self, problem: qpsolvers.Problem, eps_abs: float | None, kind: str = "hard", offline: bool = False
    ):
        self.n = problem.P.shape[0]
        self.n_eq = problem.A.shape[0]
        self.n_in = 0 if problem.G is None else problem.G.shape[0]
        self.qp = proxqp.dense.QP(self.n, self.n_eq, self.n_in, True)
        self.fresh = kind == "hard-cold"
        # The warm workspaces continue from the previous tick's iterate. The cold one starts
        # from no guess: re-initialised with WARM_START_WITH_PREVIOUS_RESULT, it keeps the
        # previous (infeasible) iterate and ran out of outer iterations on a QP that it
        # solves in 11 from no guess.
        self.qp.settings.initial_guess = (
            proxqp.InitialGuess.NO_INITIAL_GUESS
            if self.fresh
            else proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
        )
        if eps_abs is not None:
            self.qp.settings.eps_abs = eps_abs
            self.qp.settings.eps_rel = 0.0
            # Warm-started, ProxQP may stop where the primal and dual residuals are below
            # eps_abs but the duality gap is not (1e-5 off in θ̇ seen on iiwa QPs): check it
            # on (11). Not on the softened QP, whose objective (weights 1e6, 1e9) is too
            # large for an absolute gap of eps_abs.
            if kind != "soft":
                self.qp.settings.check_duality_gap = True
                self.qp.settings.eps_duality_gap_abs = eps_abs
                self.qp.settings.eps_duality_gap_rel = 0.0
        self.qp.settings.verbose = False
        self.qp.settings.max_iter_in = INNER_ITERATIONS
        self.outer_cost = OUTER_COST
        self.max_outer = OUTER_ITERATIONS[kind]
        self.offline = offline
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
        if not self.initialised or self.fresh:
            self.qp.init(H, g, A, b, C, lo, up, lb, ub)
            self.initialised = True
        else:
            self.qp.update(None, g, A, b, C, lo, up, lb, ub)
        outer = self.time_limit / (OFFLINE_OUTER_COST if self.offline else self.outer_cost)
        self.qp.settings.max_iter = int(min(max(outer, 1.0), self.max_outer))
        start = clock()
        self.qp.solve()
        elapsed = clock() - start
        res = self.qp.results
        iterations = int(res.info.iter)
        status = res.info.status
        outer_done = int(res.info.iter_ext)
        if outer_done >= 3:  # the cost of an outer iteration, for the next solve's cap
            self.outer_cost = 0.5 * self.outer_cost + 0.5 * elapsed / outer_done
        sol = qpsolvers.Solution(problem)
        sol.found = status == proxqp.QPSolverOutput.PROXQP_SOLVED
        if sol.found:
            sol.x = np.array(res.x)
            sol.y = np.array(res.y)
            z = np.array(res.z)
            sol.z = z[: self.n_in] if self.n_in else None
            sol.z_box = z[self.n_in :]
        sol.extras = {"status": str(status), "iterations": iterations}
        return sol


class ProxQPSolver(QPSolver):
    """QP (11) by ProxSuite's dense ProxQP, one reused workspace per problem shape."""

    name = "proxqp"
    #: Warm solves take ~0.1 ms; a softened QP it cannot solve (from inside d, d = 1 m) runs
    #: until the budget is spent, so a smaller budget than OSQP's (which needs 2–4 ms of
    #: CPU per tick to leave d from 0.05 m inside) costs nothing where it works.
    budget_periods = 4.0

    def make_workspace(self, problem: qpsolvers.Problem, kind: str) -> Workspace:
        return _ProxQPWorkspace(problem, self.eps_abs, kind, self.offline)

    def solve_hard(self, problem: qpsolvers.Problem) -> qpsolvers.Solution:
        """QP (11); a warm-started "infeasible" verdict is checked again from a cold start.

        From a poor warm start (the previous tick's QP far from this one) ProxQP can
        declare a feasible QP primal infeasible within a few iterations; a cold start
        (a handful of iterations on a truly infeasible QP) settles it.
        """
        sol = super().solve_hard(problem)
        if not sol.found and self.last_feasible:
            sol = self.solve_in_budget(problem, "hard-cold")
        return sol
