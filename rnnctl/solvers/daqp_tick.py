"""The DAQP tick on the assembly's buffers: compiled copies in and out, DAQP's own calls between.

:class:`DAQPTick` holds, for one :class:`~rnnctl.qp.assembly.Assembly`, two warm-started
``daqp.Model`` s — QP (11) and its softened form (:mod:`rnnctl.solvers.softening`) — on
flat buffers in DAQP's layout (``blower ≤ [I; G; A] x ≤ bupper``, box first). A tick is:

1. one compiled call that fills DAQP's arrays from the assembly (:func:`pack_assembly`), or
   assembles QP (11) and fills them in the same call (:func:`assemble_daqp`, the
   controller's fast path);
2. ``model.update`` + ``model.solve`` (DAQP's Cython; the previous active set is the warm
   start, reset by passing ``sense`` after an infeasible tick);
3. one compiled call that computes the primal residual of x and clips it into the box
   (:func:`check_into`); only if (11) has no solution, the softened QP is built from the
   hard arrays in compiled code (:func:`soften_daqp`) and solved by the second model.

No :class:`qpsolvers.Problem` is built, and no NumPy array is formed, on a tick; the
budget rules are :class:`~rnnctl.solvers.QPSolver`'s (CPU time of the thread, the hard
solve within the whole budget, the softened one in what is left, "stop" if that fails).

This module imports the assembly, which imports the solvers' kernels: it is loaded on first
use by :class:`~rnnctl.solvers.DAQPSolver`, not by ``rnnctl.solvers``.
"""

from __future__ import annotations

import math
import time

import daqp
import numpy as np
from numba import njit

from rnnctl.qp.assembly import OK, assemble_views, check_status
from rnnctl.qp.buffers import unpack
from rnnctl.solvers.qp_solver import clock
from rnnctl.solvers.softening import soften_into

#: DAQP's "infinite" bound.
DAQP_INF = 1e30
#: DAQP's code for an equality row in ``sense``.
EQUALITY = 5


@njit(cache=True)
def flat_size(n, mi, me):
    """Length of a flat buffer holding a QP of n variables, mi inequality and me equality rows in
    DAQP's layout: H (n, n), f (n,), M = [G; A] (mi + me, n), bupper, blower (n + mi + me,)."""
    return n * n + n + (mi + me) * n + 2 * (n + mi + me)


@njit(cache=True)
def layout(flat, n, mi, me):
    """Views (H, f, M, bupper, blower) of a flat buffer (:func:`flat_size`)."""
    k = n + mi + me
    o = n * n
    H = flat[:o].reshape((n, n))
    f = flat[o : o + n]
    o += n
    M = flat[o : o + (mi + me) * n].reshape((mi + me, n))
    o += (mi + me) * n
    return H, f, M, flat[o : o + k], flat[o + k : o + 2 * k]


@njit(cache=True)
def _pack_views(views, flat):
    """QP (11) of the assembly's views into DAQP's layout; returns whether H changed."""
    cost, A, b, G, h, box, qlin = views.cost, views.A, views.b, views.G, views.h, views.box, views.qlin
    me, n = A.shape
    mi = G.shape[0]
    H, f, M, bu, bl = layout(flat, n, mi, me)
    changed = False
    for i in range(n):
        if H[i, i] != cost[0, i]:  # P = diag(W): off-diagonals stay 0
            H[i, i] = cost[0, i]
            changed = True
        f[i] = qlin[i]
        bu[i], bl[i] = min(box[1, i], DAQP_INF), max(box[0, i], -DAQP_INF)
    for i in range(mi):
        for j in range(n):
            M[i, j] = G[i, j]
        bu[n + i], bl[n + i] = h[i], -DAQP_INF
    for i in range(me):
        for j in range(n):
            M[mi + i, j] = A[i, j]
        bu[n + mi + i], bl[n + mi + i] = b[i], -DAQP_INF
    return changed


@njit(cache=True)
def pack_assembly(ib, fb, flat):
    """Fill ``flat`` (DAQP's layout) from the QP (11) in ``ib``, ``fb``; returns whether H changed."""
    return _pack_views(unpack(ib, fb), flat)


