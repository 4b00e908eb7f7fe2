"""The row screening of the RNN's tick (rnnctl.solvers.rnn_kernels.screen_rows): rows that hold
on the whole box leave the steps, and the network still converges to the QP's optimum (DAQP)."""

from __future__ import annotations

import numpy as np
import qpsolvers
from qp_family import daqp, random_qp

from rnnctl.qp.obstacle_rows import INACTIVE
from rnnctl.solvers import rnn_kernels as kernels


def _padded(problem: qpsolvers.Problem, rng, inactive: int, far: int):
    """``problem`` with ``inactive`` rows G = 0, h = INACTIVE (an unused slot of the row budget)
    and ``far`` random rows whose h exceeds their maximum over the box (a pair far from its
    obstacle), interleaved with its own rows."""
    n = problem.q.size
    G = np.zeros((0, n)) if problem.G is None else problem.G
    h = np.zeros(0) if problem.h is None else problem.h
    Gf = rng.standard_normal((far, n))
    hf = np.maximum(Gf * problem.lb, Gf * problem.ub).sum(axis=1) + rng.uniform(1e-3, 1.0, far)
    G2 = np.vstack([G, np.zeros((inactive, n)), Gf])
    h2 = np.concatenate([h, np.full(inactive, INACTIVE), hf])
    order = rng.permutation(G2.shape[0])
    return G2[order], h2[order], order >= G.shape[0]


def _tick(A, b, G, h, lb, ub, lam, qd):
    return kernels.rnn_tick(
        A,
        b,
        G,
        h,
        np.ones(qd.size),
        np.zeros(qd.size),
        lb,
        ub,
        lam,
        qd,
        1e-6,
        1e-9,
        40,
        40,
        1e-12,
        1e-9,
        1e-4,
        0.0,
    )


def test_screened_rows_leave_the_steps_and_the_optimum_is_the_qps():
    rng = np.random.default_rng(3)
    checked = 0
    for _ in range(40):
        problem, _ = random_qp(rng, tiny=1e-6)  # strictly feasible: (11) has a solution
        if problem.A is None:
            continue
        G, h, added = _padded(problem, rng, inactive=int(rng.integers(1, 40)), far=int(rng.integers(0, 6)))
        A, b, lb, ub = problem.A, problem.b, problem.lb, problem.ub
        m, n = A.shape
        k = m + G.shape[0]
        C, d, mu, keep = np.empty((k, n)), np.empty(k), np.empty(k), np.empty(k)
        kept = kernels.screen_rows(A, b, G, h, lb, ub, 1e-6, 1e-9, C, d, mu, keep)
        reach = np.maximum(G * lb, G * ub).sum(axis=1)
        assert kept == m + int(np.sum(reach >= h)) and not np.any(
            np.isin(keep[m:kept] - m, np.flatnonzero(added))
        )
        np.testing.assert_array_equal(C[m:kept], -G[(keep[m:kept] - m).astype(int)])
        lam, qd = np.ones(k), np.zeros(n)  # nonzero multipliers on the screened rows too
        for _ in range(10):
            steps, res, phase = _tick(A, b, G, h, lb, ub, lam, qd)
            if res <= 1e-12:
                break
        assert phase == kernels.EXACT and res <= 1e-9
        np.testing.assert_allclose(qd, daqp(problem).x, atol=1e-7)
        assert np.all(lam[m:][added] == 0.0)  # their value at every fixed point
        checked += 1
    assert checked >= 20


def test_a_row_that_can_act_somewhere_in_the_box_is_kept():
    """Kept: a row reaching h only at a corner of the box, one under an unbounded joint, a NaN."""
    A, b = np.array([[1.0, 0.0]]), np.array([0.0])
    lb, ub = np.array([-1.0, -1.0]), np.array([1.0, 1.0])
    G = np.array([[1.0, 1.0], [0.0, 1e-3], [1.0, 1.0], [0.0, 0.0], [np.nan, 0.0], [0.0, 0.0], [1.0, 0.0]])
    h = np.array([2.0, 1e-3 - 1e-12, 1.999999, 0.0, 5.0, -1.0, 1.5])
    C, d, mu, keep = np.empty((8, 2)), np.empty(8), np.empty(8), np.empty(8)
    kept = kernels.screen_rows(A, b, G, h, lb, ub, 1e-6, 1e-9, C, d, mu, keep)
    # row 0 reaches h exactly (kept), 1 and 2 exceed it, 3 is 0 ≤ 0 (kept: not strict), 4 is NaN,
    # 5 is violated everywhere (0 > −1); only row 6 (at most 1 < 1.5) holds on the whole box
    assert keep[1:kept].tolist() == [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    ub_inf = np.array([1.0, np.inf])
    kept = kernels.screen_rows(A, b, G[1:2], np.array([1e6]), lb, ub_inf, 1e-6, 1e-9, C, d, mu, keep)
    assert kept == 2  # 1e-3 × ∞ may exceed any h
