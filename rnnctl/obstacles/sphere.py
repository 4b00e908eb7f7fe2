"""A sphere obstacle (3-D): one nearest surface point per critical point."""

from __future__ import annotations

import numpy as np
from numba import njit

from rnnctl.obstacles import reading
from rnnctl.obstacles.obstacle import TranslatingShape, positive
from rnnctl.obstacles.primitive import TINY, primitive
from rnnctl.obstacles.surfaces import Ball
from rnnctl.reader import REQUIRED

#: Kind code of a sphere's primitive (column 0).
CODE = 1


@njit(cache=True)
def ball_distance(radius, cx, cy, cz, px, py, pz):
    """Signed distance |A − c| − R from A = (px, py, pz) to the ball (c, R), its unit
    gradient and the witness point: ``(distance, nx, ny, nz, wx, wy, wz)`` [m]."""
    dx, dy, dz = px - cx, py - cy, pz - cz
    norm = np.sqrt(dx * dx + dy * dy + dz * dz)
    if norm > TINY:
        nx, ny, nz = dx / norm, dy / norm, dz / norm
    else:
        nx, ny, nz = 1.0, 0.0, 0.0
    return norm - radius, nx, ny, nz, cx + radius * nx, cy + radius * ny, cz + radius * nz


@njit(cache=True)
def distance(prim, cx, cy, cz, px, py, pz):
    """The row primitive of a sphere: :func:`ball_distance` of radius ``prim[8]``."""
    return ball_distance(prim[8], cx, cy, cz, px, py, pz)


class Sphere(TranslatingShape, kind="sphere"):
    """A solid ball of centre c(t) = c + v t and radius R.

    Each critical point is paired with one row: its signed distance to the surface,
    |A − c| − R (negative inside), whose gradient is the unit vector from c to A.

    Args:
        center: c, shape (3,), in [m].
        radius: R in [m], positive.
        velocity: v, shape (3,), in [m/s]; zero for a static sphere.
        margin: Distance added to d for this obstacle [m] (:func:`~rnnctl.obstacles.noise_margin`).
    """

    def __init__(self, center, radius: float, velocity=None, margin: float = 0.0):
        self._init_motion(center, velocity, "sphere", margin)
        self.radius = positive(radius, "sphere radius")
        row = primitive(CODE, self.center, self.velocity, self.margin)
        row[8] = self.radius
        self._prims = row[None]

    @classmethod
    def from_table(cls, r) -> Sphere:
        """``center``, ``radius``, ``velocity?``, ``margin?``."""
        return cls(
            r.vector("center", REQUIRED, 3),
            r.number("radius", REQUIRED, positive=True),
            reading.velocity(r),
            reading.margin(r),
        )

    def fields(self) -> dict:
        return {**self.motion_fields(), "radius": self.radius}

    def primitives(self) -> np.ndarray:
        return self._prims

    def surface(self, offset: float, view=None) -> Ball:
        return Ball(self.radius + offset)

    def coal_geometries(self) -> list:
        import coal

        return [coal.Sphere(self.radius)]

    def __repr__(self) -> str:
        return (
            f"Sphere(center={self.center.tolist()}, radius={self.radius}, velocity={self.velocity.tolist()})"
        )