@njit(cache=True)
def assemble_daqp(q, t, J, oMi, ib, fb, target, prims, ext, flat):
    """:func:`~rnnctl.qp.assembly.assemble`, then :func:`pack_assembly` if the QP is finite; the status."""
    views = unpack(ib, fb)
    status = assemble_views(q, t, J, oMi, ib, target, prims, ext, views)
    if status == OK:
        _pack_views(views, flat)
    return status


@njit(cache=True)
def check_into(flat, n, mi, me, x, out):
    """Primal residual of ``x`` for the QP in ``flat`` and x clipped into its box, into ``out``.

    Returns:
        (max(|Ax − b|∞, max(Gx − h)⁺, box violation), largest change of the clip) — (inf, −1)
        if x is not finite.
    """
    _, _, M, bu, bl = layout(flat, n, mi, me)
    res = 0.0
    change = 0.0
    for j in range(n):
        v = x[j]
        if not np.isfinite(v):
            return np.inf, -1.0
        res = max(res, bl[j] - v, v - bu[j])
        y = min(max(v, bl[j]), bu[j])
        out[j] = y
        change = max(change, abs(y - v))
    for i in range(mi + me):
        s = -bu[n + i]
        for j in range(n):
            s += M[i, j] * x[j]
        res = max(res, s if i < mi else abs(s))
    return res, change


@njit(cache=True)
def clip_into(flat, n, mi, me, x, out):
    """The first n entries of ``x`` (θ̇ of the softened QP) clipped into the box of the hard QP
    in ``flat``, into ``out``; returns the largest change, or −1 if they are not finite."""
    _, _, _, bu, bl = layout(flat, n, mi, me)
    change = 0.0
    for j in range(n):
        v = x[j]
        if not np.isfinite(v):
            return -1.0
        y = min(max(v, bl[j]), bu[j])
        out[j] = y
        change = max(change, abs(y - v))
    return change


@njit(cache=True)
def soften_daqp(hard, n, mi, me, scratch, soft):
    """The softened QP of the hard QP in ``hard`` (DAQP's layout) into ``soft`` (DAQP's layout,
    N = n + me + mi variables), through :func:`~rnnctl.solvers.softening.soften_into` on
    ``scratch`` (length :func:`soft_scratch_size`); returns whether its H changed."""
    H, f, M, bu, bl = layout(hard, n, mi, me)
    N = n + me + mi
    o = 0
    Ps = scratch[o : o + N * N].reshape((N, N))
    o += N * N
    qs = scratch[o : o + N]
    o += N
    Gs = scratch[o : o + mi * N].reshape((mi, N))
    o += mi * N
    hs = scratch[o : o + mi]
    o += mi
    As = scratch[o : o + me * N].reshape((me, N))
    o += me * N
    bs = scratch[o : o + me]
    o += me
    lbs = scratch[o : o + N]
    ubs = scratch[o + N : o + 2 * N]
    soften_into(
        H, f, M[:mi], bu[n : n + mi], M[mi:], bu[n + mi :], bl[:n], bu[:n], Ps, qs, Gs, hs, As, bs, lbs, ubs
    )
    Hs, fs, Ms, bus, bls = layout(soft, N, mi, me)
    changed = False
    for i in range(N):
        for j in range(N):
            if Hs[i, j] != Ps[i, j]:
                Hs[i, j] = Ps[i, j]
                changed = True
        fs[i] = qs[i]
        bus[i], bls[i] = min(ubs[i], DAQP_INF), max(lbs[i], -DAQP_INF)
    for i in range(mi):
        for j in range(N):
            Ms[i, j] = Gs[i, j]
        bus[N + i], bls[N + i] = hs[i], -DAQP_INF
    for i in range(me):
        for j in range(N):
            Ms[mi + i, j] = As[i, j]
        bus[N + mi + i], bls[N + mi + i] = bs[i], -DAQP_INF
    return changed


@njit(cache=True)
def soft_scratch_size(n, mi, me):
    """Length of the scratch of :func:`soften_daqp` (the softened QP in qpsolvers' form)."""
    N = n + me + mi
    return N * N + N + mi * N + mi + me * N + me + 2 * N


