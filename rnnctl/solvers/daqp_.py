"""DAQP baseline: one persistent ``daqp.Model`` per problem shape, warm-started, fed in place.

DAQP (Arnström, Bemporad & Axehill 2022) is a dual active-set solver, exact up to
round-off. Its form is ``blower ≤ [I; G; A] x ≤ bupper`` with the first ``n`` rows simple
bounds and equality rows flagged in ``sense`` (the order qpsolvers uses: box, G, A).

- :class:`DAQPArrays` holds that form for QPs of one shape; a compiled copy fills it from
  the assembly's arrays (no :class:`qpsolvers.Problem` conversion per tick).
- :class:`DAQPSolver` keeps one ``daqp.Model`` per shape and kind (hard (11), softened):
  set up once, then ``update`` + ``solve``, which starts from the previous tick's active
  set (DAQP's own warm start; after a failed solve the active set is reset by passing
  ``sense`` again). The budget and the softened fallback are :class:`QPSolver`'s.

The one-shot :meth:`DAQPArrays.solve` (``daqp.solve``, cold) is the benchmark's reference.
"""

from __future__ import annotations

import daqp
import numpy as np
import qpsolvers
from numba import njit

from rnnctl.solvers.qp_solver import QPSolver, Workspace, clock

#: DAQP's "infinite" bound.
DAQP_INF = 1e30
#: DAQP's code for an equality row in ``sense``.
EQUALITY = 5
#: Iterations allowed per solve (the tick's time budget is checked after the call).
ITERATION_LIMIT = 2000


@njit(cache=True)
def _pack(P, f, G, h, A, b, lb, ub, H, c, bupper, blower, M):
    """Copy a QP into DAQP's layout in place; return whether H or the constraint matrix changed."""
    n, mi, me = f.shape[0], G.shape[0], A.shape[0]
    changed = False
    for i in range(n):
        c[i] = f[i]
        bupper[i], blower[i] = min(ub[i], DAQP_INF), max(lb[i], -DAQP_INF)
        for j in range(n):
            if H[i, j] != P[i, j]:
                H[i, j] = P[i, j]
                changed = True
    for i in range(mi):
        bupper[n + i], blower[n + i] = h[i], -DAQP_INF
        for j in range(n):
            M[i, j] = G[i, j]
    for i in range(me):
        bupper[n + mi + i], blower[n + mi + i] = b[i], -DAQP_INF
        for j in range(n):
            M[mi + i, j] = A[i, j]
    return changed


@njit(cache=True)
def primal_residual_of(G, h, A, b, lb, ub, x):
    """max(|Ax − b|∞, max(Gx − h, 0), box violation) of ``x``; inf if x is not finite."""
    res = 0.0
    for j in range(x.shape[0]):
        if not np.isfinite(x[j]):
            return np.inf
        res = max(res, lb[j] - x[j], x[j] - ub[j])
    for i in range(A.shape[0]):
        s = -b[i]
        for j in range(x.shape[0]):
            s += A[i, j] * x[j]
        res = max(res, abs(s))
    for i in range(G.shape[0]):
        s = -h[i]
        for j in range(x.shape[0]):
            s += G[i, j] * x[j]
        res = max(res, s)
    return res


def _dense(problem: qpsolvers.Problem):
    """(P, q, G, h, A, b, lb, ub) as float arrays, empty blocks for absent ones."""
    n = problem.q.shape[0]
    G, h = (problem.G, problem.h) if problem.G is not None else (np.zeros((0, n)), np.zeros(0))
    A, b = (problem.A, problem.b) if problem.A is not None else (np.zeros((0, n)), np.zeros(0))
    lb = problem.lb if problem.lb is not None else np.full(n, -np.inf)
    ub = problem.ub if problem.ub is not None else np.full(n, np.inf)
    P = problem.P.toarray() if hasattr(problem.P, "toarray") else problem.P
    return P, problem.q, G, h, A, b, lb, ub


class DAQPArrays:
    """A QP in DAQP's form, ``blower ≤ [I; G; A] x ≤ bupper``, for one shape (n, mi, me).

    Attributes:
        H, f, A, bupper, blower, sense: DAQP's arrays (``A`` stacks G over the equalities).
    """

    def __init__(self, n: int, mi: int, me: int):
        self.n, self.mi, self.me = n, mi, me
        self.H = np.full((n, n), np.nan)  # NaN: the first fill counts as a change
        self.f = np.zeros(n)
        self.bupper, self.blower = np.zeros(n + mi + me), np.zeros(n + mi + me)
        self.A = np.zeros((mi + me, n))
        self.sense = np.zeros(n + mi + me, dtype=np.intc)
        self.sense[n + mi :] = EQUALITY

    @classmethod
    def of(cls, problem: qpsolvers.Problem) -> DAQPArrays:
        """DAQP's arrays of ``problem``."""
        P, q, G, h, A, b, lb, ub = _dense(problem)
        arrays = cls(q.shape[0], G.shape[0], A.shape[0])
        arrays.fill(P, q, G, h, A, b, lb, ub)
        return arrays

    def fill(self, P, q, G, h, A, b, lb, ub) -> bool:
        """Copy a QP of this shape in; return whether its H or constraint rows changed."""
        return _pack(P, q, G, h, A, b, lb, ub, self.H, self.f, self.bupper, self.blower, self.A)

    def solve(self) -> tuple[np.ndarray, int]:
        """``daqp.solve`` on these arrays from no guess: (x, exit flag; > 0 means solved)."""
        x, _, flag, _ = daqp.solve(self.H, self.f, self.A, self.bupper, self.blower, self.sense)
        return x, int(flag)


