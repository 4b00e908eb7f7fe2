r"""Compiled kernels of the recurrent neural network (15), for a diagonal weighted cost.

Notation: the QP is min ½ θ̇ᵀWθ̇ + cᵀθ̇ s.t. Aθ̇ = b, Gθ̇ ≤ h, θ̇ ∈ Ω = [lb, ub], with
W = diag(w), w > 0 (QP (11) is W = I, c = 0). The output layer (15a) at equilibrium is
θ̇ = P_Ω(u), u = W⁻¹(Aᵀλ1 − Gᵀλ2 − c). Stacking λ = (λ1, λ2), C = [A; −G], d = [b; −h],
(15b)–(15c) are the projected flow ε λ̇ = P(λ + ∇φ(λ)) − λ on the concave dual

    φ(λ) = Σⱼ wⱼ(½vⱼ² − uⱼvⱼ) + dᵀλ − ½ Σᵢ μᵢλᵢ²,   ∇φ(λ) = d − Cv − μ∘λ,   v = P_Ω(u),

where P keeps λ2 ≥ 0. φ is concave and piecewise quadratic: its pieces are the patterns of
joints clipped by P_Ω. The leak μ ≥ 0 (0 in the paper) bounds the multipliers when the QP
is infeasible: μ1 > 0 lets the tracking equality (11b) yield by μ1·λ1 while the obstacle
rows stay hard (μ2 ≪ μ1), the anti-windup that keeps the arm safe when the task asks too much.

Discretisations:

- :func:`euler_steps`: the paper's (15) as written (θ̇ a state too), explicit Euler
  substeps of length h: ``variant="paper"``.
- :func:`newton_steps_into`: θ̇ at equilibrium and the λ-flow integrated by linearly-implicit
  Euler steps in the Newton limit (the default). A step solves

      (H + ρI) Δ = ∇φ_W,   H = C_WF W_F⁻¹ C_WFᵀ + diag μ_W,

  on the working set W (equality rows, λᵢ > 0, and λᵢ = 0 with ∂φ/∂λᵢ > 0; rows entering at
  0 with Δᵢ < 0 are dropped and the system solved again) over the free joints F. H is
  singular when more rows are active than joints are free or rows are dependent (degenerate
  active sets); ρ = max(ε/h, 10⁻¹² (1 + L)), L ≥ ‖C W⁻¹ Cᵀ‖₂ + max μ, keeps it positive
  definite, and Δ is then long along the flat directions of φ. The step length tames that:
  λ ← λ + t*Δ with t* the exact maximiser over 0 ≤ t ≤ t_max of the proximal model
  φ(λ + tΔ) − ρ/2 t²|Δ|² (concave, piecewise quadratic in t, with kinks where joints enter or
  leave Ω), and t_max the ratio test that stops at the first λ2ᵢ reaching 0 — that row
  leaves W, as in an active-set method. So every step increases φ and keeps λ2 ≥ 0 without
  a projection, and on an unchanged working set it is Newton's step (t* = 1). Should Δ not
  ascend (only a dropped row is off its optimum), the step follows the projected gradient,
  the explicit Euler direction of the flow, with the same search. ρ shapes the steps only:
  the fixed points, the KKT points of the (leaky) QP, do not depend on it.
- :func:`leaky_primal_into`: with leaks μ > 0, λ at its equilibrium for each θ̇ and θ̇ (the
  state of (15a)) integrated instead, in the same Newton limit: projected Newton steps on the
  softened QP's objective, which find its pieces in a few steps where the λ-flow, its
  multipliers ~1/μ, crosses them one at a time.

The default network's tick, :func:`two_phase_into`, runs :func:`newton_steps_into` without
leaks first (its fixed point is QP (11) itself) and the leaky phase (:func:`leaky_steps_into`)
only where that finds no solution. The controller's tick (:func:`screened_tick_into`) runs it
on the rows that can act somewhere in the box Ω only (:func:`screen_rows`): a row that holds
on the whole box — an inactive row of the row budget, a pair far from its obstacle — costs n
reads per tick and nothing in the steps, and the fixed point is unchanged, so the step's cost
follows the rows near activity.
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: ρ_min = PROX_FLOOR · (1 + L): above round-off in H, far below its nonzero spectrum.
PROX_FLOOR = 1e-12
#: Phases of :func:`two_phase_into`: the output solves QP (11) (no leak), or the leaky network's.
EXACT, LEAKY = 0, 1
#: The exact phase is given up when max μᵢ|λᵢ| > DIVERGED × switch (the leaky network would
#: yield 10⁴ times more than the switch level at such multipliers: (11) is infeasible).
DIVERGED = 1e4
#: The leaky phase's primal steps are given up after this many in a row that do not halve
#: their residual (:func:`leaky_steps_into`).
PRIMAL_STALL = 3


@njit(cache=True)
def _output(C, weight, c, lam, lb, ub, u, v):
    """u = W⁻¹(Cᵀλ − c) and the output layer (15a) v = P_Ω(u), written into ``u``, ``v``."""
    k, n = C.shape
    for j in range(n):
        s = 0.0
        for i in range(k):
            s += C[i, j] * lam[i]
        x = (s - c[j]) / weight[j]
        u[j] = x
        v[j] = min(max(x, lb[j]), ub[j])


@njit(cache=True)
def _gradient(C, d, mu, lam, v, m, g):
    """∇φ(λ) = d − Cv − μ∘λ into ``g``; returns the KKT residual ‖P(λ + ∇φ) − λ‖∞."""
    k, n = C.shape
    res = 0.0
    for i in range(k):
        s = d[i] - mu[i] * lam[i]
        for j in range(n):
            s -= C[i, j] * v[j]
        g[i] = s
        if i >= m and lam[i] + s < 0.0:
            s = -lam[i]
        res = max(res, abs(s))
    return res


@njit(cache=True)
def _cholesky_solve(H, rhs, size):
    """Solve H x = rhs in place for the leading size×size SPD block of H; False if not SPD."""
    for j in range(size):
        s = H[j, j]
        for p in range(j):
            s -= H[j, p] * H[j, p]
        if not s > 0.0:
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
def _ray_search(C, mu, rho, weight, u, lb, ub, g, W, nw, dirn, tmax, e):
    """argmax over 0 ≤ t ≤ tmax of ψ(t) = φ(λ + tΔ) − ρ/2 t²|Δ|²; Δ = ``dirn`` on ``W[:nw]``.

    Needs ∇φ(λ)ᵀΔ > 0. Along the segment u(t) = u + t e, e = W⁻¹CᵀΔ (written into ``e``),
    and dψ/dt = ∇φ(λ)ᵀΔ − t Δᵀ(μ + ρ)Δ − Σⱼ wⱼeⱼ (vⱼ(t) − vⱼ(0)) is piecewise linear and
    non-increasing, with a kink where a joint enters or leaves Ω: follow it piece by piece
    (at most 2n kinks).
    """
    n = u.shape[0]
    slope = 0.0
    qmu = 0.0
    for a in range(nw):
        i = W[a]
        slope += g[i] * dirn[a]
        qmu += (mu[i] + rho) * dirn[a] * dirn[a]
    for j in range(n):
        s = 0.0
        for a in range(nw):
            s += C[W[a], j] * dirn[a]
        e[j] = s / weight[j]
    t = 0.0
    while True:
        curv = qmu
        nxt = tmax
        for j in range(n):
            if e[j] == 0.0:
                continue
            lo = (lb[j] - u[j]) / e[j]
            hi = (ub[j] - u[j]) / e[j]
            enter, leave = (lo, hi) if e[j] > 0.0 else (hi, lo)
            if enter <= t < leave:
                curv += weight[j] * e[j] * e[j]
                nxt = min(nxt, leave)
            elif t < enter:
                nxt = min(nxt, enter)
        if curv > 0.0 and t + slope / curv <= nxt:
            return t + slope / curv
        if nxt == np.inf:  # φ unbounded along the ray: the QP is infeasible
            return t + 1.0
        slope -= curv * (nxt - t)
        t = nxt
        if t >= tmax or slope <= 0.0:
            return t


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
def newton_workspace_size(k, n):
    """Length of the float workspace of :func:`newton_steps_into` for k rows and n joints."""
    return 3 * n + 3 * k + k * k


@njit(cache=True)
def workspace_size(k, n):
    """Length of the float workspace of :func:`screened_tick_into` (and so of
    :func:`two_phase_into`, :func:`newton_steps_into` and :func:`leaky_primal_into`) for
    k rows and n joints."""
    return _two_phase_size(k, n) + 2 * k


@njit(cache=True)
def _two_phase_size(k, n):
    """Length of the float workspace of :func:`two_phase_into` for k rows and n joints."""
    return newton_workspace_size(k, n) + 2 * k + n + n * n + 4 * n + k + n


@njit(cache=True)
def _penalised(C, d, mu, weight, c, m, x, lam, gr, hd, lb, ub):
    """λ(x), the gradient ``gr`` and Hessian diagonal ``hd`` of the leaky network's primal
    objective f at x; returns (residual, round-off floor) in the units of x.

    f(x) = ½xᵀWx + cᵀx + Σ_{i<m} rᵢ²/(2μᵢ) + Σ_{i≥m} (rᵢ⁺)²/(2μᵢ), rᵢ = dᵢ − Cᵢx: the
    softened QP with the slacks eliminated. λᵢ(x) = rᵢ/μᵢ (i < m), rᵢ⁺/μᵢ (i ≥ m) is the
    equilibrium of the leaky λ-flow at θ̇ = x, ∇f = Wx + c − Cᵀλ(x), and the residual is
    the diagonally scaled projected gradient |x − P_Ω(x − ∇f/diag ∇²f)|∞ (0 at the softened
    optimum; only the width of the near-bound test, not a convergence test: with 1/μ up to
    10⁹ on the diagonal it is small far from the optimum along the soft directions). The
    floor is the round-off of a Newton step: 1e-15 of ∇f's largest term over w (λ grows
    like 1/μ where the QP is infeasible).
    """
    k, n = C.shape
    for i in range(k):
        r = d[i]
        for j in range(n):
            r -= C[i, j] * x[j]
        lam[i] = r / mu[i] if (i < m or r > 0.0) else 0.0
    res = 0.0
    floor = 0.0
    for j in range(n):
        s = weight[j] * x[j] + c[j]
        a = abs(weight[j] * x[j]) + abs(c[j])
        hj = weight[j]
        for i in range(k):
            s -= C[i, j] * lam[i]
            a += abs(C[i, j] * lam[i])
            if i < m or lam[i] > 0.0:
                hj += C[i, j] * C[i, j] / mu[i]
        gr[j] = s
        hd[j] = hj
        res = max(res, abs(x[j] - min(max(x[j] - s / hj, lb[j]), ub[j])))
        floor = max(floor, 1e-15 * a / weight[j])
    return res, floor


@njit(cache=True)
def leaky_primal_into(C, d, mu, weight, c, lam, lb, ub, m, max_steps, tol, fw, iw, out):
    r"""The leaky phase with λ at its equilibrium: projected Newton steps on θ̇ (all μᵢ > 0).

    With leaks the λ-flow ε λ̇ = P(λ + ∇φ) − λ has, for fixed θ̇, the equilibrium
    λᵢ = (dᵢ − Cᵢθ̇)/μᵢ (λ2 clipped at 0); eliminating λ leaves the projection network
    ε θ̈ = −θ̇ + P_Ω(W⁻¹(Cᵀλ(θ̇) − c)) on θ̇ — the paper's (15a) with (15b)–(15c) at
    equilibrium — whose fixed point is the softened QP (the minimiser over Ω of f of
    :func:`_penalised`). Its linearly-implicit steps in the Newton limit are projected Newton
    steps on f (Bertsekas): joints within the residual of a bound that the gradient pushes
    out take a diagonally scaled step onto it, the rest the Newton step of the current piece
    (H = W_F + Σ_active Cᵢ_Fᵀ Cᵢ_F / μᵢ), with Armijo backtracking on the projected path (f
    measured by differences, so that the 1/μ-sized terms do not swamp the decrease). In θ̇
    the pieces (which rows are violated, which joints clipped) are O(1) apart, where in λ
    (scaled by 1/μ, up to 10⁹) the dual steps of :func:`newton_steps_into` cross them one
    kink at a time.

    ``out`` holds the warm start θ̇ on entry (the previous tick's command: the network's
    θ̇ state) and θ̇ on return; λ is set to λ(θ̇). Stops when the projected Newton step
    |P_Ω(θ̇ + Δθ̇) − θ̇|∞ is at most ``tol`` or its round-off floor (:func:`_penalised`).

    Returns:
        (steps, residual in [rad/s] (the units of θ̇), whether it converged).
    """
    k, n = C.shape
    o = newton_workspace_size(k, n) + 2 * k + n
    H = fw[o : o + n * n].reshape((n, n))
    gr = fw[o + n * n : o + n * n + n]
    dx = fw[o + n * n + n : o + n * n + 2 * n]
    xt = fw[o + n * n + 2 * n : o + n * n + 3 * n]
    hd = fw[o + n * n + 3 * n : o + n * n + 4 * n]
    F = iw[0:n]
    x = out
    for j in range(n):
        v = x[j]
        x[j] = min(max(v if np.isfinite(v) else 0.0, lb[j]), ub[j])
    eps, floor = _penalised(C, d, mu, weight, c, m, x, lam, gr, hd, lb, ub)
    steps = 0
    while True:
        nf = 0
        for j in range(n):
            near_lb = x[j] - lb[j] <= eps and gr[j] > 0.0
            near_ub = ub[j] - x[j] <= eps and gr[j] < 0.0
            if near_lb or near_ub:
                dx[j] = -gr[j] / hd[j]  # a diagonal Newton step, projected onto the bound
            else:
                F[nf] = j
                nf += 1
        for a in range(nf):
            ja = F[a]
            for b in range(a + 1):
                jb = F[b]
                s = weight[ja] if a == b else 0.0
                for i in range(k):
                    if i < m or lam[i] > 0.0:
                        s += C[i, ja] * C[i, jb] / mu[i]
                H[a, b] = s
            xt[a] = -gr[ja]
        if not _cholesky_solve(H, xt, nf):  # W_F > 0: round-off only
            for a in range(nf):
                xt[a] = -gr[F[a]] / hd[F[a]]
        for a in range(nf):
            dx[F[a]] = xt[a]
        res = 0.0  # the projected Newton step: 0 exactly at the optimum, in θ̇'s units
        for j in range(n):
            res = max(res, abs(min(max(x[j] + dx[j], lb[j]), ub[j]) - x[j]))
        if res <= max(tol, floor) or steps >= max_steps:
            break
        steps += 1
        t = 1.0
        for _ in range(60):
            # Δf = f(P(x + t dx)) − f(x) by differences, and the Armijo bound σ ∇fᵀ(xt − x).
            df = 0.0
            slope = 0.0
            for j in range(n):
                xt[j] = min(max(x[j] + t * dx[j], lb[j]), ub[j])
                s = xt[j] - x[j]
                df += s * (0.5 * weight[j] * (xt[j] + x[j]) + c[j])
                slope += gr[j] * s
            for i in range(k):
                r = d[i]
                dr = 0.0
                for j in range(n):
                    r -= C[i, j] * x[j]
                    dr -= C[i, j] * (xt[j] - x[j])
                if i < m:
                    df += dr * (2.0 * r + dr) / (2.0 * mu[i])
                else:
                    r0, r1 = max(r, 0.0), max(r + dr, 0.0)
                    df += (r1 - r0) * (r1 + r0) / (2.0 * mu[i])
            if df <= 1e-4 * slope:
                break
            t *= 0.5
        for j in range(n):
            x[j] = xt[j]
        eps, floor = _penalised(C, d, mu, weight, c, m, x, lam, gr, hd, lb, ub)
    return steps, res, res <= max(tol, floor)


@njit(cache=True)
def newton_steps(C, d, mu, weight, c, lam, lb, ub, m, max_steps, tol, reg):
    """:func:`newton_steps_into` with its buffers allocated here; returns (θ̇, steps, residual)."""
    k, n = C.shape
    fw = np.empty(workspace_size(k, n))
    iw = np.empty(k + n, dtype=np.int64)
    out = np.empty(n)
    steps, res = newton_steps_into(C, d, mu, weight, c, lam, lb, ub, m, max_steps, tol, reg, fw, iw, out)
    return out, steps, res


@njit(cache=True)
def newton_steps_into(C, d, mu, weight, c, lam, lb, ub, m, max_steps, tol, reg, fw, iw, out):
    r"""Up to ``max_steps`` implicit steps of the λ-flow (module docstring), on caller buffers.

    Allocation-free. Signature (stable; ``weight`` and ``c`` were inserted after ``mu``
    when the cost became weighted — pass ones and zeros for QP (11), which gives the same
    iterates bit for bit):

    ``newton_steps_into(C, d, mu, weight, c, lam, lb, ub, m, max_steps, tol, reg, fw, iw, out)``

    Args:
        C, d, mu: Stacked constraints (k, n), (k,) and leaks (k,) from
            :func:`stack_constraints`, equality rows first.
        weight: Diagonal w > 0 of the cost matrix W, shape (n,).
        c: Linear cost, shape (n,).
        lam: Multipliers (λ1, λ2), shape (k,), the network state, updated in place.
        lb, ub: Bounds of Ω (11c) [rad/s], shape (n,); ±inf allowed.
        m: Number of equality rows (the first ``m`` entries of λ are free in sign).
        max_steps: Step budget for this call.
        tol: Stop when ‖P(λ + ∇φ) − λ‖∞ ≤ tol (0 runs all steps).
        reg: ε/h of the implicit step, a lower bound on the proximal weight ρ (0: none).
        fw: Float workspace, length ≥ :func:`newton_workspace_size` (k, n).
        iw: Integer workspace, length ≥ k + n.
        out: θ̇ = P_Ω(W⁻¹(Cᵀλ − c)) at the returned λ, shape (n,), written on return.

    Returns:
        (steps taken, final ‖P(λ + ∇φ) − λ‖∞), the residual in the units of d.
    """
    k, n = C.shape
    u = fw[0:n]
    v = fw[n : 2 * n]
    e = fw[2 * n : 3 * n]
    o = 3 * n
    g = fw[o : o + k]
    dirn = fw[o + k : o + 2 * k]
    diag = fw[o + 2 * k : o + 3 * k]
    H = fw[o + 3 * k : o + 3 * k + k * k].reshape((k, k))
    W = iw[0:k]
    F = iw[k : k + n]
    lip = 0.0  # L = ‖C W^-1/2‖_F² + max μ ≥ ‖C W⁻¹ Cᵀ + diag μ‖₂
    mu_max = 0.0
    for i in range(k):
        mu_max = max(mu_max, mu[i])
        for j in range(n):
            lip += C[i, j] * C[i, j] / weight[j]
    rho_min = max(reg, PROX_FLOOR * (1.0 + lip + mu_max))
    _output(C, weight, c, lam, lb, ub, u, v)
    res = _gradient(C, d, mu, lam, v, m, g)
    steps = 0
    while res > tol and steps < max_steps:
        steps += 1
        nf = 0
        for j in range(n):
            if lb[j] < u[j] < ub[j]:
                F[nf] = j
                nf += 1
        nw = 0
        for i in range(k):
            if i < m or lam[i] > 0.0 or g[i] > 0.0:
                W[nw] = i
                nw += 1
            s = mu[i]
            for p in range(nf):
                s += C[i, F[p]] * C[i, F[p]] / weight[F[p]]
            diag[i] = s
        rho = rho_min
        while nw > 0:
            for a in range(nw):
                ia = W[a]
                for b in range(a):
                    ib = W[b]
                    s = 0.0
                    for p in range(nf):
                        s += C[ia, F[p]] * C[ib, F[p]] / weight[F[p]]
                    H[a, b] = s
                H[a, a] = diag[ia] + rho
                dirn[a] = g[ia]
            if not _cholesky_solve(H, dirn, nw):  # round-off only: H + ρI is SPD
                rho *= 100.0
                continue
            kept = 0  # rows entering at λᵢ = 0 with Δᵢ < 0 stay out of W
            for a in range(nw):
                i = W[a]
                if i < m or lam[i] > 0.0 or dirn[a] >= 0.0:
                    W[kept] = i
                    dirn[kept] = dirn[a]
                    kept += 1
            if kept == nw:
                break
            nw = kept
        ascent = 0.0
        for a in range(nw):
            ascent += g[W[a]] * dirn[a]
        if not ascent > 0.0:  # the projected gradient instead: explicit Euler direction
            nw = 0
            for i in range(k):
                if i < m or lam[i] > 0.0 or g[i] > 0.0:
                    W[nw] = i
                    dirn[nw] = g[i]
                    nw += 1
        tmax = np.inf  # ratio test: λ2ᵢ stays ≥ 0, the first to reach 0 leaves W
        block = -1
        for a in range(nw):
            i = W[a]
            if i >= m and dirn[a] < 0.0 and -lam[i] / dirn[a] < tmax:
                tmax = -lam[i] / dirn[a]
                block = i
        t = _ray_search(C, mu, rho, weight, u, lb, ub, g, W, nw, dirn, tmax, e)
        for a in range(nw):
            i = W[a]
            x = lam[i] + t * dirn[a]
            if i >= m and (x < 0.0 or (i == block and t >= tmax)):
                x = 0.0
            lam[i] = x
        _output(C, weight, c, lam, lb, ub, u, v)
        res = _gradient(C, d, mu, lam, v, m, g)
    for j in range(n):
        out[j] = v[j]
    return steps, res


@njit(cache=True)
def euler_steps(A, b, G, h, weight, c, lb, ub, qd, lam1, lam2, substeps, step_ratio):
    """The paper's (15), explicit Euler, with the weighted output layer of (15a).

    ``substeps`` steps of h, ``step_ratio`` = h/ε; the state (qd = θ̇, lam1, lam2) is
    updated in place:
    ε θ̈ = −θ̇ + P_Ω(W⁻¹(Aᵀλ1 − Gᵀλ2 − c));  ε λ̇1 = b − Aθ̇;  ε λ̇2 = −λ2 + (λ2 + Gθ̇ − h)⁺.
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
            s = min(max((s - c[j]) / weight[j], lb[j]), ub[j])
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
def leaky_steps_into(C, d, mu, weight, c, lam, lb, ub, m, max_steps, tol, reg, fw, iw, out):
    """The leaky phase: :func:`leaky_primal_into` (when every leak μᵢ > 0, so that λ has an
    equilibrium in θ̇), else or if it stalls the λ-flow of :func:`newton_steps_into` from the
    entry state. The first finds the pieces (which rows are violated, which joints clipped)
    in a few steps where the dual crosses them one at a time (a tick whose softened optimum
    is far from the warm start); the second handles degenerate optima, where many rows meet
    and the primal steps hop between pieces: the primal run is given up (λ and θ̇ restored)
    once :data:`PRIMAL_STALL` steps in a row fail to halve its residual, or after half the
    budget. ``out`` holds the warm start θ̇ on entry; returns (steps, residual).
    """
    k, n = C.shape
    leaks = True
    for i in range(k):
        leaks = leaks and mu[i] > 0.0
    if not leaks:
        return newton_steps_into(C, d, mu, weight, c, lam, lb, ub, m, max_steps, tol, reg, fw, iw, out)
    base = newton_workspace_size(k, n) + 2 * k + n + n * n + 4 * n
    save = fw[base : base + k]
    vsave = fw[base + k : base + k + n]
    for i in range(k):
        save[i] = lam[i]
    for j in range(n):
        vsave[j] = out[j]
    steps, res, done = leaky_primal_into(C, d, mu, weight, c, lam, lb, ub, m, 0, tol, fw, iw, out)
    best, stalled = res, 0
    budget = (max_steps + 1) // 2
    while not done and steps < budget and stalled < PRIMAL_STALL:
        more, res, done = leaky_primal_into(C, d, mu, weight, c, lam, lb, ub, m, 1, tol, fw, iw, out)
        steps += more
        if res <= 0.5 * best:
            best, stalled = res, 0
        else:
            stalled += 1
    if done:
        return steps, res
    for i in range(k):
        lam[i] = save[i]
    for j in range(n):
        out[j] = vsave[j]
    more, res = newton_steps_into(
        C, d, mu, weight, c, lam, lb, ub, m, max_steps - steps, tol, reg, fw, iw, out
    )
    return steps + more, res


