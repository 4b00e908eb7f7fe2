r"""Collision geometry as triangles: coal meshes as they are, primitives by enclosing polyhedra.

Covering a surface by spheres is exact triangle by triangle: a sphere is convex, so it
contains a triangle exactly when it contains its three vertices. :func:`triangles` returns,
for any coal geometry that rnnctl can cover, a triangle mesh (vertices, triangles) that
*contains* it:

- meshes (``coal.BVHModel*``): their own vertices and triangles (Pinocchio's URDF loader
  has already applied ``meshScale`` to them; coal's distances use them as they are);
- boxes: their 12 triangles (exact);
- cylinders, cones, capsules, spheres, ellipsoids: polyhedra with their vertices pushed
  outwards by 1/cos(π/n) per angular direction, so that each polygon circumscribes its
  circle (a few tenths of a millimetre for the radii of robot links);
- convex shapes (``coal.ConvexBase``): the triangles of their hull.

:func:`bisect` cuts triangles across their longest edges until no edge is longer than
``step``, so that small balls can hold whole triangles; :func:`enclosure_error` says how far
a curved primitive's true surface may lie inside its polyhedron.
"""

from __future__ import annotations

import math

import coal
import numpy as np

from rnnctl.exceptions import RobotModelError

#: Angular segments of the polyhedra that enclose curved primitives.
SEGMENTS = 24


def mesh_vertices(geometry: coal.BVHModelBase) -> np.ndarray:
    """Vertices of a coal mesh in its own frame, shape (V, 3) [m] (meshScale already applied)."""
    return np.array(geometry.vertices(), dtype=float).reshape(-1, 3)


def _indices(get, count: int) -> np.ndarray:
    tris = (get(i) for i in range(count))
    return np.array([(t[0], t[1], t[2]) for t in tris], dtype=np.int64).reshape(-1, 3)


def _circle(radius: float, z: float, n: int) -> np.ndarray:
    a = 2 * math.pi * np.arange(n) / n
    r = radius / math.cos(math.pi / n)  # the polygon circumscribes the circle
    return np.stack([r * np.cos(a), r * np.sin(a), np.full(n, z)], axis=1)


def _band(first: int, second: int, n: int) -> list[tuple[int, int, int]]:
    """Triangles between two rings of n vertices starting at ``first`` and ``second``."""
    out = []
    for k in range(n):
        k1 = (k + 1) % n
        out += [(first + k, first + k1, second + k), (first + k1, second + k1, second + k)]
    return out


def _fan(centre: int, ring: int, n: int) -> list[tuple[int, int, int]]:
    return [(centre, ring + k, ring + (k + 1) % n) for k in range(n)]


def _lathe(profile: list[tuple[float, float]], n: int) -> tuple[np.ndarray, np.ndarray]:
    """A closed surface of revolution about z through (radius, z) profile points, n segments.

    Profile points of radius 0 are poles; the others become rings (circumscribing polygons).
    """
    vertices, rings, tris = [], [], []
    for radius, z in profile:
        start = sum(len(v) for v in vertices)
        if radius == 0.0:
            vertices.append(np.array([[0.0, 0.0, z]]))
        else:
            vertices.append(_circle(radius, z, n))
        rings.append((start, radius == 0.0))
    for (a, a_pole), (b, b_pole) in zip(rings, rings[1:], strict=False):
        if a_pole and b_pole:
            continue
        tris += _fan(a, b, n) if a_pole else _fan(b, a, n) if b_pole else _band(a, b, n)
    return np.concatenate(vertices), np.array(tris, dtype=np.int64)


