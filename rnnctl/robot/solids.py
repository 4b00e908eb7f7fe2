r"""A robot's collision geometry, link by link, as solids: signed distance and surface.

A :class:`LinkSolid` is the collision geometry of one URDF link (every Pinocchio geometry
object whose parent frame is that link's BODY frame), placed in the link frame. It answers
two questions, for :mod:`rnnctl.robot.spheres` (which builds spheres on it) and
:mod:`rnnctl.robot.overhang` (which measures them):

- :meth:`LinkSolid.signed_distance`: the signed distance of points to the solid, < 0
  inside. The solid is the union of the link's objects, so the value is the minimum over
  them: exact outside (the distance to a union is the least distance), and inside a lower
  bound of the depth (a ball of radius −sd around the point lies in one object, hence in
  the union). Meshes: libigl's exact point-to-triangle distance (an AABB tree) with the
  sign of the generalised winding number (fast winding number), |w| ≥ ½ inside, which is
  robust to the holes, double shells and flipped normals of robot meshes. Boxes, spheres,
  cylinders, capsules and cones: closed forms. Ellipsoids and convex shapes: coal's GJK/EPA
  distance from the point.
- :meth:`LinkSolid.surface`: a triangle mesh whose surface lies within ``margin`` of the
  solid's surface and which *encloses* it (meshes and boxes exactly, curved primitives by
  the circumscribing polyhedra of :mod:`rnnctl.robot.tessellation`), cut to small
  triangles. A ball holding a triangle's three vertices with ``margin`` to spare holds the
  part of the true surface that the triangle stands for.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import coal
import igl
import numpy as np
import pinocchio as pin

from rnnctl.exceptions import RobotModelError
from rnnctl.robot.robot import body_frame
from rnnctl.robot.tessellation import bisect, enclosure_error, segments_for, triangles

#: A point counts as inside a mesh when the magnitude of its winding number is at least this.
WINDING_INSIDE = 0.5


def swept_radius(geometry: coal.CollisionGeometry) -> float:
    """Coal's swept-sphere radius of a shape (its inflation) [m], 0 if it has none."""
    get = getattr(geometry, "getSweptSphereRadius", None)
    return float(get()) if get is not None else 0.0


def _box_sd(p: np.ndarray, half: np.ndarray) -> np.ndarray:
    q = np.abs(p) - half
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
    return outside + np.minimum(q.max(axis=1), 0.0)