@njit(cache=True)
def _exact_phase(C, d, zero, mu, weight, c, lam, lb, ub, m, budget, tol, reg, diverged, fw, iw, out):
    """:func:`newton_steps_into` without leaks, step by step (the same iterates), given up once
    max μᵢ|λᵢ| > ``diverged`` (μ the leaks): on an infeasible QP the leak-free dual is unbounded
    and its steps run off (λ ~ 10¹² within a step or two), where a feasible QP's multipliers
    stay bounded. Returns (steps, residual); the residual is inf when given up."""
    steps = 0
    res = np.inf
    while True:
        more, res = newton_steps_into(C, d, zero, weight, c, lam, lb, ub, m, min(1, budget - steps), tol, reg,
                                      fw, iw, out)  # fmt: skip
        steps += more
        if more == 0 or res <= tol or steps >= budget:  # res is the residual after the step
            return steps, res
        for i in range(lam.shape[0]):
            if mu[i] * abs(lam[i]) > diverged:
                return steps, np.inf


@njit(cache=True)
def _exact_from_saved(
    C, d, zero, mu, weight, c, lam, lb, ub, m, budget, done, max_steps, tol, reg, switch, accept,
    save, vsave, fw, iw, out,
):  # fmt: skip
    """The exact phase (at most ``budget`` steps, ``done`` already spent this tick) from the
    state saved in (``save``, ``vsave``); with ``tol`` = 0 an accepted phase runs the rest of
    ``max_steps`` too. Returns (steps, residual, accepted); not accepted, (λ, θ̇) are restored."""
    steps, res = _exact_phase(
        C, d, zero, mu, weight, c, lam, lb, ub, m, budget, tol, reg, DIVERGED * switch, fw, iw, out
    )
    if res <= accept:
        if tol <= 0.0 and done + steps < max_steps:  # tol = 0: fixed cost, every step runs
            more, res = newton_steps_into(
                C, d, zero, weight, c, lam, lb, ub, m, max_steps - done - steps, tol, reg, fw, iw, out
            )
            steps += more
        return steps, res, True
    k, n = C.shape
    for i in range(k):
        lam[i] = save[i]
    for j in range(n):
        out[j] = vsave[j]
    return steps, res, False


