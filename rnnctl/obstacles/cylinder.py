"""A finite solid cylinder obstacle (3-D): one nearest surface point per critical point."""

from __future__ import annotations

import numpy as np

from rnnctl.exceptions import InvalidInput
from rnnctl.obstacles.obstacle import Proximity, TranslatingShape, as_vector


def _positive(value, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value) or value <= 0:
        raise InvalidInput(f"cylinder {what} must be a positive number [m], got {value!r}")
    return float(value)


class Cylinder(TranslatingShape):
    """A solid cylinder with flat caps, centre c(t) = c + v t (the middle of its axis).

    Each critical point A is paired with one row: its signed distance to the surface
    (negative inside), the unit gradient of that distance and the nearest surface point
    (on the side, a cap, or the rim where they meet).

    Args:
        center: c, middle of the axis segment, shape (3,), in [m].
        radius: R in [m], positive.
        height: Length H of the axis segment in [m], positive.
        axis: Direction of the axis, shape (3,), normalised here.
        velocity: v, shape (3,), in [m/s]; zero for a static cylinder.
    """

    dim = 3

    def __init__(self, center, radius: float, height: float, axis=(0.0, 0.0, 1.0), velocity=None):
        self.center = as_vector(center, 3, "cylinder center")
        self.radius = _positive(radius, "radius")
        self.height = _positive(height, "height")
        axis = as_vector(axis, 3, "cylinder axis")
        norm = np.linalg.norm(axis)
        if norm < 1e-12:
            raise InvalidInput(f"cylinder axis must be a non-zero vector, got {axis.tolist()!r}")
        self.axis = axis / norm
        self.velocity = np.zeros(3) if velocity is None else as_vector(velocity, 3, "cylinder velocity")
        # A fixed unit vector normal to the axis, for points exactly on the axis.
        helper = np.eye(3)[int(np.argmin(np.abs(self.axis)))]
        perp = helper - (helper @ self.axis) * self.axis
        self._perp = perp / np.linalg.norm(perp)

    def signed_distance(self, points: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Signed distance [m], shape (a,), and its unit gradient, shape (a, 3)."""
        p = np.asarray(points, dtype=float) - self.center_at(t)
        h = p @ self.axis  # axial coordinate
        radial = p - h[:, None] * self.axis
        r = np.linalg.norm(radial, axis=1)
        e_r = np.where((r > 1e-12)[:, None], radial / np.maximum(r, 1e-12)[:, None], self._perp)
        e_h = np.where(h >= 0, 1.0, -1.0)[:, None] * self.axis
        dr = r - self.radius  # > 0 outside the side surface
        dz = np.abs(h) - 0.5 * self.height  # > 0 beyond a cap
        rim = (dr > 0) & (dz > 0)
        rim_dist = np.hypot(np.maximum(dr, 0), np.maximum(dz, 0))
        side = ~rim & (dr >= dz)
        dist = np.where(rim, rim_dist, np.maximum(dr, dz))
        normal = np.where(side[:, None], e_r, e_h)
        safe = np.maximum(rim_dist, 1e-300)[:, None]
        rim_normal = (np.maximum(dr, 0)[:, None] * e_r + np.maximum(dz, 0)[:, None] * e_h) / safe
        normal = np.where(rim[:, None], rim_normal, normal)
        return dist, normal

    def proximity(self, points: np.ndarray, t: float) -> Proximity:
        points = np.asarray(points, dtype=float)
        dist, normal = self.signed_distance(points, t)
        witness = points - dist[:, None] * normal
        a = points.shape[0]
        vel = np.broadcast_to(self.velocity, (a, 1, 3))
        return Proximity(dist[:, None], normal[:, None, :], witness[:, None, :], vel)

    def __repr__(self) -> str:
        return (
            f"Cylinder(center={self.center.tolist()}, radius={self.radius}, height={self.height}, "
            f"axis={self.axis.tolist()}, velocity={self.velocity.tolist()})"
        )