class _Model:
    """One ``daqp.Model`` on a flat buffer of one shape; set up on its first solve."""

    def __init__(self, n: int, mi: int, me: int, iteration_limit: int):
        self.n, self.mi, self.me = n, mi, me
        self.flat = np.zeros(int(flat_size(n, mi, me)))
        self.H, self.f, self.M, self.bupper, self.blower = layout(self.flat, n, mi, me)
        self.sense = np.zeros(n + mi + me, dtype=np.intc)
        self.sense[n + mi :] = EQUALITY
        self.model = daqp.Model()
        self.ready = False
        self.iteration_limit = iteration_limit

    def solve(self, changed: bool, cold: bool):
        """(x, λ, exit flag, iterations) of the QP in :attr:`flat`, warm-started unless ``cold``."""
        if not self.ready:
            flag, _ = self.model.setup(self.H, self.f, self.M, self.bupper, self.blower, self.sense)
            self.model.settings = {"iter_limit": self.iteration_limit}
            if flag < 0:
                return None, None, int(flag), 0
            self.ready = True
        elif cold:  # passing sense resets DAQP's working set
            self.model.update(
                self.H if changed else None, self.f, self.M, self.bupper, self.blower, self.sense
            )
        else:
            self.model.update(self.H if changed else None, self.f, self.M, self.bupper, self.blower)
        x, _, flag, info = self.model.solve()
        return x, info["lam"], flag, info["iterations"]


class DAQPTick:
    """DAQP on one assembly's QP (11), with its softened fallback, on flat buffers.

    Args:
        solver: The :class:`~rnnctl.solvers.DAQPSolver` whose budget, tolerance and state
            (``last_feasible``) apply.
        assembly: The controller's assembly (its shapes; its buffers are read every tick).
    """

    def __init__(self, solver, assembly, iteration_limit: int):
        self.solver, self.assembly = solver, assembly
        n, mi, me = assembly.A.shape[1], assembly.G.shape[0], assembly.A.shape[0]
        self.n, self.mi, self.me = n, mi, me
        self.hard = _Model(n, mi, me, iteration_limit)
        self.soft = _Model(n + me + mi, mi, me, iteration_limit)
        self.scratch = np.zeros(int(soft_scratch_size(n, mi, me)))
        self.out = np.zeros(n)
        self.changed = True
        # Compile (or load) the kernels now, so that no first call falls inside a tick's budget.
        check_into(self.hard.flat, n, mi, me, self.out, self.out)
        clip_into(self.hard.flat, n, mi, me, self.out, self.out)
        soften_daqp(self.hard.flat, n, mi, me, self.scratch, self.soft.flat)
        #: The latest tick's raw result: x (hard or softened), λ, flag, iterations, softened?
        self.last: tuple = (None, None, 0, 0, False)

    def pack(self) -> None:
        """Copy the assembly's QP (11) into DAQP's arrays (compiled)."""
        a = self.assembly
        self.changed = bool(pack_assembly(a.ib, a.fb, self.hard.flat)) or self.changed

    def solve(self) -> tuple[float, int, bool]:
        """Solve the packed QP (11), or its softened form if (11) has no solution in the budget.

        Returns:
            (change of the clip of θ̇ into the box (−1: stop, no usable command), iterations,
            whether (11) was infeasible); θ̇ is in :attr:`out`.
        """
        s = self.solver
        hard = self.hard
        changed, self.changed = self.changed, False
        if not hard.ready:  # set-up (and its first solve): outside the budget
            hard.solve(changed, False)
            changed = False
        begin = clock()
        wall = time.perf_counter()
        x, lam, flag, iterations = hard.solve(changed, not s.last_feasible)
        # CPU time ≤ wall time: the thread's CPU clock is read only if the wall clock is past the budget.
        # Offline (rnnctl.budget): the clock never fails a solve, DAQP's own caps hold.
        in_time = s.offline or time.perf_counter() - wall <= s.time_limit or clock() - begin <= s.time_limit
        if x is not None and flag > 0 and in_time:
            res, change = check_into(hard.flat, self.n, self.mi, self.me, x, self.out)
            if res <= s.feasibility_tolerance:
                s.last_feasible = True
                self.last = (x, lam, flag, iterations, False)
                return change, iterations, False
        return (*self._soften(begin), True)

    def _soften(self, begin: float) -> tuple[float, int]:
        """The softened QP in what is left of the budget: (change of the clip, or −1 (stop) if
        that fails too; its iterations)."""
        s, soft = self.solver, self.soft
        n, mi, me = self.n, self.mi, self.me
        changed = bool(soften_daqp(self.hard.flat, n, mi, me, self.scratch, soft.flat))
        first = not soft.ready
        before = clock()
        x, lam, flag, iterations = soft.solve(changed, False)
        end = clock()
        if first:  # set-up outside the budget
            begin += end - before
        s.last_feasible = False
        if x is None or flag <= 0 or (end - begin > s.time_limit and not s.offline):
            self.last = (None, None, flag, iterations, True)
            return -1.0, iterations
        self.last = (x, lam, flag, iterations, True)
        return clip_into(self.hard.flat, n, mi, me, x, self.out), iterations

    def solution(self, problem):
        """The latest tick's result as a :class:`qpsolvers.Solution` of ``problem`` (QP (11))."""
        import qpsolvers

        x, lam, flag, iterations, infeasible = self.last
        n, mi = self.n, self.mi
        sol = qpsolvers.Solution(problem)
        sol.found = x is not None
        if x is not None:
            if infeasible:  # DAQP's λ of the softened QP: (box of (θ̇, δ, s), G rows, A rows)
                N = n + self.me + mi
                sol.x, sol.z_box = np.array(x[:n]), np.array(lam[:n])
                sol.z = np.array(lam[N : N + mi]) if mi else None
                sol.y = np.array(lam[N + mi :])
            else:
                sol.x, sol.z_box = np.array(x), np.array(lam[:n])
                sol.z = np.array(lam[n : n + mi]) if mi else None
                sol.y = np.array(lam[n + mi :])
        sol.extras = {"exitflag": int(flag), "iterations": int(iterations), "infeasible": bool(infeasible)}
        return sol


