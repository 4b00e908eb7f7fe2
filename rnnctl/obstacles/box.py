"""Box and capsule obstacles (3-D): one nearest surface point per critical point."""

from __future__ import annotations

import numpy as np
from numba import njit

from rnnctl.exceptions import InvalidInput
from rnnctl.obstacles import reading
from rnnctl.obstacles.cylinder import DEFAULT_AXIS, unit_axis
from rnnctl.obstacles.obstacle import TranslatingShape, as_vector, positive
from rnnctl.obstacles.primitive import primitive
from rnnctl.obstacles.sphere import ball_distance
from rnnctl.obstacles.surfaces import Mesh, align_z, box_mesh, capsule_profile, lathe_mesh, offset_hull
from rnnctl.reader import REQUIRED

#: Kind codes of a box's and a capsule's primitive (column 0).
BOX_CODE, CAPSULE_CODE = 3, 4


def rotation_matrix(value, what: str) -> np.ndarray:
    """A 3 × 3 rotation matrix (orthonormal, det +1 within 1e-9)."""
    try:
        R = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInput(f"{what} must be a 3x3 rotation matrix, got {value!r}") from exc
    if R.shape != (3, 3) or not np.all(np.isfinite(R)):
        raise InvalidInput(f"{what} must be a 3x3 rotation matrix, got {value!r}")
    if np.abs(R.T @ R - np.eye(3)).max() > 1e-9 or np.linalg.det(R) < 0:
        raise InvalidInput(f"{what} must be orthonormal with determinant +1, got {R.tolist()!r}")
    return R


@njit(cache=True)
def box_distance(prim, cx, cy, cz, px, py, pz):
    """The row primitive of a solid box of half extents e, rotation R: distance outside, −depth inside."""
    dx, dy, dz = px - cx, py - cy, pz - cz
    # local = Rᵀ (A − c); R column-major at 16: R[r, k] = prim[16 + 3k + r]
    sq = 0.0
    inside_max = -np.inf
    axis = 0
    o0 = o1 = o2 = 0.0
    l_axis = 0.0
    for k in range(3):
        loc = prim[16 + 3 * k] * dx + prim[17 + 3 * k] * dy + prim[18 + 3 * k] * dz
        q = abs(loc) - prim[13 + k]
        o = max(q, 0.0) * (1.0 if loc >= 0.0 else -1.0)
        sq += o * o
        if k == 0:
            o0 = o
        elif k == 1:
            o1 = o
        else:
            o2 = o
        if q > inside_max:
            inside_max, axis, l_axis = q, k, loc
    if sq > 0.0:
        dist = np.sqrt(sq)
        o0, o1, o2 = o0 / dist, o1 / dist, o2 / dist
    else:
        dist = inside_max
        s = 1.0 if l_axis >= 0.0 else -1.0
        o0 = s if axis == 0 else 0.0
        o1 = s if axis == 1 else 0.0
        o2 = s if axis == 2 else 0.0
    nx = prim[16] * o0 + prim[19] * o1 + prim[22] * o2
    ny = prim[17] * o0 + prim[20] * o1 + prim[23] * o2
    nz = prim[18] * o0 + prim[21] * o1 + prim[24] * o2
    return dist, nx, ny, nz, px - dist * nx, py - dist * ny, pz - dist * nz


@njit(cache=True)
def capsule_distance(prim, cx, cy, cz, px, py, pz):
    """The row primitive of a capsule: the nearest point of the segment c ± h·axis, then a ball."""
    along = (px - cx) * prim[10] + (py - cy) * prim[11] + (pz - cz) * prim[12]
    along = min(max(along, -prim[9]), prim[9])
    sx, sy, sz = cx + along * prim[10], cy + along * prim[11], cz + along * prim[12]
    return ball_distance(prim[8], sx, sy, sz, px, py, pz)


