"""A plane obstacle (3-D): a table, a floor or a wall, the half space behind it solid.

The free side is where the unit normal n points; the solid is {x : n·(x − p(t)) ≤ 0} with
p(t) = p + v t a point of the plane. Each critical point A gets one row: its signed distance
n·(A − p(t)) (negative behind the plane), whose gradient is n, and the witness A − dist·n,
its foot on the plane.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from rnnctl.exceptions import InvalidInput
from rnnctl.obstacles import reading
from rnnctl.obstacles.obstacle import TranslatingShape, as_vector
from rnnctl.obstacles.primitive import primitive
from rnnctl.obstacles.surfaces import Mesh, orthonormal_basis
from rnnctl.reader import REQUIRED

#: Kind code of a plane's primitive (column 0).
CODE = 6
#: Half size [m] of the square drawn for a plane when no view bounds it.
DRAWN_HALF_SIZE = 1.0


@njit(cache=True)
def distance(prim, cx, cy, cz, px, py, pz):
    """The row primitive of a plane through c with unit normal ``prim[10:13]``: n·(A − c)."""
    nx, ny, nz = prim[10], prim[11], prim[12]
    dist = (px - cx) * nx + (py - cy) * ny + (pz - cz) * nz
    return dist, nx, ny, nz, px - dist * nx, py - dist * ny, pz - dist * nz


def _unit_normal(normal, what: str) -> np.ndarray:
    n = as_vector(normal, 3, what)
    norm = float(np.linalg.norm(n))
    if not norm > 1e-12:
        raise InvalidInput(f"{what} must be a non-zero vector, got {n.tolist()!r}")
    return n / norm


def _box_section(normal: np.ndarray, offset: float, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The polygon where the plane {x : n·x = offset} cuts the box [lo, hi], counter-clockwise
    about n, (k, 3); empty if it misses the box."""
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    values = corners @ normal - offset
    points = []
    for i in range(8):
        for j in range(i + 1, 8):
            if np.count_nonzero(corners[i] != corners[j]) != 1:
                continue  # not an edge of the box
            a, b = values[i], values[j]
            if a == 0.0:
                points.append(corners[i])
            elif a * b < 0.0:
                points.append(corners[i] + a / (a - b) * (corners[j] - corners[i]))
    if len(points) < 3:
        return np.zeros((0, 3))
    points = np.unique(np.round(np.array(points), 12), axis=0)
    e1, e2 = orthonormal_basis(normal)
    centre = points.mean(axis=0)
    angle = np.arctan2((points - centre) @ e2, (points - centre) @ e1)
    return points[np.argsort(angle)]


class Plane(TranslatingShape, kind="plane"):
    """The plane through ``point`` with unit ``normal``, solid behind it: p(t) = p + v t.

    Args:
        point: p, a point of the plane, shape (3,), in [m].
        normal: n, towards the free side, shape (3,), non-zero (normalised here).
        velocity: v, shape (3,), in [m/s]; zero for a fixed table, floor or wall.
        margin: Distance added to d for this obstacle [m] (:func:`~rnnctl.obstacles.noise_margin`).
    """

    bounded = False

    def __init__(self, point, normal, velocity=None, margin: float = 0.0):
        self._init_motion(point, velocity, "plane", margin)
        self.normal = _unit_normal(normal, "plane normal")
        row = primitive(CODE, self.center, self.velocity, self.margin)
        row[10:13] = self.normal
        self._prims = row[None]

    @property
    def point(self) -> np.ndarray:
        """p, the plane's point at t = 0, shape (3,) [m]."""
        return self.center

    @classmethod
    def from_table(cls, r) -> Plane:
        """``point``, ``normal`` (non-zero, towards the free side), ``velocity?``, ``margin?``."""
        point = r.vector("point", REQUIRED, 3, "m")
        normal = r.vector("normal", REQUIRED, 3)
        if not np.linalg.norm(normal) > 1e-12:
            raise r.error(
                "normal", f"expected a non-zero vector (towards the free side), got {normal.tolist()!r}"
            )
        return cls(point, normal, reading.velocity(r), reading.margin(r))

    def fields(self) -> dict:
        out: dict = {"point": self.point.tolist(), "normal": self.normal.tolist()}
        if np.any(self.velocity != 0):
            out["velocity"] = self.velocity.tolist()
        return out

    def primitives(self) -> np.ndarray:
        return self._prims

    def surface(self, offset: float, view=None) -> Mesh:
        """The plane at ``offset`` along n, cut to ``view`` (relative to p): a convex polygon;
        without a view, or if the plane misses it, a square of half size :data:`DRAWN_HALF_SIZE`."""
        n = self.normal
        polygon = np.zeros((0, 3)) if view is None else _box_section(n, offset, *view)
        if polygon.shape[0] < 3:
            e1, e2 = orthonormal_basis(n)
            foot = offset * n
            if view is not None:  # the square nearest the view's centre
                middle = 0.5 * (np.asarray(view[0]) + np.asarray(view[1]))
                foot = middle - (middle @ n - offset) * n
            s = DRAWN_HALF_SIZE
            polygon = foot + s * np.array([e1 + e2, -e1 + e2, -e1 - e2, e1 - e2])
        normals = np.repeat(n[None], polygon.shape[0], axis=0)
        return Mesh(polygon, np.arange(polygon.shape[0])[None], normals)

    def coal_geometries(self) -> list:
        import coal

        return [coal.Halfspace(self.normal, 0.0)]

    def __repr__(self) -> str:
        return f"Plane(point={self.point.tolist()}, normal={self.normal.tolist()})"