@njit(cache=True)
def two_phase_into(
    C, d, mu, weight, c, lam, lb, ub, m, max_steps, exact_steps, tol, accept, switch, reg, fw, iw, out
):
    r"""One tick of the default network: the exact QP first, the leaky (softened) QP if it has no solution.

    Allocation-free, on buffers of length :func:`workspace_size` (``fw``) and k + n
    (``iw``). Two leak settings of the same network state (λ, θ̇):

    - *exact*: μ = 0, the λ-flow of QP (11) itself (:func:`newton_steps_into`); accepted
      when its KKT residual ‖P(λ + ∇φ) − λ‖∞ ≤ ``accept`` within ``exact_steps`` steps, and
      given up early when its multipliers run off (:data:`DIVERGED`). Then θ̇ solves (11).
    - *leaky*: μ = ``mu`` (:func:`leaky_steps_into`), whose fixed point is the softened QP
      of :mod:`rnnctl.solvers.softening` (μ1 = 1/w1, μ2 = 1/w2): the command when (11) is
      infeasible, or when the exact phase does not finish in its budget.

    Which phase runs first is read from the state: at a leaky fixed point row i is violated
    by exactly μᵢ|λᵢ|, so max μᵢ|λᵢ| > ``switch`` says the previous tick yielded (the
    equality or an obstacle row gave way by more than ``switch``). Then the leaky phase
    runs first (warm, so it converges in a few steps), and the exact phase is tried from
    its λ only if this tick's leaky output yields by at most ``switch``; otherwise the exact
    phase runs first from the warm λ, and on failure (λ, θ̇) are restored and the leaky
    phase runs with the rest of the budget. ``exact_steps`` ≤ 0 runs the leaky phase alone.
    With ``tol`` = 0 (fixed cost) an accepted exact phase runs the rest of the budget too;
    the leaky phase's primal steps stop at their round-off floor.

    ``out`` holds the previous θ̇ on entry (the leaky phase's warm start) and θ̇ on return.

    Returns:
        (steps, residual, phase): implicit steps of both phases together (≤ ``max_steps``),
        the residual of the phase that gave ``out`` (exact: ‖P(λ + ∇φ) − λ‖∞ in the units
        of d; leaky: that of :func:`leaky_steps_into`), and that phase (:data:`EXACT` or
        :data:`LEAKY`).
    """
    k, n = C.shape
    base = newton_workspace_size(k, n)
    zero = fw[base : base + k]
    save = fw[base + k : base + 2 * k]
    vsave = fw[base + 2 * k : base + 2 * k + n]
    if exact_steps <= 0:
        steps, res = leaky_steps_into(C, d, mu, weight, c, lam, lb, ub, m, max_steps, tol, reg, fw, iw, out)
        return steps, res, LEAKY
    yielded = 0.0
    for i in range(k):
        zero[i] = 0.0
        save[i] = lam[i]
        yielded = max(yielded, mu[i] * abs(lam[i]))
    if yielded <= switch:
        for j in range(n):
            vsave[j] = out[j]
        budget = min(exact_steps, max_steps)
        steps, res, accepted = _exact_from_saved(
            C, d, zero, mu, weight, c, lam, lb, ub, m, budget, 0, max_steps, tol, reg, switch, accept,
            save, vsave, fw, iw, out,
        )  # fmt: skip
        if accepted:
            return steps, res, EXACT
        more, res = leaky_steps_into(
            C, d, mu, weight, c, lam, lb, ub, m, max_steps - steps, tol, reg, fw, iw, out
        )
        return steps + more, res, LEAKY
    steps, res = leaky_steps_into(C, d, mu, weight, c, lam, lb, ub, m, max_steps, tol, reg, fw, iw, out)
    yielded = 0.0
    for i in range(k):
        yielded = max(yielded, mu[i] * abs(lam[i]))
    if yielded > switch or steps >= max_steps:
        return steps, res, LEAKY
    for i in range(k):
        save[i] = lam[i]
    for j in range(n):
        vsave[j] = out[j]
    budget = min(exact_steps, max_steps - steps)
    more, exact, accepted = _exact_from_saved(
        C, d, zero, mu, weight, c, lam, lb, ub, m, budget, steps, max_steps, tol, reg, switch, accept,
        save, vsave, fw, iw, out,
    )  # fmt: skip
    if accepted:
        return steps + more, exact, EXACT
    return steps + more, res, LEAKY


