"""The control tick: kinematics → QP (11) → solver → joint velocity command θ̇.

A :class:`Controller` is what a user's own control loop calls::

    controller = Controller(problem, "rnn", control_dt=1e-3)
    qdot = controller.step(q, t)       # once per tick
    q = robot.integrate(q, qdot, 1e-3)

Every solver goes through the same compiled assembly of (11)
(:mod:`rnnctl.qp.assembly`); with the RNN, assembly and network update are one compiled
call (:mod:`rnnctl.tick`).
"""

from __future__ import annotations

import math
import time

import numpy as np
import pinocchio as pin
import qpsolvers
from numba import njit

from rnnctl.budget import CONTROL_DT_RANGE, DEFAULT_CONTROL_DT, check_control_dt
from rnnctl.exceptions import InvalidInput
from rnnctl.qp.assembly import OK, Assembly, check_status
from rnnctl.qp.buffers import P_CLIP, P_DROPPED, P_EQRES, P_ROWRES, P_STEPS, P_UNAVOIDABLE
from rnnctl.qp.problem import ControlProblem, TickQP
from rnnctl.solvers import RNN, Solver, SolverSpec, make_solver
from rnnctl.tick import RNNTick, rnn_tick

#: Accepted control periods [s] (:data:`rnnctl.budget.CONTROL_DT_RANGE`, the one rule).
DT_RANGE = CONTROL_DT_RANGE
#: A command moved by more than this [rad/s] by the final clip counts as clipped.
CLIP_TOLERANCE = 1e-9


class TickInfo:
    """What the latest tick did (overwritten every tick).

    Attributes:
        infeasible: QP (11) as posed had no solution: the tracking equality, or a row
            (11d), yielded.
        stopped: The solver gave nothing usable; the command is "stop" (inside the box).
        clipped: The solver's output left the box (11c) by more than 1e-9 rad/s and was
            clipped into it.
        clip: Largest change the clip made [rad/s].
        iterations: The solver's iterations (RNN: implicit steps).
        unavoidable: Rows (11d) that no θ̇ in the box met (a body that cannot move away
            fast enough, e.g. an obstacle driving into the base): flagged by the assembly,
            the same for every solver, and relaxed (see :mod:`rnnctl.qp.obstacle_rows`).
        dropped: Pairs within the activation distance left without a row by the row budget.
        solve_time: Wall time of kinematics + assembly + solve [s].
        deadline_misses: Steps, since the controller was made or reset, whose t came more
            than 1.5 control periods after the previous step's: the loop overran its period
            (a live loop on the wall clock; a loop on nominal times k·Δt never misses).
    """

    __slots__ = ("stopped", "clipped", "clip", "solve_time", "deadline_misses", "_iterations", "_infeasible",
                 "_params", "_rnn", "_tol")  # fmt: skip

    def __init__(self, params: np.ndarray, rnn: bool = False, tolerance: float = 0.0):
        self.stopped = self.clipped = self._infeasible = False
        self.clip = self.solve_time = 0.0
        self._iterations = self.deadline_misses = 0
        # The assembly writes its unavoidable and dropped counts into its params, and the
        # RNN's tick its steps and residuals: read on use.
        self._params, self._rnn, self._tol = params, rnn, tolerance

    @property
    def iterations(self) -> int:
        return int(self._params[P_STEPS]) if self._rnn else self._iterations

    @iterations.setter
    def iterations(self, value: int) -> None:
        self._iterations = int(value)

    @property
    def infeasible(self) -> bool:
        if self._rnn:
            return bool(self._params[P_EQRES] > self._tol or self._params[P_ROWRES] > self._tol)
        return self._infeasible

    @infeasible.setter
    def infeasible(self, value: bool) -> None:
        self._infeasible = bool(value)

    @property
    def unavoidable(self) -> int:
        return int(self._params[P_UNAVOIDABLE])

    @property
    def dropped(self) -> int:
        return int(self._params[P_DROPPED])

    def __repr__(self) -> str:
        return (
            f"TickInfo(infeasible={self.infeasible}, stopped={self.stopped}, clipped={self.clipped}, "
            f"clip={self.clip}, iterations={self.iterations}, unavoidable={self.unavoidable}, "
            f"dropped={self.dropped}, solve_time={self.solve_time}, deadline_misses={self.deadline_misses})"
        )


def _compute(robot):
    """``computeJointJacobians`` followed by the copy where views are not zero-copy."""

    def compute(model, data, q):
        robot.compute(q)

    return compute


@njit(cache=True)
def _change(raw, box):
    """The largest change a clip of ``raw`` into the box makes, or −1 if ``raw`` is not finite."""
    change = 0.0
    for j in range(raw.shape[0]):
        x = raw[j]
        if not np.isfinite(x):
            return -1.0
        change = max(change, box[0, j] - x, x - box[1, j])
    return change


