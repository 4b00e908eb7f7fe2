"""A finite solid cylinder obstacle (3-D): one nearest surface point per critical point."""

from __future__ import annotations

import numpy as np
from numba import njit

from rnnctl.exceptions import InvalidInput
from rnnctl.obstacles import reading
from rnnctl.obstacles.obstacle import TranslatingShape, as_vector, positive
from rnnctl.obstacles.primitive import TINY, primitive
from rnnctl.obstacles.surfaces import Mesh, Outline, align_z, cylinder_profile, lathe_mesh, projected_outline
from rnnctl.reader import REQUIRED

#: Kind code of a cylinder's primitive (column 0).
CODE = 2
#: The axis of a cylinder (and a capsule) that gives none: upright.
DEFAULT_AXIS = (0.0, 0.0, 1.0)


def unit_axis(axis, what: str) -> np.ndarray:
    """A non-zero 3-vector, normalised."""
    axis = as_vector(axis, 3, what)
    norm = np.linalg.norm(axis)
    if norm < 1e-12:
        raise InvalidInput(f"{what} must be a non-zero vector, got {axis.tolist()!r}")
    return axis / norm


def normal_to(axis: np.ndarray) -> np.ndarray:
    """A fixed unit vector normal to ``axis`` (for points exactly on it)."""
    helper = np.eye(3)[int(np.argmin(np.abs(axis)))]
    perp = helper - (helper @ axis) * axis
    return perp / np.linalg.norm(perp)


@njit(cache=True)
def distance(prim, cx, cy, cz, px, py, pz):
    """The row primitive of a solid cylinder with flat caps: side, cap or rim, whichever is nearest."""
    dx, dy, dz = px - cx, py - cy, pz - cz
    ax, ay, az = prim[10], prim[11], prim[12]
    h = dx * ax + dy * ay + dz * az
    rx, ry, rz = dx - h * ax, dy - h * ay, dz - h * az
    r = np.sqrt(rx * rx + ry * ry + rz * rz)
    if r > TINY:
        ex, ey, ez = rx / r, ry / r, rz / r
    else:
        ex, ey, ez = prim[13], prim[14], prim[15]
    sign_h = 1.0 if h >= 0.0 else -1.0
    dr = r - prim[8]
    dh = abs(h) - prim[9]
    if dr > 0.0 and dh > 0.0:
        dist = np.hypot(dr, dh)
        nx = (dr * ex + dh * sign_h * ax) / dist
        ny = (dr * ey + dh * sign_h * ay) / dist
        nz = (dr * ez + dh * sign_h * az) / dist
    elif dr >= dh:
        dist, nx, ny, nz = dr, ex, ey, ez
    else:
        dist, nx, ny, nz = dh, sign_h * ax, sign_h * ay, sign_h * az
    return dist, nx, ny, nz, px - dist * nx, py - dist * ny, pz - dist * nz


class Cylinder(TranslatingShape, kind="cylinder"):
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
        margin: Distance added to d for this obstacle [m] (:func:`~rnnctl.obstacles.noise_margin`).
    """

    def __init__(
        self, center, radius: float, height: float, axis=DEFAULT_AXIS, velocity=None, margin: float = 0.0
    ):
        self._init_motion(center, velocity, "cylinder", margin)
        self.radius = positive(radius, "cylinder radius")
        self.height = positive(height, "cylinder height")
        self.axis = unit_axis(axis, "cylinder axis")
        row = primitive(CODE, self.center, self.velocity, self.margin)
        row[8], row[9] = self.radius, 0.5 * self.height
        row[10:13], row[13:16] = self.axis, normal_to(self.axis)
        self._prims = row[None]

    @classmethod
    def from_table(cls, r) -> Cylinder:
        """``center``, ``radius``, ``height``, ``axis?``, ``velocity?``, ``margin?``."""
        center = r.vector("center", REQUIRED, 3)
        radius = r.number("radius", REQUIRED, positive=True)
        height = r.number("height", REQUIRED, positive=True)
        return cls(
            center, radius, height, reading.axis(r, DEFAULT_AXIS), reading.velocity(r), reading.margin(r)
        )

    def fields(self) -> dict:
        return {
            **self.motion_fields(),
            "radius": self.radius,
            "height": self.height,
            "axis": self.axis.tolist(),
        }

    def primitives(self) -> np.ndarray:
        return self._prims

    @property
    def frame_rotation(self) -> np.ndarray:
        return align_z(self.axis)

    def surface(self, offset: float, view=None) -> Mesh:
        """The lathed profile at ``offset``; an upright cylinder is cut to the view's heights
        (a tall column: the part in view, its tube left open at the cut)."""
        profile = cylinder_profile(self.radius, self.height, offset)
        if view is not None and abs(self.axis[2]) > 0.99:
            up = np.sign(self.axis[2])
            h = np.clip(profile[:, 1] * up, view[0][2], view[1][2])
            cut = ~np.isclose(h, profile[:, 1] * up) & (profile[:, 0] < profile[:, 0].max() - 1e-12)
            profile = np.column_stack([profile[:, 0], h * up])[~cut]
        return lathe_mesh(profile, 48)

    def outline(self, offset: float, axes, view=None) -> Outline:
        """A circle seen along the axis, else the projection of the lathed surface."""
        normal = int(np.setdiff1d([0, 1, 2], axes)[0])
        if abs(self.axis[normal]) > 1 - 1e-9:
            return Outline(self.radius + offset)
        return projected_outline(lathe_mesh(cylinder_profile(self.radius, self.height, offset), 96),
                                 self.frame_rotation, axes)  # fmt: skip

    def coal_geometries(self) -> list:
        import coal

        return [coal.Cylinder(self.radius, self.height)]

    def __repr__(self) -> str:
        return (
            f"Cylinder(center={self.center.tolist()}, radius={self.radius}, height={self.height}, "
            f"axis={self.axis.tolist()}, velocity={self.velocity.tolist()})"
        )