def _sphere_profile(radius: float, z0: float = 0.0, z1: float = 0.0, steps: int = SEGMENTS // 2):
    """(radius, z) profile of a sphere, or of a capsule whose hemispheres are centred at z0 < z1.

    Latitudes every π/steps on a circle of radius r/cos(π/2steps): the meridian polygon
    circumscribes the meridian circle. From the top pole down to the bottom pole.
    """
    scale = radius / math.cos(math.pi / (2 * steps))
    theta = math.pi * np.arange(steps + 1) / steps
    centre = np.where(theta <= math.pi / 2, z1, z0)
    profile = [
        (float(scale * math.sin(a)), float(c + scale * math.cos(a)))
        for a, c in zip(theta, centre, strict=True)
    ]
    profile[0], profile[-1] = (0.0, z1 + scale), (0.0, z0 - scale)
    if z1 > z0:  # the equator twice: the cylinder between the hemispheres
        profile.insert(steps // 2 + 1, (scale, z0))
    return profile


def triangles(geometry: coal.CollisionGeometry, segments: int = SEGMENTS) -> tuple[np.ndarray, np.ndarray]:
    """A triangle mesh that contains ``geometry``, in its own frame: (vertices (V, 3) [m], triangles (T, 3)).

    Curved primitives get ``segments`` angular segments (an even number ≥ 8) and
    ``segments / 2`` latitudes.

    Raises:
        RobotModelError: A geometry with no finite surface (plane, half-space, octree) or of an
            unknown kind.
    """
    g = geometry
    if isinstance(g, coal.BVHModelBase):
        return mesh_vertices(g), _indices(g.tri_indices, g.num_tris)
    if isinstance(g, coal.Box):
        h = np.asarray(g.halfSide, dtype=float)
        corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float) * h
        faces = [(0, 1, 3), (0, 3, 2), (4, 6, 7), (4, 7, 5), (0, 4, 5), (0, 5, 1)]
        faces += [(2, 3, 7), (2, 7, 6), (0, 2, 6), (0, 6, 4), (1, 5, 7), (1, 7, 3)]
        return corners, np.array(faces, dtype=np.int64)
    if isinstance(g, coal.Cylinder):
        r, h = g.radius, g.halfLength
        return _lathe([(0.0, -h), (r, -h), (r, h), (0.0, h)], segments)
    if isinstance(g, coal.Cone):
        r, h = g.radius, g.halfLength
        return _lathe([(0.0, -h), (r, -h), (0.0, h)], segments)
    steps = segments // 2
    if isinstance(g, coal.Capsule):
        return _lathe(_sphere_profile(g.radius, -g.halfLength, g.halfLength, steps), segments)
    if isinstance(g, coal.Sphere):
        return _lathe(_sphere_profile(g.radius, steps=steps), segments)
    if isinstance(g, coal.Ellipsoid):
        v, t = _lathe(_sphere_profile(1.0, steps=steps), segments)
        return v * np.asarray(g.radii, dtype=float), t  # an affine image still encloses
    if isinstance(g, coal.ConvexBase) and hasattr(g, "polygons"):
        return np.array(g.points(), dtype=float).reshape(-1, 3), _indices(g.polygons, g.num_polygons)
    raise RobotModelError(
        f"cannot cover a {type(g).__name__} collision geometry with spheres "
        "(supported: meshes, box, cylinder, cone, capsule, sphere, ellipsoid, convex)"
    )


def enclosure_error(geometry: coal.CollisionGeometry, segments: int = SEGMENTS) -> float:
    """How far the true surface of ``geometry`` may lie inside the mesh :func:`triangles` gives [m].

    Every point of the true surface is within this distance of the enclosing mesh's surface
    (the mesh lies between the true surface and the sphere or cylinder through its
    farthest vertices): 0 for meshes, boxes and convex shapes, r·(1/cos(π/n) − 1) for
    cylinders and cones, r·(1/(cos(π/n)·cos(π/2s)) − 1) for spheres, capsules and
    ellipsoids (r their largest radius, n = ``segments``, s = n/2 latitudes).
    """
    g = geometry
    ring = 1.0 / math.cos(math.pi / segments)
    meridian = 1.0 / math.cos(math.pi / (2 * (segments // 2)))
    if isinstance(g, (coal.Cylinder, coal.Cone)):
        return g.radius * (ring - 1.0)
    if isinstance(g, (coal.Sphere, coal.Capsule)):
        return g.radius * (ring * meridian - 1.0)
    if isinstance(g, coal.Ellipsoid):
        return float(np.max(g.radii)) * (ring * meridian - 1.0)
    return 0.0


def segments_for(geometry: coal.CollisionGeometry, tolerance: float) -> int:
    """The fewest segments (≥ SEGMENTS, a multiple of 8) with :func:`enclosure_error` ≤ ``tolerance`` [m]."""
    n = SEGMENTS
    while enclosure_error(geometry, n) > tolerance and n < 1024:
        n += 8
    return n


def bisect(vertices: np.ndarray, tris: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Halve every triangle across its longest edge until no edge exceeds ``step``.

    A sliver is cut into about as many triangles as its area needs (uniform subdivision
    would cut it into n² slivers). Midpoints are shared by the triangles on both sides of an
    edge cut in the same pass; the result may have hanging vertices, which covering does
    not mind: the triangles still tile the same surface, with the same orientation.

    Returns:
        (vertices (V', 3), triangles (T', 3)); the original vertices come first.
    """
    allv, tris = np.asarray(vertices, dtype=float), np.asarray(tris, dtype=np.int64)
    out_t = [tris[:0]]
    while len(tris):
        edges = np.stack([allv[tris[:, (k + 1) % 3]] - allv[tris[:, k]] for k in range(3)], axis=1)
        length = np.linalg.norm(edges, axis=2)
        longest = np.argmax(length, axis=1)
        split = length[np.arange(len(tris)), longest] > step
        out_t.append(tris[~split])
        tris, longest = tris[split], longest[split]
        if not len(tris):
            break
        rows = np.arange(len(tris))[:, None]
        pqr = tris[rows, (longest[:, None] + np.arange(3)) % 3]  # (p, q) the longest edge
        unique, inverse = np.unique(np.sort(pqr[:, :2], axis=1), axis=0, return_inverse=True)
        mid = len(allv) + inverse.reshape(-1)
        allv = np.concatenate([allv, 0.5 * (allv[unique[:, 0]] + allv[unique[:, 1]])])
        p, q, r = pqr[:, 0], pqr[:, 1], pqr[:, 2]
        tris = np.concatenate([np.stack([p, mid, r], axis=1), np.stack([mid, q, r], axis=1)])
    return allv, np.concatenate(out_t)