def fast_path(tick: DAQPTick, controller):
    """The common case of ``Controller.step`` with DAQP as one closure (see ``Controller._fast_path``).

    Pinocchio, one compiled call (assembly + DAQP's arrays), DAQP, one compiled call
    (residual + clip); None for anything else (a q of another dtype or shape, a time that
    is not finite or goes back, a problem that must be prepared in Python), and the
    controller's general path runs.
    """
    import pinocchio as pin

    from rnnctl.controller import CLIP_TOLERANCE

    asm, problem, info = controller.assembly, controller.problem, controller.info
    cjj, V = pin.computeJointJacobians, controller.robot.views
    model, data = controller._model, controller._data
    J, oMi, ib, fb, prims, ext, flat = V.J, V.oMi, asm.ib, asm.fb, problem.prims, asm.ext, tick.hard.flat
    nq, f64, isfinite, perf = (controller._nq,), np.float64, math.isfinite, time.perf_counter
    out, box = tick.out, asm.box
    solve = tick.solve
    advance = controller._advance

    def fast(q, t):
        if not (
            q.dtype == f64 and q.shape == nq and isfinite(t) and t >= controller._t_last
            and not problem.needs_prepare
        ):  # fmt: skip
            return None
        start = perf()
        cjj(model, data, q)
        status = assemble_daqp(q, t, J, oMi, ib, fb, problem.target_packed, prims, ext, flat)
        if status != OK:
            check_status(status, q, t)
        advance(t)
        change, iterations, infeasible = solve()
        controller._solution = None  # built on demand from tick.last (Controller.last_solution)
        info.iterations = iterations
        info.infeasible = infeasible
        if change < 0.0:
            info.stopped, change = True, 0.0
            command = np.clip(np.zeros_like(out), box[0], box[1])
        else:
            info.stopped = False
            command = out.copy()
        info.clip, info.clipped = change, change > CLIP_TOLERANCE
        info.solve_time = perf() - start
        return command

    return fast
