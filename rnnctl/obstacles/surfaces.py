"""What an obstacle kind draws: its body and its keep-out surface, as shapes the viewers render.

Each kind describes itself in its own frame (origin at its reference point, axes turned by
:attr:`~rnnctl.obstacles.Obstacle.frame_rotation`) with three drawing primitives, whatever
the kind: a :class:`Ball`, a polygon :class:`Mesh`, and in a plane an :class:`Outline` (a
circle or a convex polygon). The figures, the animation and the browser replay
(:mod:`rnnctl.viz`) render those primitives and know no obstacle kind.

The keep-out surface of an obstacle is the set of points at distance d from it: a sphere of
radius d around a point, of radius R + d around a ball, and around a solid cylinder (radius R,
height H) a surface of revolution: the side at radius R + d, flat caps of radius R at
H/2 + d, and quarter-torus rims of radius d between them. Surfaces of revolution are built by
:func:`lathe` from their profile.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: A view box (lower corner (3,), upper corner (3,)) [m], relative to the obstacle's reference
#: point and world-aligned: the part of an unbounded or very long obstacle worth drawing.
View = tuple[np.ndarray, np.ndarray]


@dataclass(frozen=True)
class Ball:
    """A ball of ``radius`` [m] centred on the reference point."""

    radius: float


@dataclass(frozen=True)
class Mesh:
    """A polygon mesh in the obstacle's frame.

    Attributes:
        vertices: (N, 3) [m].
        faces: (M, k) vertex indices of each convex polygon (k ≥ 3), outward winding.
        normals: (N, 3) unit normals per vertex for shading, or None (flat).
    """

    vertices: np.ndarray
    faces: np.ndarray
    normals: np.ndarray | None = None

    def triangles(self) -> np.ndarray:
        """The faces (convex polygons) split into triangles, fanned from their first vertex, (M', 3)."""
        f = np.asarray(self.faces)
        return np.vstack([f[:, [0, j, j + 1]] for j in range(1, f.shape[1] - 1)])


@dataclass(frozen=True)
class Outline:
    """A closed curve in a plane, in the obstacle's own frame: a circle or a convex polygon.

    Attributes:
        radius: Radius of a circle centred on the reference point [m], or None for a polygon.
        polygon: Vertices (k, 2) of a convex polygon around the reference point [m], or None.
    """

    radius: float | None = None
    polygon: np.ndarray | None = None


Surface = Ball | Mesh


def orthonormal_basis(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors e1, e2 such that (e1, e2, axis) is a right-handed orthonormal frame."""
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    helper = np.eye(3)[int(np.argmin(np.abs(axis)))]
    e1 = np.cross(helper, axis)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(axis, e1)


def align_z(axis: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) taking the z axis onto ``axis``."""
    e1, e2 = orthonormal_basis(axis)
    return np.column_stack([e1, e2, np.asarray(axis, float) / np.linalg.norm(axis)])


def cylinder_profile(radius: float, height: float, offset: float, arc: int = 8) -> np.ndarray:
    """Profile (r, h) of the surface at distance ``offset`` [m] from a solid cylinder, top to bottom.

    Args:
        radius: R [m]. height: H [m]. offset: d [m] (0: the cylinder itself).
        arc: Segments per quarter-circle rim.

    Returns:
        Points (r, h) of shape (k, 2), from the axis on the top cap to the axis on the bottom cap.
    """
    top, half = height / 2 + offset, height / 2
    if offset <= 0:
        return np.array([[0.0, half], [radius, half], [radius, -half], [0.0, -half]])
    phi = np.linspace(np.pi / 2, 0.0, arc + 1)
    rim_top = np.column_stack([radius + offset * np.cos(phi), half + offset * np.sin(phi)])
    rim_bottom = rim_top[::-1] * [1.0, -1.0]
    return np.vstack([[[0.0, top]], rim_top, rim_bottom, [[0.0, -top]]])


def capsule_profile(radius: float, half_length: float, arc: int = 12) -> np.ndarray:
    """Profile (r, h) of a capsule (the points within ``radius`` of the segment ±``half_length``
    along z), top to bottom: two half circles joined by the side."""
    phi = np.linspace(np.pi / 2, 0.0, arc + 1)
    top = np.column_stack([radius * np.cos(phi), half_length + radius * np.sin(phi)])
    return np.vstack([top, top[::-1] * [1.0, -1.0]])


def lathe(profile: np.ndarray, segments: int = 48) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Surface of revolution about the z axis of a profile (r, z).

    Each profile segment gets its own ring of vertices so that flat caps, side and rims
    are shaded with their own normals.

    Args:
        profile: Points (r, z), shape (k, 2), in order along the surface.
        segments: Number of steps around the axis.

    Returns:
        vertices (N, 3), faces (M, 3) as vertex indices (outward winding), normals (N, 3).
    """
    mesh = lathe_mesh(profile, segments)
    return mesh.vertices, mesh.triangles(), mesh.normals


def lathe_mesh(profile: np.ndarray, segments: int = 48) -> Mesh:
    """:func:`lathe` as a :class:`Mesh` of quadrilaterals (one ring of quads per profile segment)."""
    phi = np.linspace(0.0, 2 * np.pi, segments + 1)
    ring = np.column_stack([np.cos(phi), np.sin(phi)])
    vertices, normals, faces = [], [], []
    count = 0
    for (r0, z0), (r1, z1) in zip(profile[:-1], profile[1:], strict=True):
        dr, dz = r1 - r0, z1 - z0
        length = np.hypot(dr, dz)
        if length < 1e-12:
            continue
        n_r, n_z = -dz / length, dr / length  # outward for a profile running top to bottom
        for r, z in ((r0, z0), (r1, z1)):
            vertices.append(np.column_stack([r * ring, np.full(len(ring), z)]))
            normals.append(np.column_stack([n_r * ring, np.full(len(ring), n_z)]))
        k = len(ring)
        i = np.arange(segments)
        a, b, c, d = count + i, count + i + 1, count + k + i, count + k + i + 1
        faces.append(np.column_stack([a, c, d, b]))
        count += 2 * k
    return Mesh(np.vstack(vertices), np.vstack(faces), np.vstack(normals))


def sphere_directions(count: int = 200) -> np.ndarray:
    """``count`` unit vectors spread evenly over the sphere (a Fibonacci lattice), (count, 3)."""
    k = np.arange(count) + 0.5
    z = 1.0 - 2.0 * k / count
    phi = np.pi * (1.0 + 5.0**0.5) * k
    r = np.sqrt(1.0 - z * z)
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


def hull_mesh(points: np.ndarray) -> Mesh:
    """The convex hull of ``points`` (k, 3) as a triangle mesh (coal's ``Convex.convexHull``)."""
    import coal

    pts = coal.StdVec_Vec3s()
    for p in np.asarray(points, dtype=float):
        pts.append(p)
    hull = coal.Convex.convexHull(pts, True, "Qt")
    vertices = np.array(hull.points(), dtype=float)
    faces = np.array([[hull.polygons(i)[j] for j in range(3)] for i in range(hull.num_polygons)], dtype=int)
    centre = vertices.mean(axis=0)
    a, b, c = (vertices[faces[:, j]] for j in range(3))
    inward = np.einsum("ij,ij->i", np.cross(b - a, c - a), a - centre) < 0
    faces[inward] = faces[inward][:, ::-1]  # outward winding
    return Mesh(vertices, faces)


def offset_hull(vertices: np.ndarray, offset: float) -> Mesh:
    """The surface at distance ``offset`` [m] from the convex hull of ``vertices``, as a mesh:
    the hull of a ball of radius ``offset`` around every vertex (exact at its points)."""
    v = np.asarray(vertices, dtype=float)
    if offset <= 0:
        return hull_mesh(v)
    dirs = sphere_directions(96)
    return hull_mesh((v[:, None, :] + offset * dirs[None]).reshape(-1, 3))


def box_mesh(half_extents: np.ndarray) -> Mesh:
    """A box of ``half_extents`` (3,) [m] centred on the origin: 6 quadrilaterals."""
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
    faces = np.array(
        [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]], dtype=int
    )
    return Mesh(corners * np.asarray(half_extents, dtype=float), faces)


def convex_hull(points: np.ndarray) -> np.ndarray:
    """Vertices of the convex hull of 2-D ``points`` (k, 2), counter-clockwise (monotone chain)."""
    pts = sorted(map(tuple, np.round(np.asarray(points, float), 12)))
    if len(pts) <= 2:
        return np.array(pts)

    def turn(o, a, b) -> float:  # z of (a − o) × (b − o): > 0 for a left turn
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    def half(seq):
        out: list[tuple[float, float]] = []
        for p in seq:
            while len(out) >= 2 and turn(out[-2], out[-1], p) <= 0:
                out.pop()
            out.append(p)
        return out

    lower, upper = half(pts), half(reversed(pts))
    return np.array(lower[:-1] + upper[:-1])


def projected_outline(surface: Surface, rotation: np.ndarray, axes: tuple[int, int]) -> Outline:
    """The outline of a convex ``surface`` (own frame, turned by ``rotation``) seen along the
    third world axis: a circle for a ball, else the convex hull of the projected vertices."""
    if isinstance(surface, Ball):
        return Outline(surface.radius)
    world = surface.vertices @ np.asarray(rotation, dtype=float).T
    return Outline(polygon=convex_hull(world[:, list(axes)]))