def _segment_2d_sd(rho: np.ndarray, z: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Signed distance in the meridian plane to a convex polygon (counter-clockwise vertices)."""
    p = np.stack([rho, z], axis=1)
    best = np.full(len(p), np.inf)
    inside = np.ones(len(p), dtype=bool)
    for a, b in zip(polygon, np.roll(polygon, -1, axis=0), strict=True):
        e = b - a
        w = p - a
        t = np.clip((w @ e) / (e @ e), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(w - t[:, None] * e, axis=1))
        inside &= e[0] * w[:, 1] - e[1] * w[:, 0] >= 0.0
    return np.where(inside, -best, best)


def primitive_signed_distance(geometry: coal.CollisionGeometry, p: np.ndarray) -> np.ndarray | None:
    """Closed-form signed distance of points ``p`` (N, 3) in the shape's frame, or None.

    Boxes, spheres, cylinders, capsules and cones (coal's conventions: axis z, centred,
    the cone's base at z = −halfLength); None for other shapes.
    """
    g = geometry
    if isinstance(g, coal.Box):
        return _box_sd(p, np.asarray(g.halfSide, dtype=float))
    if isinstance(g, coal.Sphere):
        return np.linalg.norm(p, axis=1) - g.radius
    if isinstance(g, coal.Capsule):
        z = np.clip(p[:, 2], -g.halfLength, g.halfLength)
        return np.linalg.norm(p - np.stack([0 * z, 0 * z, z], axis=1), axis=1) - g.radius
    rho = np.hypot(p[:, 0], p[:, 1])
    if isinstance(g, coal.Cylinder):
        r, h = g.radius, g.halfLength
        return _segment_2d_sd(rho, p[:, 2], np.array([[-r, -h], [r, -h], [r, h], [-r, h]]))
    if isinstance(g, coal.Cone):
        r, h = g.radius, g.halfLength
        return _segment_2d_sd(rho, p[:, 2], np.array([[-r, -h], [r, -h], [0.0, h]]))
    return None


def _coal_signed_distance(geometry: coal.CollisionGeometry, p: np.ndarray) -> np.ndarray:
    point = coal.Sphere(0.0)
    request, result = coal.DistanceRequest(), coal.DistanceResult()
    request.gjk_tolerance = 1e-9  # DEVELOPERS.md: the default 1e-6 is off by up to 1e-4 m
    identity = coal.Transform3s()
    out = np.empty(len(p))
    for i, x in enumerate(p):
        result.clear()
        out[i] = coal.distance(point, coal.Transform3s(np.eye(3), x), geometry, identity, request, result)
    return out


class Part:
    """One collision object of a link, placed in the link frame.

    Args:
        name: The geometry object's name.
        geometry: Its coal geometry (meshes already scaled by Pinocchio's URDF loader).
        placement: Pose of the geometry in the link frame.
        tolerance: Largest distance between a curved primitive and its enclosing polyhedron [m].
    """

    def __init__(
        self, name: str, geometry: coal.CollisionGeometry, placement: pin.SE3, tolerance: float = 5e-4
    ):
        self.name, self.geometry, self.placement = name, geometry, placement
        self.swept = swept_radius(geometry)
        self.is_mesh = isinstance(geometry, coal.BVHModelBase)
        segments = segments_for(geometry, tolerance)
        v, t = triangles(geometry, segments)
        self.local_vertices, self.triangles = np.ascontiguousarray(v), np.ascontiguousarray(t, dtype=np.int64)
        self.vertices = np.ascontiguousarray(v @ placement.rotation.T + placement.translation)
        #: How far the enclosing mesh's surface may lie from the true surface [m].
        self.margin = enclosure_error(geometry, segments) + self.swept
        self._tree: igl.AABB | None = None

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """Signed distance [m] of ``points`` (N, 3) in the link frame, < 0 inside."""
        if self.is_mesh:
            if self._tree is None:
                self._tree = igl.AABB()
                self._tree.init(self.vertices, self.triangles)
            p = np.ascontiguousarray(points, dtype=float)
            sq = self._tree.squared_distance(self.vertices, self.triangles, p)[0]
            winding = igl.fast_winding_number(self.vertices, self.triangles, p)
            d = np.sqrt(np.maximum(sq, 0.0))
            return np.where(np.abs(winding) >= WINDING_INSIDE, -d, d) - self.swept
        local = (np.asarray(points, dtype=float) - self.placement.translation) @ self.placement.rotation
        sd = primitive_signed_distance(self.geometry, local)
        if sd is None:
            sd = _coal_signed_distance(self.geometry, local)
        return sd - self.swept


class Surface(NamedTuple):
    """A link's enclosing triangle mesh, cut small, in the link frame.

    Attributes:
        vertices: Shape (V, 3) [m].
        triangles: Vertex indices, shape (T, 3); no vertex is shared between parts.
        margin: Per vertex, how far the true surface may lie beyond this one [m], shape (V,).
        area: Area of each triangle [m²], shape (T,).
    """

    vertices: np.ndarray
    triangles: np.ndarray
    margin: np.ndarray
    area: np.ndarray


class LinkSolid:
    """The collision geometry of one URDF link, in the link frame.

    Attributes:
        link: The link's name (its BODY frame).
        frame: Id of that frame in the Pinocchio model.
        joint: Its parent joint (0: fixed to the base).
        parts: Its collision objects.
    """

    def __init__(self, link: str, frame: int, joint: int, parts: Sequence[Part]):
        self.link, self.frame, self.joint, self.parts = link, frame, joint, tuple(parts)

    @property
    def fixed(self) -> bool:
        """Whether the link is fixed to the base (parent joint 0): no joint moves it."""
        return self.joint == 0

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """Signed distance [m] of ``points`` (N, 3) to the union of the parts, < 0 inside."""
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        out = np.full(len(points), np.inf)
        for part in self.parts:
            out = np.minimum(out, part.signed_distance(points))
        return out

    def surface(self, step: float) -> Surface:
        """The enclosing meshes of the parts, triangles cut to edges of at most ``step`` [m]."""
        vs, ts, ms, offset = [], [], [], 0
        for part in self.parts:
            v, t = bisect(part.vertices, part.triangles, step)
            used = np.zeros(len(v), dtype=bool)
            used[t.ravel()] = True
            remap = np.cumsum(used) - 1  # drop vertices no triangle uses (coal keeps a few)
            vs.append(v[used])
            ts.append(remap[t] + offset)
            ms.append(np.full(int(used.sum()), part.margin))
            offset += int(used.sum())
        vertices, tris = np.concatenate(vs), np.concatenate(ts)
        a, b, c = (vertices[tris[:, k]] for k in range(3))
        area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
        return Surface(vertices, tris, np.concatenate(ms), area)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned bounds of the enclosing meshes in the link frame [m], (lo (3,), hi (3,))."""
        v = np.concatenate([p.vertices for p in self.parts])
        return v.min(axis=0), v.max(axis=0)


def link_solids(
    model: pin.Model, geometry_model: pin.GeometryModel, tolerance: float = 5e-4
) -> list[LinkSolid]:
    """The link solids of a collision model, in the order of the links' frames.

    Args:
        model: The kinematic model.
        geometry_model: Its collision geometry.
        tolerance: Largest gap between a curved primitive and its polyhedron [m] (:class:`Part`).
    """
    parts: dict[int, list[Part]] = {}
    for go in geometry_model.geometryObjects:
        fid = body_frame(model, go.parentFrame) if go.parentFrame < len(model.frames) else -1
        if fid < 0 or model.frames[fid].parentJoint != go.parentJoint:
            # a geometry built without its frame: the joint's first body frame stands for it
            bodies = [
                i
                for i, f in enumerate(model.frames)
                if f.parentJoint == go.parentJoint and f.type == pin.FrameType.BODY
            ]
            if not bodies:
                raise RobotModelError(
                    f"geometry {go.name!r}: no body frame on its joint {model.names[go.parentJoint]!r}"
                )
            fid = bodies[0]
        frame = model.frames[fid]
        placement = frame.placement.actInv(go.placement)
        parts.setdefault(fid, []).append(Part(go.name, go.geometry, placement, tolerance))
    return [
        LinkSolid(model.frames[f].name, f, model.frames[f].parentJoint, p) for f, p in sorted(parts.items())
    ]


def fibonacci_sphere(n: int) -> np.ndarray:
    """``n`` nearly uniform unit vectors (the Fibonacci lattice), shape (n, 3)."""
    k = np.arange(n) + 0.5
    z = 1.0 - 2.0 * k / n
    a = math.pi * (1.0 + math.sqrt(5.0)) * k
    s = np.sqrt(1.0 - z * z)
    return np.stack([s * np.cos(a), s * np.sin(a), z], axis=1)