class Box(TranslatingShape, kind="box"):
    """A solid box of half extents e, orientation R and centre c(t) = c + v t.

    Args:
        center: c, shape (3,), in [m].
        half_extents: e, shape (3,), positive, in [m] (the box is 2e wide).
        rotation: R, box frame to world, shape (3, 3); identity by default.
        velocity: v, shape (3,), in [m/s].
        margin: Distance added to d for this obstacle [m] (:func:`~rnnctl.obstacles.noise_margin`).
    """

    def __init__(self, center, half_extents, rotation=None, velocity=None, margin: float = 0.0):
        self._init_motion(center, velocity, "box", margin)
        e = as_vector(half_extents, 3, "box half_extents")
        if not np.all(e > 0):
            raise InvalidInput(f"box half_extents must be positive [m], got {e.tolist()!r}")
        self.half_extents = e
        self.rotation = np.eye(3) if rotation is None else rotation_matrix(rotation, "box rotation")
        row = primitive(BOX_CODE, self.center, self.velocity, self.margin)
        row[13:16] = e
        row[16:25] = self.rotation.reshape(-1, order="F")
        self._prims = row[None]

    @classmethod
    def from_table(cls, r) -> Box:
        """``center``, ``half_extents`` (3 positive [m]), ``rotation?`` (3 rows), ``velocity?``,
        ``margin?``."""
        center = r.vector("center", REQUIRED, 3)
        half = r.vector("half_extents", REQUIRED, 3, "m")
        if not np.all(half > 0):
            raise r.error("half_extents", f"expected 3 positive numbers [m], got {half.tolist()!r}")
        return cls(center, half, reading.rotation(r), reading.velocity(r), reading.margin(r))

    def fields(self) -> dict:
        out = {**self.motion_fields(), "half_extents": self.half_extents.tolist()}
        if not np.array_equal(self.rotation, np.eye(3)):
            out["rotation"] = self.rotation.tolist()
        return out

    def primitives(self) -> np.ndarray:
        return self._prims

    @property
    def frame_rotation(self) -> np.ndarray:
        return self.rotation

    def surface(self, offset: float, view=None) -> Mesh:
        box = box_mesh(self.half_extents)
        return box if offset <= 0 else offset_hull(box.vertices, offset)

    def coal_geometries(self) -> list:
        import coal

        return [coal.Box(*(2.0 * self.half_extents))]

    def __repr__(self) -> str:
        return f"Box(center={self.center.tolist()}, half_extents={self.half_extents.tolist()})"


class Capsule(TranslatingShape, kind="capsule"):
    """A capsule: the points within R of the segment c ± (L/2)·axis, centre c(t) = c + v t.

    Args:
        center: c, middle of the segment, shape (3,), in [m].
        radius: R in [m], positive.
        length: L, length of the segment in [m], ≥ 0 (0 is a sphere).
        axis: Direction of the segment, normalised here.
        velocity: v, shape (3,), in [m/s].
        margin: Distance added to d for this obstacle [m] (:func:`~rnnctl.obstacles.noise_margin`).
    """

    def __init__(
        self, center, radius: float, length: float, axis=DEFAULT_AXIS, velocity=None, margin: float = 0.0
    ):
        self._init_motion(center, velocity, "capsule", margin)
        self.radius = positive(radius, "capsule radius")
        if (
            isinstance(length, bool)
            or not isinstance(length, (int, float, np.number))
            or not (np.isfinite(length) and length >= 0)
        ):
            raise InvalidInput(f"capsule length must be a number >= 0 [m], got {length!r}")
        self.length = float(length)
        self.axis = unit_axis(axis, "capsule axis")
        row = primitive(CAPSULE_CODE, self.center, self.velocity, self.margin)
        row[8], row[9], row[10:13] = self.radius, 0.5 * self.length, self.axis
        self._prims = row[None]

    @classmethod
    def from_table(cls, r) -> Capsule:
        """``center``, ``radius``, ``length`` (of the segment, >= 0), ``axis?``, ``velocity?``,
        ``margin?``."""
        center = r.vector("center", REQUIRED, 3)
        radius = r.number("radius", REQUIRED, "m", positive=True)
        length = r.number("length", REQUIRED, "m", nonnegative=True)
        return cls(
            center, radius, length, reading.axis(r, DEFAULT_AXIS), reading.velocity(r), reading.margin(r)
        )

    def fields(self) -> dict:
        return {
            **self.motion_fields(),
            "radius": self.radius,
            "length": self.length,
            "axis": self.axis.tolist(),
        }

    def primitives(self) -> np.ndarray:
        return self._prims

    @property
    def frame_rotation(self) -> np.ndarray:
        return align_z(self.axis)

    def surface(self, offset: float, view=None) -> Mesh:
        return lathe_mesh(capsule_profile(self.radius + offset, 0.5 * self.length), 48)

    def coal_geometries(self) -> list:
        import coal

        return [coal.Capsule(self.radius, self.length)]

    def __repr__(self) -> str:
        return f"Capsule(center={self.center.tolist()}, radius={self.radius}, length={self.length})"
