r"""Compiled kernels of the recurrent neural network (15).

Notation: the QP (11) is min ½|θ̇|² s.t. Aθ̇ = b, Gθ̇ ≤ h, θ̇ ∈ Ω = [lb, ub]. The
network's output layer (15a) is θ̇ = P_Ω(u) with u = Aᵀλ1 − Gᵀλ2 at equilibrium. Stacking
λ = (λ1, λ2), C = [A; −G] and d = [b; −h], (15b)–(15c) are the flow

    ε λ̇ = P(λ + ∇φ(λ)) − λ,      ∇φ(λ) = d − C P_Ω(Cᵀλ) − μ ∘ λ

on the concave dual φ of (11); P keeps λ2 ≥ 0. The leak μ ≥ 0 (0 in the paper) bounds the
multipliers when (11) is infeasible: μ1 > 0 lets the tracking equality (11b) yield by
μ1·λ1 while the obstacle rows stay hard (μ2 ≪ μ1), which is the anti-windup that keeps
the arm safe when the task asks too much.

Two discretisations:

- :func:`euler_steps` integrates the paper's (15) as written (θ̇ a state too) with explicit
  Euler substeps of length h: ``variant="paper"``.
- :func:`newton_steps` integrates the λ-flow with θ̇ at equilibrium by linearly-implicit
  (Rosenbrock) Euler steps, (ε/h·I + H)Δλ = ∇φ on the working set, H = C_WF C_WFᵀ + diag μ
  (W: multipliers not held at 0 by P, F: joints not clipped by P_Ω), safeguarded by
  an Armijo step on φ and the projection P. Being implicit, it is stable for any h/ε,
  and at ε/h → 0 it is the semi-smooth Newton method on the dual: the default.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _clip(u, lb, ub, out):
    for j in range(u.shape[0]):
        x = u[j]
        if x < lb[j]:
            x = lb[j]
        elif x > ub[j]:
            x = ub[j]
        out[j] = x


@njit(cache=True)
def _dual(C, d, mu, lam, lb, ub, u, v):
    """φ(λ) = ½|v|² − uᵀv + dᵀλ − ½ Σ μ λ², with u = Cᵀλ, v = P_Ω(u) (written into u, v)."""
    k, n = C.shape
    for j in range(n):
        s = 0.0
        for i in range(k):
            s += C[i, j] * lam[i]
        u[j] = s
    _clip(u, lb, ub, v)
    phi = 0.0
    for j in range(n):
        phi += 0.5 * v[j] * v[j] - u[j] * v[j]
    for i in range(k):
        phi += d[i] * lam[i] - 0.5 * mu[i] * lam[i] * lam[i]
    return phi


@njit(cache=True)
def _gradient(C, d, mu, lam, v, g):
    k, n = C.shape
    for i in range(k):
        s = d[i] - mu[i] * lam[i]
        for j in range(n):
            s -= C[i, j] * v[j]
        g[i] = s


@njit(cache=True)
def _cholesky_solve(H, rhs, size):
    """Solve H x = rhs in place for the leading size×size SPD block of H; False if not SPD."""
    for j in range(size):
        s = H[j, j]
        for p in range(j):
            s -= H[j, p] * H[j, p]
        if s <= 0.0:
            return False
        s = np.sqrt(s)
        H[j, j] = s
        for i in range(j + 1, size):
            t = H[i, j]
            for p in range(j):
                t -= H[i, p] * H[j, p]
            H[i, j] = t / s
    for i in range(size):
        t = rhs[i]
        for p in range(i):
            t -= H[i, p] * rhs[p]
        rhs[i] = t / H[i, i]
    for i in range(size - 1, -1, -1):
        t = rhs[i]
        for p in range(i + 1, size):
            t -= H[p, i] * rhs[p]
        rhs[i] = t / H[i, i]
    return True


@njit(cache=True)
def stack_constraints(A, b, G, h, mu1, mu2):
    """C = [A; −G], d = [b; −h] and the leak vector μ = [μ1…, μ2…]."""
    m, n = A.shape
    r = G.shape[0]
    C = np.empty((m + r, n))
    d = np.empty(m + r)
    mu = np.empty(m + r)
    for i in range(m):
        C[i] = A[i]
        d[i] = b[i]
        mu[i] = mu1
    for i in range(r):
        C[m + i] = -G[i]
        d[m + i] = -h[i]
        mu[m + i] = mu2
    return C, d, mu


@njit(cache=True)
def newton_steps(C, d, mu, lam, lb, ub, m, max_steps, tol, reg):
    """Up to ``max_steps`` linearly-implicit steps of the λ-flow; λ is updated in place.

    Args:
        C, d, mu: Stacked constraints and leaks from :func:`stack_constraints`.
        lam: Multipliers (λ1, λ2), the network state, updated in place.
        lb, ub: Bounds of Ω (11c).
        m: Number of equality rows (the first ``m`` entries of λ are free in sign).
        max_steps: Step budget for this call.
        tol: Stop when ‖P(λ + ∇φ) − λ‖∞ ≤ tol (0 runs all steps).
        reg: ε/h of the implicit step (0 is the Newton limit); a floor of 1e-12 is kept.

    Returns:
        (θ̇, steps taken, final ‖P(λ + ∇φ) − λ‖∞).
    """
    k, n = C.shape
    fw = np.empty(workspace_size(k, n))
    iw = np.empty(k + n, dtype=np.int64)
    out = np.empty(n)
    steps, res = newton_steps_into(C, d, mu, lam, lb, ub, m, max_steps, tol, reg, fw, iw, out)
    return out, steps, res


@njit(cache=True)
def workspace_size(k, n):
    """Length of the float workspace of :func:`newton_steps_into` for k rows and n joints."""
    return 4 * n + 3 * k + k * k


@njit(cache=True)
def newton_steps_into(C, d, mu, lam, lb, ub, m, max_steps, tol, reg, fw, iw, out):
    """:func:`newton_steps` on caller-owned buffers: no allocation, θ̇ written into ``out``.

    Args:
        fw: Float workspace of length ≥ :func:`workspace_size` (k, n).
        iw: Integer workspace of length ≥ k + n.
        out: θ̇, shape (n,), written on return.

    Returns:
        (steps taken, final ‖P(λ + ∇φ) − λ‖∞).
    """
    k, n = C.shape
    u = fw[0:n]
    v = fw[n : 2 * n]
    un = fw[2 * n : 3 * n]
    vn = fw[3 * n : 4 * n]
    o = 4 * n
    g = fw[o : o + k]
    new = fw[o + k : o + 2 * k]
    rhs = fw[o + 2 * k : o + 3 * k]
    H = fw[o + 3 * k : o + 3 * k + k * k].reshape((k, k))
    W = iw[0:k]
    F = iw[k : k + n]
    reg = max(reg, 1e-12)
    phi = _dual(C, d, mu, lam, lb, ub, u, v)
    steps = 0
    res = 0.0
    while True:
        _gradient(C, d, mu, lam, v, g)
        res = 0.0
        nw = 0
        for i in range(k):
            step = g[i]
            if i >= m and lam[i] + step < 0.0:
                step = -lam[i]
            if abs(step) > res:
                res = abs(step)
            if i < m or lam[i] > 0.0 or g[i] > 0.0:
                W[nw] = i
                nw += 1
        if res <= tol or steps >= max_steps:
            break
        nf = 0
        for j in range(n):
            if lb[j] < u[j] < ub[j]:
                F[nf] = j
                nf += 1
        for a in range(nw):
            ia = W[a]
            for c in range(a + 1):
                ic = W[c]
                s = 0.0
                for p in range(nf):
                    s += C[ia, F[p]] * C[ic, F[p]]
                H[a, c] = s
                H[c, a] = s
            H[a, a] += mu[ia] + reg
            rhs[a] = g[ia]
        if not _cholesky_solve(H, rhs, nw):
            break
        # Armijo backtracking along the projected path λ(t) = P(λ + tΔ).
        t = 1.0
        accepted = False
        for _ in range(40):
            for i in range(k):
                new[i] = lam[i]
            for a in range(nw):
                i = W[a]
                x = lam[i] + t * rhs[a]
                if i >= m and x < 0.0:
                    x = 0.0
                new[i] = x
            phin = _dual(C, d, mu, new, lb, ub, un, vn)
            gain = 0.0
            for i in range(k):
                gain += g[i] * (new[i] - lam[i])
            if phin >= phi + 1e-4 * gain:
                accepted = True
                break
            t *= 0.5
        steps += 1
        if not accepted:
            break
        for i in range(k):
            lam[i] = new[i]
        for j in range(n):
            u[j] = un[j]
            v[j] = vn[j]
        phi = phin
    for j in range(n):
        out[j] = v[j]
    return steps, res


@njit(cache=True)
def euler_steps(A, b, G, h, lb, ub, qd, lam1, lam2, substeps, step_ratio):
    """The paper's (15), explicit Euler: ``substeps`` steps of h, ``step_ratio`` = h/ε.

    ε θ̈ = −θ̇ + P_Ω(Aᵀλ1 − Gᵀλ2);  ε λ̇1 = b − Aθ̇;  ε λ̇2 = −λ2 + (λ2 + Gθ̇ − h)⁺.
    The state (qd = θ̇, lam1, lam2) is updated in place.
    """
    m, n = A.shape
    r = G.shape[0]
    dv = np.empty(n)
    d1 = np.empty(m)
    d2 = np.empty(r)
    for _ in range(substeps):
        for j in range(n):
            s = 0.0
            for i in range(m):
                s += A[i, j] * lam1[i]
            for i in range(r):
                s -= G[i, j] * lam2[i]
            if s < lb[j]:
                s = lb[j]
            elif s > ub[j]:
                s = ub[j]
            dv[j] = s - qd[j]
        for i in range(m):
            s = b[i]
            for j in range(n):
                s -= A[i, j] * qd[j]
            d1[i] = s
        for i in range(r):
            s = lam2[i] - h[i]
            for j in range(n):
                s += G[i, j] * qd[j]
            d2[i] = max(s, 0.0) - lam2[i]
        for j in range(n):
            qd[j] += step_ratio * dv[j]
        for i in range(m):
            lam1[i] += step_ratio * d1[i]
        for i in range(r):
            lam2[i] += step_ratio * d2[i]


@njit(cache=True)
def rnn_tick(A, b, G, h, lb, ub, lam, mu1, mu2, max_steps, tol, reg):
    """One control tick of the default network in one compiled call.

    :func:`stack_constraints` then :func:`newton_steps` (λ = (λ1, λ2) updated in place);
    one call instead of two saves the second dispatch and its argument boxing.
    """
    C, d, mu = stack_constraints(A, b, G, h, mu1, mu2)
    return newton_steps(C, d, mu, lam, lb, ub, A.shape[0], max_steps, tol, reg)
