r"""The recurrent neural network (15) as a solver of QP (11) and of diagonal-cost QPs.

The network solves min ½ θ̇ᵀWθ̇ + cᵀθ̇ s.t. Aθ̇ = b, Gθ̇ ≤ h, lb ≤ θ̇ ≤ ub with W = diag(w),
w > 0 — QP (11) is W = I, c = 0 — read from a :class:`qpsolvers.Problem` as P = W, q = c.
Its output layer (15a) is θ̇ = P_Ω(W⁻¹(Aᵀλ1 − Gᵀλ2 − c)); a non-diagonal P has no such
layer and is refused (:class:`~rnnctl.exceptions.SolverError`).

The network state — θ̇, λ1 ∈ ℝᵐ, λ2 ∈ ℝ^{ab}_+ — is advanced every control tick and carried
over to the next one: the network *tracks* the moving optimum rather than solving each QP
from scratch. Two discretisations (see :mod:`rnnctl.solvers.rnn_kernels`):

``variant="paper"``
    (15) exactly as written, explicit Euler with ``substeps`` steps of h = Δt/substeps per
    tick, no leak. Faithful, and it shows the paper's failure modes: when (11) is
    infeasible (the task asks more than ±θ̇⁺ allows) λ1 winds up and the obstacle rows lose.
``variant="newton"`` (default)
    θ̇ at its equilibrium and the λ-flow (15b)–(15c) integrated by linearly-implicit Euler
    steps in the semi-smooth Newton limit, with a ratio test and an exact search along each
    step so that degenerate active sets (more active rows than free joints) do not stall
    it; up to ``substeps`` steps per tick, stopping once the KKT residual is below
    ``tolerance``. Two phases of the same state (:func:`~rnnctl.solvers.rnn_kernels.two_phase_into`):
    the *exact* phase is (15) without leaks, whose fixed point is QP (11) itself; when it
    does not reach a solution of (11) within ``exact_steps`` steps (the QP is infeasible),
    the *leaky* phase runs: leaks μ1 on λ1 (``tracking_leak``) and μ2 ≪ μ1 on λ2
    (``safety_leak``) bound the multipliers, and its fixed point is the softened QP of
    :mod:`rnnctl.solvers.softening` with w1 = 1/μ1, w2 = 1/μ2 (the defaults are those
    weights), the problem the QP solvers fall back to: the equality (11b) yields by μ1·λ1
    while the obstacle rows (11d) stay hard, safety first. With leaks λ has an equilibrium
    for each θ̇, so the leaky phase steps θ̇ (the state of (15a)) with λ at that equilibrium
    (projected Newton steps, :func:`~rnnctl.solvers.rnn_kernels.leaky_primal_into`), which
    reaches the softened optimum in a step or two where the λ-flow, whose multipliers grow
    like 1/μ, ran out of its budget; the λ-flow takes over where those steps stall
    (degenerate optima). Which phase runs first is read
    from the state (a state that yielded the previous tick starts leaky), so a feasible tick
    costs the exact phase alone and an infeasible one mostly the leaky phase alone.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import qpsolvers
import scipy.sparse as spa

from rnnctl.budget import DEFAULT_CONTROL_DT, check_control_dt
from rnnctl.exceptions import InvalidInput, SolverError
from rnnctl.solvers import rnn_kernels as kernels
from rnnctl.solvers.base import Solver
from rnnctl.solvers.softening import SAFETY_WEIGHT, TRACKING_WEIGHT

VARIANTS = ("newton", "paper")


@dataclass(frozen=True)
class RNNSettings:
    """Settings of the RNN solver.

    Attributes:
        variant: ``newton`` (default) or ``paper``.
        epsilon: ε of (15) in [s]. In ``paper`` it sets the Euler step h/ε; in ``newton``
            ``implicit_scale · epsilon / (dt/substeps)`` is a lower bound on the implicit
            step's proximal weight ρ = ε/h.
        substeps: Euler substeps (paper) or maximum implicit steps (newton) per tick.
        tolerance: ``newton`` stops a tick early when ‖P(λ + ∇φ) − λ‖∞ ≤ tolerance; 0
            runs every substep (fixed cost, the benchmark's tracking mode) where the exact
            phase gives the command (the leaky phase's θ̇ steps stop at their round-off).
        tracking_leak: μ1, the leak of λ1 in the leaky phase (0 in the paper); default
            1/w1 of the softened QP (:data:`~rnnctl.solvers.softening.TRACKING_WEIGHT`).
        safety_leak: μ2, the leak of λ2 (0 in the paper); keep μ2 ≪ μ1. Default 1/w2
            (:data:`~rnnctl.solvers.softening.SAFETY_WEIGHT`).
        implicit_scale: Factor on ε/h in the implicit step; 0 leaves ρ adaptive alone.
        infeasibility_tolerance: A tick counts as infeasible when the equality residual
            |Jθ̇ − b|∞ of the output exceeds this, in [m/s]. ``newton`` also starts a tick
            with the leaky phase when the state yields by more than this (max μᵢ|λᵢ|), and
            tries the exact phase after it only when the leaky output yields by less.
        exact_steps: ``newton``: at most this many of the ``substeps`` go to the exact
            (leak-free) phase per tick; 0 runs the leaky network alone (no exact phase).
        exact_tolerance: ``newton``: the exact phase's output is the command when its KKT
            residual is at most this (it solves (11) to that accuracy).
    """

    variant: str = "newton"
    epsilon: float = 1e-3
    substeps: int = 20
    tolerance: float = 1e-10
    tracking_leak: float = 1.0 / TRACKING_WEIGHT
    safety_leak: float = 1.0 / SAFETY_WEIGHT
    implicit_scale: float = 0.0
    infeasibility_tolerance: float = 1e-4
    exact_steps: int = 10
    exact_tolerance: float = 1e-9

    def __post_init__(self) -> None:
        if self.variant not in VARIANTS:
            raise InvalidInput(f"RNN variant must be one of {', '.join(VARIANTS)}, got {self.variant!r}")
        if not (isinstance(self.substeps, int) and self.substeps >= 1):
            raise InvalidInput(f"RNN substeps must be an integer >= 1, got {self.substeps!r}")
        if not (isinstance(self.exact_steps, int) and not isinstance(self.exact_steps, bool)):
            raise InvalidInput(f"RNN exact_steps must be an integer >= 0, got {self.exact_steps!r}")
        if self.exact_steps < 0:
            raise InvalidInput(f"RNN exact_steps must be an integer >= 0, got {self.exact_steps!r}")
        if not (np.isfinite(self.epsilon) and self.epsilon > 0):
            raise InvalidInput(f"RNN epsilon must be positive [s], got {self.epsilon!r}")
        for name in (
            "tolerance",
            "tracking_leak",
            "safety_leak",
            "implicit_scale",
            "infeasibility_tolerance",
            "exact_tolerance",
        ):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise InvalidInput(f"RNN {name} must be >= 0, got {value!r}")

    @classmethod
    def paper(cls, substeps: int = 10, epsilon: float = 1e-3) -> RNNSettings:
        """The paper's network: explicit Euler, no leaks."""
        return cls("paper", epsilon, substeps, 0.0, 0.0, 0.0, exact_steps=0)


def _dense(M) -> np.ndarray:
    return M.toarray() if spa.issparse(M) else np.asarray(M, dtype=float)


def _cost(problem: qpsolvers.Problem) -> tuple[np.ndarray, np.ndarray]:
    """(w, c): the diagonal of P = W and q = c, each shape (n,), checked.

    Raises:
        SolverError: P is not diagonal with a positive diagonal (no output layer (15a)).
        InvalidInput: q does not have shape (n,) or is not finite.
    """
    P = _dense(problem.P)
    if P.ndim != 2 or P.shape[0] != P.shape[1] or not np.all(np.isfinite(P)):
        raise InvalidInput(f"P must be a finite square matrix, got shape {P.shape}")
    w = np.ascontiguousarray(np.diag(P), dtype=float)
    if np.count_nonzero(P - np.diag(w)):
        i, j = np.argwhere(P - np.diag(w))[0]
        raise SolverError(
            f"the RNN needs a diagonal cost matrix P (its output layer is P_Ω(P⁻¹(Aᵀλ1 − Gᵀλ2 − q))), "
            f"but P[{i}, {j}] = {float(P[i, j])!r}"
        )
    if not np.all(np.isfinite(w) & (w > 0)):
        raise SolverError(f"the RNN needs a positive, finite diagonal of P, got {w.tolist()}")
    c = np.zeros(w.size) if problem.q is None else np.asarray(problem.q, dtype=float).reshape(-1)
    if c.shape != w.shape or not np.all(np.isfinite(c)):
        raise InvalidInput(f"q must be a finite vector of shape ({w.size},), got {np.shape(problem.q)}")
    return w, np.ascontiguousarray(c)


def _arrays(problem: qpsolvers.Problem):
    """(A, b, G, h, lb, ub) as contiguous float arrays; absent parts as empty rows / ±inf."""
    n = np.shape(problem.P)[0]

    def rows(M, v, name):
        if M is None:
            return np.zeros((0, n)), np.zeros(0)
        M = np.ascontiguousarray(_dense(M), dtype=float).reshape(-1, n)
        v = np.ascontiguousarray(v, dtype=float).reshape(-1)
        if v.shape[0] != M.shape[0]:
            raise InvalidInput(f"{name}: {M.shape[0]} rows but a right-hand side of length {v.shape[0]}")
        return M, v

    A, b = rows(problem.A, problem.b, "A/b")
    G, h = rows(problem.G, problem.h, "G/h")
    lb = np.full(n, -np.inf) if problem.lb is None else np.ascontiguousarray(problem.lb, float).reshape(-1)
    ub = np.full(n, np.inf) if problem.ub is None else np.ascontiguousarray(problem.ub, float).reshape(-1)
    if lb.shape != (n,) or ub.shape != (n,):
        raise InvalidInput(f"lb and ub must have shape ({n},), got {lb.shape} and {ub.shape}")
    return A, b, G, h, lb, ub


class RNN(Solver):
    """The RNN (15), stepped once per control tick with its state carried over.

    Args:
        settings: Variant and discretisation; :class:`RNNSettings` defaults if omitted.
        control_dt: Period Δt in [s] of a call of :meth:`step` (and the scale of
            :meth:`solve`'s steps) when the network runs on its own. Inside a
            :class:`~rnnctl.controller.Controller` the controller's period is used instead
            (its tick reads :meth:`regularisation_at` and :meth:`euler_ratio` of it).
    """

    name = "rnn"

    def __init__(self, settings: RNNSettings | None = None, control_dt: float = DEFAULT_CONTROL_DT):
        control_dt = check_control_dt(control_dt)
        self.settings = settings or RNNSettings()
        self.name = "rnn" if self.settings.variant == "newton" else f"rnn-{self.settings.variant}"
        self.control_dt = control_dt
        self.reset()

    def reset(self) -> None:
        self.qd: np.ndarray | None = None
        self.lam: np.ndarray | None = None
        self.lam1: np.ndarray | None = None
        self.lam2: np.ndarray | None = None

    def describe(self) -> dict:
        return {"name": self.name, "control_dt": self.control_dt, **asdict(self.settings)}

    def _ensure_state(self, n: int, m: int, r: int) -> None:
        if self.qd is None or self.qd.shape[0] != n or self.lam1.shape[0] != m or self.lam2.shape[0] != r:
            self.qd, self.lam = np.zeros(n), np.zeros(m + r)
            self.lam1, self.lam2 = self.lam[:m], self.lam[m:]

    def tracking_state(self, n: int, m: int, r: int) -> tuple[np.ndarray, np.ndarray]:
        """The network state (λ1, λ2) of shape (m + r,) and θ̇ of shape (n,), updated in place.

        λ1 and λ2 are views of the first array, so a compiled tick that writes into it
        (:mod:`rnnctl.tick`) and :meth:`step` advance the same network.
        """
        self._ensure_state(n, m, r)
        return self.lam, self.qd

    @property
    def regularisation(self) -> float:
        """ε/h of the implicit step at this network's own period (0 in the Newton limit)."""
        return self.regularisation_at(self.control_dt)

    def regularisation_at(self, control_dt: float) -> float:
        """ε/h of the implicit step, h = Δt / substeps, for the period ``control_dt`` [s]."""
        s = self.settings
        return s.implicit_scale * s.epsilon / (control_dt / s.substeps)

    def euler_ratio(self, control_dt: float) -> float:
        """h/ε of the paper's explicit Euler substeps, h = Δt / substeps, for ``control_dt`` [s]."""
        s = self.settings
        return control_dt / s.substeps / s.epsilon

    def step(self, problem: qpsolvers.Problem) -> qpsolvers.Solution:
        """Advance the network by one control period on this tick's QP (tracking mode).

        ``newton``: at most ``substeps`` implicit steps, stopping at ``tolerance``: the
        exact phase (QP (11)) and, when it finds no solution, the leaky phase (the softened
        QP); ``paper``: ``substeps`` explicit Euler steps of (15). ``extras["phase"]`` is
        ``"exact"`` or ``"leaky"`` (``"paper"`` for the paper's network); the state θ̇ (the
        previous command) is the leaky phase's warm start. ``extras["kkt_residual"]`` is the
        residual of the phase that gave the command (exact: ‖P(λ + ∇φ) − λ‖∞; leaky: that,
        or the projected Newton step on θ̇ [rad/s]).

        Raises:
            SolverError: P is not diagonal with a positive diagonal.
        """
        s = self.settings
        w, c = _cost(problem)
        A, b, G, h, lb, ub = _arrays(problem)
        m, n = A.shape
        self._ensure_state(n, m, G.shape[0])
        if s.variant == "paper":
            ratio = self.euler_ratio(self.control_dt)
            kernels.euler_steps(A, b, G, h, w, c, lb, ub, self.qd, self.lam1, self.lam2, s.substeps, ratio)
            sol = self._solution(problem, A, b, G, lb, ub, self.qd.copy(), s.substeps, np.nan)
            sol.extras["phase"] = "paper"
            return sol
        steps, res, phase = kernels.rnn_tick(
            A, b, G, h, w, c, lb, ub, self.lam, self.qd, s.tracking_leak, s.safety_leak, s.substeps,
            s.exact_steps, s.tolerance, max(s.tolerance, s.exact_tolerance), s.infeasibility_tolerance,
            self.regularisation,
        )  # fmt: skip
        sol = self._solution(problem, A, b, G, lb, ub, self.qd.copy(), steps, res)
        sol.extras["phase"] = "exact" if phase == kernels.EXACT else "leaky"
        return sol

    def solve(
        self,
        problem: qpsolvers.Problem,
        tolerance: float = 1e-9,
        max_steps: int = 500,
        warm_start: bool = True,
    ) -> qpsolvers.Solution:
        """Solve mode: iterate on the frozen QP, without leaks, to a KKT tolerance.

        ``newton`` stops when ‖P(λ + ∇φ) − λ‖∞ ≤ ``tolerance`` (primal feasibility and
        complementarity of the output; stationarity holds by the output layer);
        ``paper`` when that residual and |θ̇ − P_Ω(W⁻¹(Cᵀλ − c))|∞ are below it, checked
        every ``substeps`` Euler steps. ``found`` is False if ``max_steps`` pass first
        (for example when the QP is infeasible).

        Raises:
            SolverError: P is not diagonal with a positive diagonal.
        """
        s = self.settings
        w, c = _cost(problem)
        A, b, G, h, lb, ub = _arrays(problem)
        m, n = A.shape
        if not warm_start:
            self.reset()
        self._ensure_state(n, m, G.shape[0])
        if s.variant == "paper":
            ratio = self.euler_ratio(self.control_dt)
            steps, res = 0, np.inf
            while steps < max_steps and not res <= tolerance:
                kernels.euler_steps(
                    A, b, G, h, w, c, lb, ub, self.qd, self.lam1, self.lam2, s.substeps, ratio
                )
                steps += s.substeps
                res = self._network_residual(A, b, G, h, w, c, lb, ub)
            sol = self._solution(problem, A, b, G, lb, ub, self.qd.copy(), steps, res)
        else:
            C, d, mu = kernels.stack_constraints(A, b, G, h, 0.0, 0.0)
            v, steps, res = kernels.newton_steps(
                C, d, mu, w, c, self.lam, lb, ub, m, max_steps, tolerance, self.regularisation
            )
            self.qd[:] = v
            sol = self._solution(problem, A, b, G, lb, ub, v, steps, res)
        sol.found = bool(sol.found and res <= tolerance)
        return sol

    def solution_of(self, problem: qpsolvers.Problem, x: np.ndarray) -> qpsolvers.Solution:
        """A Solution of ``problem`` with primal ``x`` and this network's multipliers."""
        A, b, G, h, lb, ub = _arrays(problem)
        self._ensure_state(A.shape[1], A.shape[0], G.shape[0])
        return self._solution(problem, A, b, G, lb, ub, np.array(x, dtype=float), 0, np.nan)

    def _network_residual(self, A, b, G, h, w, c, lb, ub) -> float:
        """KKT residual of the paper network's state: ‖P(λ + ∇φ) − λ‖∞ and |θ̇ − x(λ)|∞."""
        x = np.clip((A.T @ self.lam1 - G.T @ self.lam2 - c) / w, lb, ub)
        r = [np.max(np.abs(self.qd - x), initial=0.0), np.max(np.abs(b - A @ x), initial=0.0)]
        g2 = G @ x - h
        r.append(np.max(np.abs(np.maximum(self.lam2 + g2, 0.0) - self.lam2), initial=0.0))
        return float(max(r))

    def _solution(self, problem, A, b, G, lb, ub, x, steps, residual) -> qpsolvers.Solution:
        """The network's output and multipliers in qpsolvers' conventions.

        y = −λ1, z = λ2 and z_box = W(u − P_Ω(u)), u = W⁻¹(Aᵀλ1 − Gᵀλ2 − c): the network's
        own multipliers. At x = P_Ω(u) they satisfy stationarity by construction, so
        ``Solution.dual_residual()`` does not grade the RNN: use
        :func:`rnnctl.solvers.kkt.kkt_residuals`, which recovers multipliers from x alone.
        """
        w, c = _cost(problem)
        u = (A.T @ self.lam1 - G.T @ self.lam2 - c) / w
        sol = qpsolvers.Solution(problem)
        sol.found = bool(np.all(np.isfinite(x)))
        sol.x = x
        sol.y = -self.lam1.copy() if problem.A is not None else None
        sol.z = self.lam2.copy() if problem.G is not None else None
        sol.z_box = w * (u - np.clip(u, lb, ub))
        eq_res = float(np.max(np.abs(A @ x - b))) if A.size else 0.0
        sol.extras = {
            "steps": int(steps),
            "kkt_residual": float(residual),
            "equality_residual": eq_res,
            "infeasible": bool(eq_res > self.settings.infeasibility_tolerance),
        }
        return sol
