"""Point-set obstacles O_j (§2.1), static or translating at constant velocity (§4.6)."""

from __future__ import annotations

import numpy as np
from numba import njit

from rnnctl.exceptions import InvalidInput
from rnnctl.obstacles import reading
from rnnctl.obstacles.obstacle import Obstacle, as_vector, nonnegative
from rnnctl.obstacles.primitive import primitive
from rnnctl.obstacles.sphere import ball_distance
from rnnctl.obstacles.surfaces import Ball

#: Kind code of a point's primitive (column 0).
CODE = 0


@njit(cache=True)
def distance(prim, cx, cy, cz, px, py, pz):
    """The row primitive of a point: |A − O| and its unit vector (a ball of radius 0)."""
    return ball_distance(0.0, cx, cy, cz, px, py, pz)


class PointSet(Obstacle, kind="points"):
    r"""Obstacle points p_j(t) = p_j(0) + v t.

    Args:
        points: Initial positions, shape (b, m) with m = 2 or 3, in [m].
        velocity: Common velocity v, shape (m,), in [m/s]; zero for a static set.
        margin: Distance added to d for these points [m] (:func:`~rnnctl.obstacles.noise_margin`).
    """

    def __init__(self, points, velocity=None, margin: float = 0.0):
        self.margin = nonnegative(margin, "obstacle margin")
        try:
            p = np.atleast_2d(np.asarray(points, dtype=float))
        except (TypeError, ValueError) as exc:
            raise InvalidInput(f"obstacle points must be numbers, got {points!r}") from exc
        if p.ndim != 2 or p.shape[0] == 0 or p.shape[1] not in (2, 3) or not np.all(np.isfinite(p)):
            raise InvalidInput(f"obstacle points must be a non-empty (b, 2) or (b, 3) array, got {points!r}")
        self.points0 = p
        self.dim = p.shape[1]
        self.velocity = (
            np.zeros(self.dim) if velocity is None else as_vector(velocity, self.dim, "obstacle velocity")
        )
        self._prims = np.array([primitive(CODE, pt, self.velocity, self.margin) for pt in p])

    @classmethod
    def from_table(cls, r) -> PointSet:
        """``points`` (rows of 2 or 3 numbers), ``velocity?``, ``margin?``."""
        points = r.matrix("points", (2, 3))
        return cls(points, reading.velocity(r, points.shape[1]), reading.margin(r))

    def fields(self) -> dict:
        out: dict = {"points": self.points0.tolist()}
        if np.any(self.velocity != 0):
            out["velocity"] = self.velocity.tolist()
        return out

    def primitives(self) -> np.ndarray:
        return self._prims

    def surface(self, offset: float, view=None) -> Ball | None:
        return Ball(offset) if offset > 0 else None

    def __repr__(self) -> str:
        return f"PointSet(points={self.points0.tolist()}, velocity={self.velocity.tolist()})"
