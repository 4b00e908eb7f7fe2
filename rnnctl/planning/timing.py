r"""A joint path time-parametrised within the velocity limits.

The planner's path is a polyline θ_0 … θ_K in joint space, each segment a straight motion it
checked. :class:`TimedPath` runs along the same segments: segment k takes

.. math::  T_k = \max_j \frac{|\theta_{k+1,j} - \theta_{k,j}|}{s\,\dot\theta^+_j}

so every joint moves at most the fraction s (``speed``) of its velocity limit θ̇⁺ and the
slowest-bound joint sets the pace; θ(τ) is linear within a segment and holds the ends
outside [0, T]. The margin 1 − s is what the controller keeps for its feedback and for the
obstacle rows' reactions.
"""

from __future__ import annotations

import bisect

import numpy as np

from rnnctl.exceptions import InvalidInput

#: Default fraction s of the velocity limits the path asks for.
SPEED = 0.5


class TimedPath:
    """θ(τ) and θ̇(τ) along a polyline (τ from 0 at its start).

    Args:
        waypoints: (K + 1, n) joint angles [rad], K ≥ 0.
        v_max: Velocity limits θ̇⁺, shape (n,) [rad/s].
        speed: The fraction s of θ̇⁺ (0 < s ≤ 1).
    """

    def __init__(self, waypoints: np.ndarray, v_max: np.ndarray, speed: float = SPEED):
        W = np.atleast_2d(np.asarray(waypoints, dtype=float))
        if not 0 < speed <= 1:
            raise InvalidInput(f"path speed must be in (0, 1], got {speed!r}")
        steps = np.diff(W, axis=0)
        durations = (
            np.max(np.abs(steps) / (speed * np.asarray(v_max, dtype=float)), axis=1) if len(W) > 1 else []
        )
        keep = np.concatenate([[True], np.asarray(durations) > 1e-9])  # drop repeated waypoints
        self.waypoints = W[keep]
        d = np.asarray(durations)[keep[1:]] if len(W) > 1 else np.zeros(0)
        self.times = np.concatenate([[0.0], np.cumsum(d)])
        self._times = self.times.tolist()
        self.velocities = (
            np.diff(self.waypoints, axis=0) / d[:, None] if len(d) else np.zeros((0, W.shape[1]))
        )
        lengths = np.linalg.norm(np.diff(self.waypoints, axis=0), axis=1)
        #: Joint-space length still ahead of each waypoint [rad].
        self.remaining = np.concatenate([np.cumsum(lengths[::-1])[::-1], [0.0]])

    @property
    def duration(self) -> float:
        """T [s]."""
        return float(self.times[-1])

    @property
    def end(self) -> np.ndarray:
        """θ_K [rad]."""
        return self.waypoints[-1]

    def _segment(self, tau: float) -> int:
        return min(max(bisect.bisect_right(self._times, tau) - 1, 0), len(self._times) - 2)

    def at(self, tau: float) -> tuple[np.ndarray, np.ndarray]:
        """(θ(τ) [rad], θ̇(τ) [rad/s]), each shape (n,)."""
        if tau <= 0.0 or len(self.times) < 2:
            return self.waypoints[0].copy() if tau <= 0.0 else self.end.copy(), np.zeros(self.end.shape)
        if tau >= self.duration:
            return self.end.copy(), np.zeros(self.end.shape)
        k = self._segment(tau)
        v = self.velocities[k]
        return self.waypoints[k] + v * (tau - self.times[k]), v.copy()

    def samples(self, step: float) -> np.ndarray:
        """θ(τ) every ``step`` [s] from 0 to T, end included, shape (S, n)."""
        taus = np.append(np.arange(0.0, self.duration, step), self.duration)
        return np.array([self.at(t)[0] for t in taus])
