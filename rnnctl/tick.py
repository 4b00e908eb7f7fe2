"""One control tick of the RNN in one compiled call: assemble QP (11), then step (15).

:func:`rnn_tick` runs :func:`rnnctl.qp.assembly.assemble` and the network's update
(:func:`rnn_step`: :func:`rnnctl.solvers.rnn_kernels.screened_tick_into`, or the paper's
explicit Euler :func:`~rnnctl.solvers.rnn_kernels.euler_steps`) without returning to Python
in between. :class:`RNNTick` holds the network state for one controller; the state is the
RNN solver's own (λ1 and λ2 are views of it), so ``solver.reset()`` and ``RNN.step`` see
the same network. Its settings and results sit in the assembly's ``params`` (slots
``P_MU1`` … ``P_CLIP`` and ``P_EXACT_STEPS`` … ``P_PHASE`` of :mod:`rnnctl.qp.buffers`).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from rnnctl.qp.assembly import OK, assemble_views
from rnnctl.qp.buffers import (
    H_STEPS,
    H_VARIANT,
    P_CLIP,
    P_EQRES,
    P_EXACT_STEPS,
    P_EXACT_TOL,
    P_MU1,
    P_MU2,
    P_PHASE,
    P_RATIO,
    P_REG,
    P_RESIDUAL,
    P_ROWRES,
    P_STEPS,
    P_SWITCH,
    P_TOL,
    unpack,
)
from rnnctl.solvers import rnn_kernels as kernels

#: Variants in the header slot ``H_VARIANT``.
V_NEWTON, V_PAPER = 0, 1


@njit(cache=True)
def rnn_step(ib, fb, lam, out):
    """The network's update on the QP (11) assembled in ``ib``, ``fb`` (see :func:`rnn_step_views`)."""
    rnn_step_views(ib, unpack(ib, fb), lam, out)


@njit(cache=True)
def rnn_step_views(ib, views, lam, out):
    """The network's update on the QP (11) assembled in ``ib``, ``fb``.

    The cost is ½ xᵀ diag(W) x + qᵀ x with W and q of the assembly. ``lam`` (λ1, λ2) and
    ``out`` (θ̇; the paper's variant keeps it as state) are updated in place. Steps, the
    KKT residual, the phase (:data:`~rnnctl.solvers.rnn_kernels.EXACT` or ``LEAKY``; −1 for
    the paper's variant), |Aθ̇ − b|∞ and the largest change a clip into the box (11c) would
    make (−1 if θ̇ is not finite) are written to the ``params`` segment, and the largest
    violation of a row (11d), max(Gθ̇ − h, 0).

    A pair-row slot given to a new pair this tick (``fresh``) starts its multiplier at 0.
    """
    v = views
    params, cost, A, b, G, h, box, qlin, C, dmu, fw, iw = (
        v.params, v.cost, v.A, v.b, v.G, v.h, v.box, v.qlin, v.C, v.dmu, v.fw, v.iw,
    )  # fmt: skip
    mt, r, n = A.shape[0], G.shape[0], A.shape[1]
    fresh = v.fresh
    for i in range(r):
        if fresh[i]:
            lam[mt + i] = 0.0
            fresh[i] = 0
    if ib[H_VARIANT] == V_PAPER:
        kernels.euler_steps(
            A, b, G, h, cost[0], qlin, box[0], box[1], out, lam[:mt], lam[mt:], ib[H_STEPS], params[P_RATIO]
        )
        params[P_STEPS], params[P_RESIDUAL], params[P_PHASE] = ib[H_STEPS], np.nan, -1.0
    else:
        steps, res, phase, _ = kernels.screened_tick_into(
            A, b, G, h, cost[0], qlin, lam, box[0], box[1], params[P_MU1], params[P_MU2], ib[H_STEPS],
            int(params[P_EXACT_STEPS]), params[P_TOL], params[P_EXACT_TOL], params[P_SWITCH], params[P_REG],
            C, dmu[0], dmu[1], fw, iw, out,
        )  # fmt: skip
        params[P_STEPS], params[P_RESIDUAL], params[P_PHASE] = steps, res, phase
    worst = 0.0
    for i in range(mt):
        s = -b[i]
        for j in range(n):
            s += A[i, j] * out[j]
        if not abs(s) <= worst:  # NaN propagates
            worst = abs(s)
    params[P_EQRES] = worst
    worst = 0.0
    for i in range(r):
        s = -h[i]
        for j in range(n):
            s += G[i, j] * out[j]
        if not s <= worst:
            worst = s
    params[P_ROWRES] = worst
    clip = 0.0
    for j in range(n):
        x = out[j]
        if not np.isfinite(x):
            clip = -1.0
            break
        clip = max(clip, box[0, j] - x, x - box[1, j])
    params[P_CLIP] = clip