@njit(cache=True)
def screen_rows(A, b, G, h, lb, ub, mu1, mu2, C, d, mu, keep):
    r"""Stack the rows that can act anywhere in Ω into C = [A; −G_S], d = [b; −h_S], μ.

    Row i of Gθ̇ ≤ h is *screened out* when it holds strictly on the whole box,

    .. math::

        \max_{\dot\theta \in \Omega} G_i \dot\theta
        = \sum_j \max(G_{ij} lb_j, G_{ij} ub_j) < h_i

    (an infinite bound under a nonzero coefficient, or a NaN, keeps the row). Every iterate
    of the network lies in Ω — the output layer is θ̇ = P_Ω(u), the leaky phase's primal
    steps are projected onto Ω — so on every step of the tick such a row is strictly
    satisfied: ∂φ/∂λᵢ = −(hᵢ − Gᵢθ̇) < 0 and its slack (Gᵢθ̇ − hᵢ)⁺ = 0, it never enters the
    working set, and its multiplier is 0 at every fixed point of the exact and of the leaky
    network. The QP restricted to the other rows has the same feasible set within Ω and the
    same softened objective there, hence the same optimum: the fixed point stays exact. The
    bound is over the box, not over an iterate, so it holds on every step of the tick
    without being evaluated again. Inactive rows (Gᵢ = 0, hᵢ =
    :data:`~rnnctl.qp.obstacle_rows.INACTIVE`) and rows far from activity (hᵢ beyond what the
    joint speeds can reach) cost n reads here and nothing in the steps.

    Args:
        A, b: Equality rows (m, n), (m,) (always kept, first).
        G, h: Inequality rows (r, n), (r,).
        lb, ub: The box Ω, shape (n,).
        mu1, mu2: Leaks of the equality and of the inequality rows.
        C, d, mu: Outputs, at least (m + r, n), (m + r,), (m + r,); their leading rows are set.
        keep: Output, length ≥ m + r: the index in (λ1, λ2) of each kept row (as floats).

    Returns:
        The number of rows kept (m ≤ count ≤ m + r).
    """
    m, n = A.shape
    for i in range(m):
        for j in range(n):
            C[i, j] = A[i, j]
        d[i] = b[i]
        mu[i] = mu1
        keep[i] = i
    finite = True
    for j in range(n):
        finite = finite and np.isfinite(lb[j]) and np.isfinite(ub[j])
    k = m
    for i in range(G.shape[0]):
        reach = 0.0
        if finite:  # branch-free (max(g lb, g ub) = 0 for g = 0); a NaN shows in the sum of G_i
            probe = 0.0
            for j in range(n):
                g = G[i, j]
                reach += max(g * lb[j], g * ub[j])
                probe += g
            reach += 0.0 * probe
        else:
            for j in range(n):
                g = G[i, j]
                if g > 0.0:
                    reach += g * ub[j]
                elif g < 0.0:
                    reach += g * lb[j]
                elif g != 0.0:  # NaN
                    reach = np.nan
        if reach < h[i]:
            continue
        for j in range(n):
            C[k, j] = -G[i, j]
        d[k] = -h[i]
        mu[k] = mu2
        keep[k] = m + i
        k += 1
    return k


