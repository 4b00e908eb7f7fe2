"""Point-set obstacles O_j (§2.1), static or translating at constant velocity (§4.6)."""

from __future__ import annotations

import numpy as np

from rnnctl.exceptions import InvalidInput
from rnnctl.obstacles.obstacle import Obstacle, Proximity, as_vector, unit_or_default


class PointSet(Obstacle):
    r"""Obstacle points p_j(t) = p_j(0) + v t.

    Args:
        points: Initial positions, shape (b, m) with m = 2 or 3, in [m].
        velocity: Common velocity v, shape (m,), in [m/s]; zero for a static set.
    """

    def __init__(self, points, velocity=None):
        p = np.atleast_2d(np.asarray(points, dtype=float))
        if p.ndim != 2 or p.shape[0] == 0 or p.shape[1] not in (2, 3) or not np.all(np.isfinite(p)):
            raise InvalidInput(f"obstacle points must be a non-empty (b, 2) or (b, 3) array, got {points!r}")
        self.points0 = p
        self.dim = p.shape[1]
        self.velocity = (
            np.zeros(self.dim) if velocity is None else as_vector(velocity, self.dim, "obstacle velocity")
        )

    @property
    def count(self) -> int:
        return self.points0.shape[0]

    def reference_points(self, t: float) -> np.ndarray:
        return self.points0 + self.velocity * t

    def proximity(self, points: np.ndarray, t: float) -> Proximity:
        o = self.reference_points(t)
        delta = points[:, None, :] - o[None, :, :]
        dist = np.linalg.norm(delta, axis=2)
        a = points.shape[0]
        witness = np.broadcast_to(o, (a,) + o.shape)
        vel = np.broadcast_to(self.velocity, witness.shape)
        return Proximity(dist, unit_or_default(delta, dist), witness, vel)

    def __repr__(self) -> str:
        return f"PointSet(points={self.points0.tolist()}, velocity={self.velocity.tolist()})"
