"""Measured obstacles: stamps, velocity estimates and the extrapolation horizon.

:meth:`rnnctl.qp.ControlProblem.update_obstacles` moves obstacles to measured positions at
a stamp s in the controller's time base. The rows of (8)–(9) then see each obstacle where
its velocity takes it from s, for at most the problem's ``stamp_horizon`` H: at tick t a
measured primitive sits at p + v·min(t − s, H). This module holds the per-row state of
those measurements and the two compiled loops over the primitive rows (layout in
:mod:`rnnctl.obstacles.proximity`: columns 1–3 position, 4–6 velocity, 7 stamp).
"""

from __future__ import annotations

import numpy as np
from numba import njit


class _LiveState:
    """Per-row state of the measured obstacles of one problem (rows = primitives).

    Attributes:
        rows: Scratch mask of the rows an update moves.
        given: The latest update of the row gave its velocity (no estimate).
        seen: The row has been stamped by an update.
        measured: The row has been moved by an update (stamped, or pending).
        moving: The row moves (nonzero velocity) and is within its horizon.
        horizon: H [s] (:attr:`~rnnctl.qp.ControlProblem.stamp_horizon`).
        due: The earliest s + H of a moving measured row [s] (inf: none).
        unchecked: Stamps were given before any tick: checked at the next one.
        watch: Some row is measured: every tick passes through ``prepare``.
        t_tick, t_tick_prev: The latest two ticks seen by ``prepare`` [s].
        wall_tick: ``time.perf_counter()`` at the latest tick [s].
    """

    def __init__(self, rows: int, horizon: float):
        self.rows = np.zeros(rows, dtype=bool)
        self.given = np.zeros(rows, dtype=bool)
        self.seen = np.zeros(rows, dtype=bool)
        self.measured = np.zeros(rows, dtype=bool)
        self.moving = np.zeros(rows, dtype=bool)
        self.horizon = horizon
        self.due = np.inf
        self.unchecked = False
        self.watch = False
        self.t_tick: float | None = None
        self.t_tick_prev: float | None = None
        self.wall_tick = 0.0


@njit(cache=True)
def stamp_rows(prims, last, rows, estimable, given, seen, moving, t, tau, m):
    """Stamp the primitive rows ``rows`` with ``t`` [s], estimating their velocities.

    A row whose velocity was not given (``given``) and that can be estimated
    (``estimable``: not a point cloud's) gets v̂ ← v̂ + α (Δp/Δt − v̂), α = Δt/(τ + Δt)
    (α = 1 for τ = 0), Δp and Δt since its previous stamp (``last``: position, velocity
    and stamp at the previous update); on its first update (not ``seen``) or at Δt = 0,
    v̂ keeps its previous value. ``moving`` is set for the stamped estimable rows.

    Args:
        prims: (B, WIDTH) primitives, positions already moved. last: (B, 7).
        rows, estimable, given, seen, moving: (B,) bool. t: The stamp [s]. tau: τ [s].
        m: Dimension.

    Returns:
        Whether a stamped row moves.
    """
    any_moving = False
    for r in range(prims.shape[0]):
        if not rows[r]:
            continue
        if estimable[r] and not given[r]:
            dt = t - last[r, 6]
            if seen[r] and dt > 0.0:
                alpha = dt / (tau + dt) if tau > 0.0 else 1.0
                for k in range(m):
                    raw = (prims[r, 1 + k] - last[r, k]) / dt
                    prims[r, 4 + k] = last[r, 3 + k] + alpha * (raw - last[r, 3 + k])
            else:
                for k in range(m):
                    prims[r, 4 + k] = last[r, 3 + k]
        prims[r, 7] = t
        for c in range(7):
            last[r, c] = prims[r, 1 + c]
        if estimable[r]:
            moving[r] = False
            for k in range(m):
                moving[r] = moving[r] or prims[r, 4 + k] != 0.0
        any_moving = any_moving or moving[r]
    return any_moving


@njit(cache=True)
def hold_at_horizon(prims, moving, estimable, t, horizon, m):
    """Hold the moving measured rows whose stamp is more than ``horizon`` before ``t``.

    A primitive row is moved to p + v·H and stopped (v = 0): it stays where its last
    measurement predicted it at s + H. A point cloud's row (``keeps``: its points and
    velocities live in the cloud) has its stamp moved to t − H instead, which puts every
    point at p + v·H at this tick.

    Returns:
        The next time [s] a moving row reaches its horizon (inf: none).
    """
    due = np.inf
    for r in range(prims.shape[0]):
        if not moving[r]:
            continue
        if t - prims[r, 7] > horizon:
            if not estimable[r]:
                prims[r, 7] = t - horizon
            else:
                for k in range(m):
                    prims[r, 1 + k] += prims[r, 4 + k] * horizon
                    prims[r, 4 + k] = 0.0
                moving[r] = False
                continue
        due = min(due, prims[r, 7] + horizon)
    return due
