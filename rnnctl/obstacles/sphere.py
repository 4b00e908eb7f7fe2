"""A sphere obstacle (3-D): one nearest surface point per critical point."""

from __future__ import annotations

import numpy as np

from rnnctl.exceptions import InvalidInput
from rnnctl.obstacles.obstacle import Proximity, TranslatingShape, as_vector, unit_or_default


class Sphere(TranslatingShape):
    """A solid ball of centre c(t) = c + v t and radius R.

    Each critical point is paired with one row: its signed distance to the surface,
    |A − c| − R (negative inside), whose gradient is the unit vector from c to A.

    Args:
        center: c, shape (3,), in [m].
        radius: R in [m], positive.
        velocity: v, shape (3,), in [m/s]; zero for a static sphere.
    """

    dim = 3

    def __init__(self, center, radius: float, velocity=None):
        self.center = as_vector(center, 3, "sphere center")
        if (
            isinstance(radius, bool)
            or not isinstance(radius, (int, float))
            or not np.isfinite(radius)
            or radius <= 0
        ):
            raise InvalidInput(f"sphere radius must be a positive number [m], got {radius!r}")
        self.radius = float(radius)
        self.velocity = np.zeros(3) if velocity is None else as_vector(velocity, 3, "sphere velocity")

    def proximity(self, points: np.ndarray, t: float) -> Proximity:
        points = np.asarray(points, dtype=float)
        c = self.center_at(t)
        delta = points - c
        norm = np.linalg.norm(delta, axis=1)
        normal = unit_or_default(delta, norm)
        witness = c + self.radius * normal
        a = points.shape[0]
        vel = np.broadcast_to(self.velocity, (a, 1, 3))
        return Proximity((norm - self.radius)[:, None], normal[:, None, :], witness[:, None, :], vel)

    def __repr__(self) -> str:
        return (
            f"Sphere(center={self.center.tolist()}, radius={self.radius}, velocity={self.velocity.tolist()})"
        )
