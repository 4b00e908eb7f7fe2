r"""The softened QP solved on ticks where (11) is infeasible.

When the exact QP (11) has no solution (at the start of a run the task velocity
ẋ_d + k(x_d − x) often exceeds what ±θ̇⁺ allows; inside the safety distance the obstacle
rows can conflict with the box), a QP solver falls back to

.. math::

    \min_{\dot\theta, \delta, s}\ \tfrac12\dot\theta^\top P\dot\theta + q^\top\dot\theta
      + \tfrac{w_1}{2}|\delta|^2 + \tfrac{w_2}{2}|s|^2 \quad\text{s.t.}\quad J\dot\theta + \delta = b,\quad
      J_o\dot\theta - s \le B,\quad lb \le \dot\theta \le ub

(P, q: the cost of (11), diag(W) and the posture term; I and 0 without a posture), which
is always feasible. With w2 ≫ w1 the obstacle rows yield only when even the
least-squares task cannot keep them. The RNN's leaks μ1 = 1/w1, μ2 = 1/w2 solve the
same problem, so both kinds of solver degrade the same way.
"""

from __future__ import annotations

import numpy as np
import qpsolvers
from numba import njit

#: Weight w1 of the tracking slack (1/μ1 of the RNN).
TRACKING_WEIGHT = 1e6
#: Weight w2 of the obstacle slack (1/μ2 of the RNN).
SAFETY_WEIGHT = 1e9


@njit(cache=True)
def soften_into(P, q, G, h, A, b, lb, ub, Ps, qs, Gs, hs, As, bs, lbs, ubs):
    """The softened QP of (P, q, G, h, A, b, lb, ub) over (θ̇, δ, s), written in place.

    The one place its arrays are formed (:func:`softened_problem` allocates them; the DAQP
    tick fills preallocated ones). Shapes, with n joints, m equality and r inequality rows
    and N = n + m + r: Ps (N, N), qs (N,), Gs (r, N), hs (r,), As (m, N), bs (m,), lbs, ubs
    (N,) — slack bounds ±inf.
    """
    m, n = A.shape
    r = G.shape[0]
    N = n + m + r
    for i in range(N):
        for j in range(N):
            Ps[i, j] = P[i, j] if (i < n and j < n) else 0.0
        qs[i] = q[i] if i < n else 0.0
        lbs[i] = lb[i] if i < n else -np.inf
        ubs[i] = ub[i] if i < n else np.inf
    for i in range(m):
        Ps[n + i, n + i] = TRACKING_WEIGHT
    for i in range(r):
        Ps[n + m + i, n + m + i] = SAFETY_WEIGHT
    for i in range(m):
        for j in range(N):
            As[i, j] = A[i, j] if j < n else (1.0 if j == n + i else 0.0)
        bs[i] = b[i]
    for i in range(r):
        for j in range(N):
            Gs[i, j] = G[i, j] if j < n else (-1.0 if j == n + m + i else 0.0)
        hs[i] = h[i]


def softened_problem(problem: qpsolvers.Problem) -> qpsolvers.Problem:
    """The always-feasible problem over (θ̇, δ, s); its first n entries are θ̇."""
    A, b = problem.A, problem.b
    m, n = A.shape
    G, h = (problem.G, problem.h) if problem.G is not None else (np.zeros((0, n)), np.zeros(0))
    r = G.shape[0]
    N = n + m + r
    P = problem.P.toarray() if hasattr(problem.P, "toarray") else problem.P
    Ps, qs, Gs, hs, As = np.empty((N, N)), np.empty(N), np.empty((r, N)), np.empty(r), np.empty((m, N))
    bs, lbs, ubs = np.empty(m), np.empty(N), np.empty(N)
    f64 = np.asarray
    soften_into(
        f64(P, dtype=float), f64(problem.q, dtype=float), f64(G, dtype=float), f64(h, dtype=float),
        f64(A, dtype=float), f64(b, dtype=float), f64(problem.lb, dtype=float), f64(problem.ub, dtype=float),
        Ps, qs, Gs, hs, As, bs, lbs, ubs,
    )  # fmt: skip
    return qpsolvers.Problem(Ps, qs, Gs if r else None, hs if r else None, As, bs, lbs, ubs)


def restrict_solution(problem: qpsolvers.Problem, soft: qpsolvers.Solution) -> qpsolvers.Solution:
    """The θ̇ part of a softened solution, as a Solution of the original problem."""
    n = problem.P.shape[0]
    sol = qpsolvers.Solution(problem)
    sol.found = soft.found
    if soft.x is not None:
        sol.x = soft.x[:n].copy()
        sol.y = None if soft.y is None else soft.y.copy()
        sol.z = soft.z
        sol.z_box = None if soft.z_box is None else soft.z_box[:n].copy()
    return sol