class Controller:
    """Kinematic controller of Xu, Zhou & Li (2019) around any solver of QP (11).

    Args:
        problem: The QP builder (robot, obstacles, target, parameters).
        solver: A :class:`~rnnctl.solvers.Solver`, a :class:`~rnnctl.solvers.SolverSpec`
            or a name for :func:`~rnnctl.solvers.make_solver` (default ``"rnn"``).
        control_dt: Control period Δt in [s] (:func:`rnnctl.budget.check_control_dt`). The
            controller owns it: the assembly, the RNN's tick and every method read it from
            here (:attr:`control_dt`), never from a copy of their own.

    Raises:
        InvalidInput: A bad problem, solver or period.
    """

    def __init__(
        self,
        problem: ControlProblem,
        solver: Solver | SolverSpec | str = "rnn",
        control_dt: float = DEFAULT_CONTROL_DT,
    ):
        if not isinstance(problem, ControlProblem):
            raise InvalidInput(f"problem must be a ControlProblem, got {type(problem).__name__}")
        control_dt = check_control_dt(control_dt)
        self.problem = problem
        self.robot = problem.robot
        if isinstance(solver, (str, SolverSpec)):
            solver = make_solver(solver, control_dt)
        if not isinstance(solver, Solver):
            raise InvalidInput(f"solver must be a name, a SolverSpec or a Solver, got {solver!r}")
        self.solver = solver
        self.assembly = Assembly(problem, control_dt)
        self._rnn = RNNTick(self.assembly, solver) if isinstance(solver, RNN) else None
        self._infeasibility_tolerance = solver.settings.infeasibility_tolerance if self._rnn else 0.0
        # An RNN's TickInfo reads its steps and equality residual from the assembly's params.
        self.info = TickInfo(self.assembly.params, self._rnn is not None, self._infeasibility_tolerance)
        n = self.robot.n
        self._stop = np.zeros(n)
        self._solution: qpsolvers.Solution | None = None
        self._nq = self.robot.nq
        self._t_last = -np.inf
        self._late = (
            1.5 * self.control_dt
        )  # a step later than this after the previous one missed its deadline
        self._model, self._data = self.robot.model, self.robot.data
        # Where the views of Pinocchio's data are zero-copy, the binding call is all it takes.
        self._cjj = pin.computeJointJacobians if self.robot.views.zero_copy else _compute(self.robot)
        self._fast = self._fast_path()

    @property
    def control_dt(self) -> float:
        """The control period Δt [s]: the one stored value (held by the controller's assembly)."""
        return self.assembly.control_dt

    def reset(self) -> None:
        """Forget the solver's state (the RNN's network state, warm starts) and the time."""
        self.solver.reset()
        self.assembly.reset_slots()
        if self._rnn is not None:
            self._rnn = RNNTick(self.assembly, self.solver)
        self._t_last = -np.inf
        self.info.deadline_misses = 0
        self._fast = self._fast_path()

    def step(self, q: np.ndarray, t: float) -> np.ndarray:
        """Joint velocity command θ̇ [rad/s] at configuration ``q`` and time ``t`` [s].

        ``t`` must be finite and must not decrease between calls (call :meth:`reset` to
        start again). The command is always finite and inside the velocity limits: if the
        solver returns nothing usable, the robot is told to stop (clipped into the
        joint-limit box), and :attr:`info` says so (``stopped``).

        Raises:
            InvalidInput: ``q`` has the wrong shape or is not finite; ``t`` is not finite or
                went back in time.
            NumericalError: QP (11) came out non-finite (e.g. a target callable's value).
        """
        fast = self._fast
        if fast is not None and type(q) is np.ndarray and type(t) is float:
            result = fast(q, t)
            if result is not None:
                return result
        if not (
            type(q) is np.ndarray
            and q.dtype == np.float64
            and q.shape == (self._nq,)
            and q.flags.c_contiguous
        ):
            q = np.ascontiguousarray(self.robot.check_configuration(q), dtype=float)
        if not (type(t) is float and math.isfinite(t) and t >= self._t_last):
            t = self._time(t)
        self._advance(t)
        start = time.perf_counter()
        info, asm = self.info, self.assembly
        if self._rnn is not None:
            self._cjj(self._model, self._data, q)  # the robot's data, read through zero-copy views
            status = self._rnn.run(q, t)
            if status:
                check_status(status, q, t)
            raw = self._rnn.out
            change = asm.params[P_CLIP]  # computed by the compiled update: 0 inside the box, −1 not finite
        else:
            self.robot.compute(q)
            check_status(asm.fill(q, t), q, t)
            sol = self.solver.solve_assembly(asm)
            self._solution = sol
            extras = sol.extras or {}
            iterations = extras.get("iterations", 0)
            if type(iterations) is not int:  # a backend's count per solve (array) or None
                iterations = int(np.max(iterations)) if np.size(iterations) else 0
            info.iterations = iterations
            info.infeasible = bool(extras.get("infeasible", False))
            found = bool(sol.found) and sol.x is not None
            raw = sol.x if found else self._stop
            change = _change(raw, asm.box) if found else -1.0
        command = self._command(raw, change)
        info.solve_time = time.perf_counter() - start
        return command

    def _fast_path(self):
        """The common case of :meth:`step` as one closure over its arrays (no attribute look-ups).

        It handles an RNN tick with float64 ``q`` of the right shape, a finite non-decreasing
        float ``t``, zero-copy Pinocchio views, no Python hook and a command inside the box;
        it returns None for anything else, and :meth:`step` does the general path.
        """
        if self._rnn is None:  # a solver may offer its own (DAQP: rnnctl.solvers.daqp_tick)
            offer = getattr(self.solver, "fast_path", None)
            return offer(self) if offer is not None else None
        if self.assembly.custom_class_k is not None or not self.robot.views.zero_copy:
            return None
        asm, rnn, problem, info = self.assembly, self._rnn, self.problem, self.info
        cjj, model, data, V = pin.computeJointJacobians, self._model, self._data, self.robot.views
        J, oMi, ib, fb, prims, lam, out = V.J, V.oMi, asm.ib, asm.fb, problem.prims, rnn.lam, rnn.out
        ext, command_of = asm.ext, self._command
        params, nq, advance = asm.params, (self._nq,), self._advance
        clock, isfinite, f64 = time.perf_counter, math.isfinite, np.float64
        controller = self

        def fast(q, t):
            # A non-contiguous q is fine here: numba compiles a strided variant once.
            if not (
                q.dtype == f64 and q.shape == nq and isfinite(t) and t >= controller._t_last
                and not problem.needs_prepare
            ):  # fmt: skip
                return None
            start = clock()
            cjj(model, data, q)
            status = rnn_tick(q, t, J, oMi, ib, fb, problem.target_packed, prims, ext, lam, out)
            if status != OK:
                check_status(status, q, t)
            advance(t)
            command = command_of(out, params[P_CLIP])  # the update's clip: 0 inside the box, −1 not finite
            info.solve_time = clock() - start
            return command

        return fast

    def _command(self, raw: np.ndarray, change: float) -> np.ndarray:
        """The command from the solver's raw output: itself inside the box (``change`` 0),
        clipped into it (``change`` > 0, the largest change), or "stop" (clipped into the
        box) when not usable (``change`` < 0); the flags go to :attr:`info`. A new array."""
        info, asm = self.info, self.assembly
        if change == 0.0:
            info.stopped = info.clipped = False
            info.clip = 0.0
            return raw.copy()
        info.stopped = change < 0
        if info.stopped:
            command, change = np.clip(np.zeros_like(raw), asm.lb, asm.ub), 0.0
        else:
            command = np.clip(raw, asm.lb, asm.ub)
        info.clip, info.clipped = change, change > CLIP_TOLERANCE
        return command

    @property
    def multipliers(self) -> tuple[np.ndarray, np.ndarray]:
        """(λ1, λ2) of the latest tick: the RNN's state, or −y and z of a QP solver's solution.

        λ1 has the (11b) rows' length, λ2 the (11d) rows' (zeros where a solver gave none).
        """
        mt, r = self.assembly.A.shape[0], self.assembly.G.shape[0]
        if self._rnn is not None:
            return self._rnn.lam[:mt], self._rnn.lam[mt:]
        sol = self.last_solution
        lam1 = -np.asarray(sol.y)[:mt] if sol is not None and sol.y is not None else np.zeros(mt)
        lam2 = np.asarray(sol.z)[:r] if r and sol is not None and sol.z is not None else np.zeros(r)
        return lam1, lam2

    def _time(self, t) -> float:
        try:
            t = float(t)
        except (TypeError, ValueError) as exc:
            raise InvalidInput(f"t must be a number of seconds, got {t!r}") from exc
        if not math.isfinite(t):
            raise InvalidInput(f"t must be finite, got {t!r}")
        if t < self._t_last:
            raise InvalidInput(
                f"t went back in time ({t} s after {self._t_last} s); call reset() to start a new run"
            )
        return t

    def _advance(self, t: float) -> None:
        """Make ``t`` (checked: finite, not before the last) the controller's time; a step more
        than 1.5 Δt after the previous one missed its deadline (``info.deadline_misses``).
        Every tick path calls it: the general one and the fast paths (RNN, DAQP)."""
        if t - self._t_last > self._late and self._t_last > -np.inf:
            self.info.deadline_misses += 1
        self._t_last = t

    @property
    def last_qp(self) -> TickQP:
        """The latest tick's QP, kinematics and clearances (copies)."""
        return self.assembly.snapshot()

    @property
    def last_solution(self) -> qpsolvers.Solution:
        """The solver's result on the latest tick's QP (the RNN: its network state)."""
        if self._solution is None and isinstance(self.solver, RNN):
            asm = self.assembly
            command = np.clip(np.nan_to_num(self._rnn.out), asm.lb, asm.ub)
            self._solution = self.solver.solution_of(asm.snapshot().problem, command)
        elif self._solution is None and hasattr(self.solver, "latest_solution"):  # a fast path's tick
            self._solution = self.solver.latest_solution(self.assembly)
        return self._solution

    @property
    def clearance(self) -> np.ndarray:
        """Each critical sphere's clearance to its nearest obstacle of the latest tick, min over
        obstacles of |O_j A_i| − r_i, shape (a,) [m] (a view; beyond the activation distance a
        lower bound)."""
        return self.assembly.near[:, 0]