@njit(cache=True)
def screened_tick_into(
    A, b, G, h, weight, c, lam, lb, ub, mu1, mu2, max_steps, exact_steps, tol, accept, switch, reg,
    C, d, mu, fw, iw, out,
):  # fmt: skip
    """:func:`two_phase_into` on the rows :func:`screen_rows` keeps.

    Allocation-free: C (≥ (m + r, n)), d, mu (≥ m + r) are scratch, ``fw`` has length
    ≥ :func:`workspace_size` (m + r, n), ``iw`` ≥ m + r + n. ``lam`` is the whole state
    (λ1, λ2), shape (m + r,), updated in place (0 on the screened rows, their value at every
    fixed point); ``out`` holds the previous θ̇ on entry and θ̇ on return.

    Returns:
        (steps, residual, phase, rows kept) — as :func:`two_phase_into`; the residual is
        the whole QP's too (a screened row's term of ‖P(λ + ∇φ) − λ‖∞ is 0).
    """
    m, n = A.shape
    k0 = m + G.shape[0]
    base = _two_phase_size(k0, n)
    sub = fw[base : base + k0]
    keep = fw[base + k0 : base + 2 * k0]
    k = screen_rows(A, b, G, h, lb, ub, mu1, mu2, C, d, mu, keep)
    for a in range(k):
        sub[a] = lam[int(keep[a])]
    for i in range(m, k0):
        lam[i] = 0.0
    Ck = C.reshape(C.shape[0] * n)[: k * n].reshape((k, n))
    steps, res, phase = two_phase_into(
        Ck, d[:k], mu[:k], weight, c, sub[:k], lb, ub, m, max_steps, exact_steps, tol, accept, switch, reg,
        fw, iw, out,
    )  # fmt: skip
    for a in range(k):
        lam[int(keep[a])] = sub[a]
    return steps, res, phase, k


@njit(cache=True)
def rnn_tick(
    A, b, G, h, weight, c, lb, ub, lam, qd, mu1, mu2, max_steps, exact_steps, tol, accept, switch, reg
):
    """One control tick of the default network in one compiled call; returns (steps, residual, phase).

    :func:`screened_tick_into` on buffers allocated here; the state λ = (λ1, λ2) and
    θ̇ = ``qd`` (the previous command on entry) are updated in place.
    """
    m, n = A.shape
    k = m + G.shape[0]
    C = np.empty((k, n))
    d = np.empty(k)
    mu = np.empty(k)
    fw = np.empty(workspace_size(k, n))
    iw = np.empty(k + n, dtype=np.int64)
    steps, res, phase, _ = screened_tick_into(
        A, b, G, h, weight, c, lam, lb, ub, mu1, mu2, max_steps, exact_steps, tol, accept, switch, reg,
        C, d, mu, fw, iw, qd,
    )  # fmt: skip
    return steps, res, phase