class _DAQPWorkspace(Workspace):
    """A ``daqp.Model`` on :class:`DAQPArrays` of one shape, warm-started between solves."""

    def __init__(self, n: int, mi: int, me: int):
        self.arrays = DAQPArrays(n, mi, me)
        self.model = daqp.Model()
        self.ready = False  # set up, and the last solve succeeded (its active set is a good start)

    def solve_arrays(
        self, P, q, G, h, A, b, lb, ub, cold: bool = False
    ) -> tuple[np.ndarray | None, np.ndarray | None, int, int]:
        """Solve the QP given as arrays: (x or None, DAQP's λ (box, G, A), exit flag, iterations).

        ``cold``: start from an empty active set, not the previous solve's.
        """
        a = self.arrays
        changed = a.fill(P, q, G, h, A, b, lb, ub)
        if not self.ready:
            flag, _ = self.model.setup(a.H, a.f, a.A, a.bupper, a.blower, a.sense)
            self.model.settings = {"iter_limit": ITERATION_LIMIT}
            if flag < 0:
                return None, None, int(flag), 0
        elif cold:  # passing sense resets DAQP's working set
            self.model.update(a.H if changed else None, a.f, a.A, a.bupper, a.blower, a.sense)
        else:
            self.model.update(a.H if changed else None, a.f, a.A, a.bupper, a.blower)
        x, _, flag, info = self.model.solve()
        self.ready = flag > 0
        if flag <= 0:
            return None, None, int(flag), int(info["iterations"])
        return x, info["lam"], int(flag), int(info["iterations"])

    def solve(self, problem: qpsolvers.Problem) -> qpsolvers.Solution:
        dense = _dense(problem)
        x, lam, flag, iterations = self.solve_arrays(*dense)
        return _solution(problem, x, lam, flag, iterations, self.arrays.n, self.arrays.mi)


def _solution(problem, x, lam, flag, iterations, n, mi) -> qpsolvers.Solution:
    sol = qpsolvers.Solution(problem)
    sol.found = x is not None
    if x is not None:
        sol.x, sol.z_box, sol.z, sol.y = x, lam[:n], lam[n : n + mi] if mi else None, lam[n + mi :]
    sol.extras = {"exitflag": flag, "iterations": iterations}
    return sol


class DAQPSolver(QPSolver):
    """QP (11) by DAQP, one warm-started ``daqp.Model`` per problem shape and kind.

    :meth:`solve_assembly` reads the assembly's arrays directly on feasible ticks; an
    infeasible tick goes through :class:`QPSolver`'s softened fallback. ``settings`` has
    no effect (DAQP is exact up to round-off); it is kept for the common interface.
    """

    name = "daqp"
    #: Exact active-set solves take 0.01–0.5 ms here.
    budget_periods = 4.0

    def make_workspace(self, problem: qpsolvers.Problem, kind: str) -> Workspace:
        n = problem.q.shape[0]
        return _DAQPWorkspace(
            n, 0 if problem.G is None else problem.G.shape[0], 0 if problem.A is None else problem.A.shape[0]
        )

    def reset(self) -> None:
        super().reset()
        self._bound: tuple | None = None  # (assembly, its QP, its workspace) of the latest tick

    def solve_assembly(self, assembly) -> qpsolvers.Solution:
        """QP (11) from ``assembly``'s arrays; the softened QP (through qpsolvers) if infeasible."""
        G, h, A, b, lb, ub = assembly.G, assembly.h, assembly.A, assembly.b, assembly.lb, assembly.ub
        bound = self._bound
        if bound is None or bound[0] is not assembly:  # set-up (and first compilation): not counted
            qp = assembly.qp()
            bound = self._bound = (assembly, qp, self._workspace(qp, "hard"))
            bound[2].arrays.fill(assembly.P, assembly.qlin, G, h, A, b, lb, ub)
            primal_residual_of(G, h, A, b, lb, ub, np.zeros(assembly.qlin.shape[0]))
        begin = clock()
        _, qp, ws = bound
        # Right after an infeasible tick the previous active set is no useful start.
        x, lam, flag, iterations = ws.solve_arrays(
            assembly.P, assembly.qlin, G, h, A, b, lb, ub, cold=not self.last_feasible
        )
        if (
            x is not None
            and self.within_budget(begin)
            and primal_residual_of(G, h, A, b, lb, ub, x) <= self.feasibility_tolerance
        ):
            self.last_feasible = True
            sol = _solution(qp, x, lam, flag, iterations, x.shape[0], G.shape[0])
            sol.extras["infeasible"] = False
            return sol
        self._deadline = begin + self.time_limit
        return self.soften(qp)
