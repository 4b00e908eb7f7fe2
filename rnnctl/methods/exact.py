r"""The exact solution of QP (11) each tick: DAQP called on the assembly's own arrays.

.. math::

    \min_{\dot\theta}\ \tfrac12|\dot\theta|^2 \quad\text{s.t.}\quad J\dot\theta = b\ (11b),\quad
    lb \le \dot\theta \le ub\ (11c),\quad J_o\dot\theta \le B\ (11d)

Source: Xu, Zhou & Li (2019), QP (11); DAQP (Arnström, Bemporad & Axehill 2022), a dual
active-set solver, exact up to round-off: this is rnnctl's ``daqp`` solver
(:class:`rnnctl.solvers.DAQPSolver`, a warm-started ``daqp.Model`` fed the assembly's
arrays), with a hook for the methods that change B of (11d).

On a tick where (11) has no solution (DAQP reports infeasibility, or the primal residual
exceeds ``feasibility_tolerance``), the solver falls back to the softened QP of
:mod:`rnnctl.solvers.softening` (tracking slack weight 1e6, obstacle slack 1e9), as every
QP baseline of rnnctl does, and flags the tick ``infeasible``.

Subclasses (:mod:`rnnctl.methods.zhang_wang`, :mod:`rnnctl.methods.damper`) keep (11)
and replace the right-hand side B of the obstacle rows (:meth:`ExactQP.obstacle_bounds`).
"""

from __future__ import annotations

from rnnctl.solvers.daqp_ import DAQPSolver


class ExactQP(DAQPSolver):
    """QP (11) solved exactly every tick (DAQP), softened on infeasible ticks.

    Args:
        feasibility_tolerance: A hard solution whose primal residual exceeds this counts
            as infeasible (default 1e-6, as :class:`rnnctl.solvers.QPSolver`).
        time_limit: CPU-time budget of a tick [s] (default: the ``daqp`` solver's for the
            period ``control_dt``).
        control_dt: The control period [s] the controller will run at (sizes the budget).
    """

    name = "daqp"

    def __init__(
        self, feasibility_tolerance: float = 1e-6, time_limit: float | None = None, control_dt: float = 1e-3
    ):
        budget = self.default_budget(control_dt) if time_limit is None else time_limit
        super().__init__("high", feasibility_tolerance, budget)

    def obstacle_bounds(self, assembly) -> None:
        """Overwrite ``assembly.h`` (B of (11d)) in place; (11) as assembled keeps it."""

    def solve_assembly(self, assembly):
        if type(self).obstacle_bounds is not ExactQP.obstacle_bounds:  # B rewritten: flag it again
            self.obstacle_bounds(assembly)
            assembly.relax_unavoidable()
        return super().solve_assembly(assembly)
