"""What every solver of QP (11) provides: a warm-started step and a qpsolvers Solution.

A solver's :meth:`Solver.step` is called once per control tick with that tick's
:class:`qpsolvers.Problem`; it may keep state between ticks (the RNN's (θ̇, λ1, λ2), a QP
solver's workspace and warm start). It returns a :class:`qpsolvers.Solution` whose
``x``/``y``/``z``/``z_box`` follow qpsolvers' sign conventions, so that the same residual
code (``primal_residual``, ``dual_residual``, ``duality_gap``) grades every solver.
``solution.extras["infeasible"]`` says whether the tick's QP (11) could not be met as
posed (the solver then fell back to letting the tracking equality yield).
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np
import qpsolvers

#: A row of G with no entry and h at least this [m/s] constrains nothing: an unused row slot
#: of the controller's QP (:data:`rnnctl.qp.obstacle_rows.INACTIVE` is 1e10).
UNUSED_ROW = 1e9


def live_rows(problem: qpsolvers.Problem) -> tuple[qpsolvers.Problem, np.ndarray]:
    """``problem`` without its unused rows (G row 0, h ≥ :data:`UNUSED_ROW`).

    The controller's QP keeps a fixed number of row slots, so that persistent solver
    workspaces and warm starts keep their shape; a solver called afresh (quadprog,
    Clarabel), a reference or an export wants the rows that mean something. Interior-point
    solvers in particular lose accuracy on rows 1e10 away from their bound.

    Returns:
        (the problem with the live rows only — ``problem`` itself if all are —, their
        indices among G's rows).
    """
    if problem.G is None:
        return problem, np.zeros(0, dtype=np.int64)
    live = np.flatnonzero((problem.h < UNUSED_ROW) | np.any(problem.G, axis=1))
    if live.shape[0] == problem.G.shape[0]:
        return problem, live
    G, h = (problem.G[live], problem.h[live]) if live.size else (None, None)
    return qpsolvers.Problem(problem.P, problem.q, G, h, problem.A, problem.b, problem.lb, problem.ub), live


class Solver(ABC):
    """A solver of the per-tick QP (11)."""

    #: Name used on the command line and in results (``rnn``, ``osqp``, ``proxqp``, …).
    name: str = "solver"

    @abstractmethod
    def step(self, problem: qpsolvers.Problem) -> qpsolvers.Solution:
        """Solve (or, for the RNN, advance towards) this tick's QP, warm-started."""

    def solve_assembly(self, assembly) -> qpsolvers.Solution:
        """Solve the controller's assembled tick (:class:`~rnnctl.qp.assembly.Assembly`).

        The default solves its QP (11) (:meth:`step`). Methods that are not QP solvers
        (potential fields, null-space projection) override this and read the tick's
        kinematics and obstacle geometry from the assembly instead.
        """
        return self.step(assembly.qp())

    def reset(self) -> None:  # noqa: B027 - stateless solvers need not override it
        """Forget the state carried between ticks (a new run starts)."""

    def describe(self) -> dict:
        """Settings of this solver, for reports."""
        return {"name": self.name}