@njit(cache=True)
def rnn_tick(q, t, J, oMi, ib, fb, target, prims, ext, lam, out):
    """:func:`assemble`, then :func:`rnn_step` if the QP is finite; returns the assembly's status."""
    views = unpack(ib, fb)
    status = assemble_views(q, t, J, oMi, ib, target, prims, ext, views)
    if status == OK:
        rnn_step_views(ib, views, lam, out)
    return status


@njit(cache=True, parallel=True)
def rnn_tick_batch(q, t, J, oMi, ib, fb, target, prims, ext, lam, out, status):
    """:func:`rnn_tick` for N independent arms (leading axis N on every array but the problem's
    ``target``, ``prims`` and ``ext``), spread over the cores (``prange``)."""
    for p in prange(q.shape[0]):
        status[p] = rnn_tick(q[p], t, J[p], oMi[p], ib[p], fb[p], target, prims, ext, lam[p], out[p])


def configure(asm, solver) -> None:
    """Write the RNN's settings into the assembly's header and ``params``.

    The period is the controller's (``asm.control_dt``), not the RNN object's own.
    """
    s, p = solver.settings, asm.params
    p[P_MU1], p[P_MU2], p[P_TOL] = s.tracking_leak, s.safety_leak, s.tolerance
    p[P_REG] = solver.regularisation_at(asm.control_dt)
    p[P_EXACT_STEPS] = s.exact_steps
    p[P_EXACT_TOL] = max(s.tolerance, s.exact_tolerance)
    p[P_SWITCH] = s.infeasibility_tolerance
    p[P_RATIO] = solver.euler_ratio(asm.control_dt)
    asm.ib[H_VARIANT] = V_PAPER if s.variant == "paper" else V_NEWTON
    asm.ib[H_STEPS] = s.substeps


class RNNTick:
    """The fused tick of one controller driving an :class:`~rnnctl.solvers.RNN`.

    Args:
        asm: The controller's :class:`~rnnctl.qp.assembly.Assembly`.
        solver: The RNN whose settings and state are used.
    """

    def __init__(self, asm, solver):
        self.asm, self.solver = asm, solver
        configure(asm, solver)
        mt, r, n = asm.A.shape[0], asm.G.shape[0], asm.A.shape[1]
        self.mt = mt
        self.lam, self.out = solver.tracking_state(n, mt, r)

    def run(self, q: np.ndarray, t: float) -> int:
        """One tick at ``q`` [rad] and ``t`` [s]; Pinocchio must have run at ``q``.

        Returns:
            The status of the assembly; the command is in :attr:`out`.
        """
        a = self.asm
        if a.custom_class_k is not None:  # g in Python between assembly and update
            status = a.fill(q, t)
            if status == OK:
                rnn_step(a.ib, a.fb, self.lam, self.out)
            return status
        p = a.problem
        if p.needs_prepare:
            p.prepare(t)
        V = a.views
        return rnn_tick(q, t, V.J, V.oMi, a.ib, a.fb, p.target_packed, p.prims, a.ext, self.lam, self.out)

    def load(self, A, b, G, h, box) -> None:
        """Copy a QP (11) given as arrays into the assembly's buffers (shapes as the assembly's:
        A (mt, n), b (mt,), G (r, n), h (r,), box [lb; ub] (2, n); the cost is the problem's)."""
        a = self.asm
        a.A[:], a.b[:], a.G[:], a.h[:], a.box[:] = A, b, G, h, box

    def update(self) -> np.ndarray:
        """The network's update alone (:func:`rnn_step`) on the QP in the assembly's buffers.

        What :meth:`run` does after the assembly; with :meth:`load`, on any QP of the same
        shape. Advances the same network state as :meth:`run`.

        Returns:
            θ̇ [rad/s], shape (n,): this object's output buffer (overwritten next call).
        """
        rnn_step(self.asm.ib, self.asm.fb, self.lam, self.out)
        return self.out

    @property
    def steps(self) -> int:
        """Implicit steps (or Euler substeps) taken in the latest tick."""
        return int(self.asm.params[P_STEPS])

    @property
    def equality_residual(self) -> float:
        """|Jθ̇ − b|∞ of the latest command [m/s] (the tracking equality's violation)."""
        return float(self.asm.params[P_EQRES])

    @property
    def exact(self) -> bool:
        """Whether the latest command solves QP (11) itself (the exact phase), not the softened QP."""
        return bool(self.asm.params[P_PHASE] == kernels.EXACT)

    @property
    def residual(self) -> float:
        """KKT residual ‖P(λ + ∇φ) − λ‖∞ after the latest tick (NaN for the paper's variant)."""
        return float(self.asm.params[P_RESIDUAL])
