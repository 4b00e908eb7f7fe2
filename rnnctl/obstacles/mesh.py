r"""A convex mesh obstacle (3-D): distance, normal and witness point from coal, each tick.

The obstacle is the convex hull of the given vertices (or of an STL/OBJ file's vertices,
loaded by coal), built by ``coal.Convex.convexHull``. Its rows are EXTERNAL primitives
(:mod:`rnnctl.obstacles.proximity`): each tick, before the compiled assembly,
:meth:`ConvexMesh.external_geometry` asks ``coal.distance`` for the signed distance from
every critical point A_i (a point: ``coal.Sphere(0)``) to the hull at its pose (R, c(t)).
coal's normal points from the first object (the hull) to the second (A_i): the gradient
of the signed distance, inside the hull as well (checked against the compiled box).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rnnctl.exceptions import InvalidObstacle, ObstacleFileError, RnnctlError
from rnnctl.obstacles import reading
from rnnctl.obstacles.box import rotation_matrix
from rnnctl.obstacles.obstacle import TranslatingShape, positive
from rnnctl.obstacles.primitive import EXTERNAL, primitive
from rnnctl.obstacles.surfaces import Mesh, hull_mesh, offset_hull

#: coal's GJK tolerance for the distances to a mesh.
GJK_TOLERANCE = 1e-9
#: Mesh files coal's loader reads (by extension).
MESH_SUFFIXES = (".stl", ".obj", ".dae", ".ply")


def load_vertices(path, scale: float = 1.0) -> np.ndarray:
    """The vertices of a mesh file (STL, OBJ, …), scaled, shape (V, 3) [m].

    Raises:
        ObstacleFileError: The file is missing, of an unknown type, or coal cannot read it.
    """
    import coal

    path = Path(path)
    if not path.is_file():
        raise ObstacleFileError(path, "no such mesh file")
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise ObstacleFileError(path, f"expected a mesh file ({', '.join(MESH_SUFFIXES)})")
    try:
        bvh = coal.MeshLoader().load(str(path), np.full(3, float(scale)))
        vertices = np.array(bvh.vertices(), dtype=float)
    except Exception as exc:  # coal raises a bare RuntimeError/ValueError from assimp
        raise ObstacleFileError(path, f"coal cannot read it as a mesh: {exc}") from exc
    if vertices.ndim != 2 or vertices.shape[0] < 4:
        raise ObstacleFileError(path, f"a mesh needs at least 4 vertices, got {vertices.shape[0]}")
    return vertices


class ConvexMesh(TranslatingShape, kind="mesh"):
    """The convex hull of a mesh, at pose (R, c(t) = c + v t).

    Args:
        vertices: Vertices in the mesh's frame, shape (V, 3) [m], V >= 4 and not coplanar.
        center: c, where the mesh frame's origin is, shape (3,) [m].
        rotation: R, mesh frame to world, (3, 3); identity by default.
        velocity: v, shape (3,), in [m/s].
        margin: Distance added to d for this obstacle [m] (:func:`~rnnctl.obstacles.noise_margin`).

    Raises:
        InvalidObstacle: Bad vertices (shape, non-finite, or a flat hull).
    """

    external = True

    def __init__(self, vertices, center=(0.0, 0.0, 0.0), rotation=None, velocity=None, margin: float = 0.0):
        import coal

        self._init_motion(center, velocity, "mesh", margin)
        try:
            v = np.asarray(vertices, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InvalidObstacle(
                f"mesh vertices must be a (V, 3) array of numbers, got {vertices!r}"
            ) from exc
        if v.ndim != 2 or v.shape[1] != 3 or v.shape[0] < 4 or not np.all(np.isfinite(v)):
            want = "a (V, 3) array of finite numbers, V >= 4"
            raise InvalidObstacle(f"mesh vertices must be {want}, got shape {v.shape}")
        centred = v - v.mean(axis=0)
        if np.linalg.svd(centred, compute_uv=False)[-1] < 1e-9 * max(1.0, np.abs(centred).max()):
            raise InvalidObstacle("mesh vertices are coplanar: their convex hull has no volume")
        self.vertices = v
        self.rotation = np.eye(3) if rotation is None else rotation_matrix(rotation, "mesh rotation")
        points = coal.StdVec_Vec3s()
        for p in v:
            points.append(p)
        self.hull = coal.Convex.convexHull(points, False, "")
        row = primitive(EXTERNAL, self.center, self.velocity, self.margin)
        row[16:25] = self.rotation.reshape(-1, order="F")
        self._prims = row[None]
        self._point = coal.Sphere(0.0)
        self._request, self._result = coal.DistanceRequest(), coal.DistanceResult()
        # GJK's default tolerance (1e-6) leaves errors up to 1e-4 m in distance and normal
        # outside a box; 1e-9 gives 1e-14 at the same cost (DEVELOPERS.md, coal distances).
        self._request.gjk_tolerance = GJK_TOLERANCE
        self._pose, self._at = coal.Transform3s(), coal.Transform3s()

    @classmethod
    def from_file(cls, path, scale: float = 1.0, **keywords) -> ConvexMesh:
        """The convex hull of a mesh file's vertices (:func:`load_vertices`); keywords as the class."""
        return cls(load_vertices(path, positive(scale, "mesh scale")), **keywords)

    @classmethod
    def from_table(cls, r) -> ConvexMesh:
        """``vertices`` (rows of 3 numbers) or ``file`` (a mesh file beside the scenario, ``scale?``),
        ``center?``, ``rotation?``, ``velocity?``, ``margin?``."""
        pose = {
            "center": r.vector("center", None, 3),
            "rotation": reading.rotation(r),
            "velocity": reading.velocity(r),
            "margin": reading.margin(r),
        }
        pose = {k: v for k, v in pose.items() if v is not None}  # absent: the class's default
        if reading.one_of(r, "vertices") == "file":
            path = reading.file(r)
            try:
                scale = r.number("scale", None, positive=True)
                vertices = load_vertices(path, *(() if scale is None else (scale,)))
            except RnnctlError as exc:
                raise r.error("file", str(exc)) from exc
            key = "file"
        else:
            vertices, key = r.matrix("vertices", (3,), "vertices"), "vertices"
        try:
            return cls(vertices, **pose)
        except RnnctlError as exc:
            raise r.error(key, str(exc)) from exc

    def fields(self) -> dict:
        """The vertices inline (a mesh read from a file is written as its vertices)."""
        out = {"vertices": self.vertices.tolist(), **self.motion_fields()}
        if not np.array_equal(self.rotation, np.eye(3)):
            out["rotation"] = self.rotation.tolist()
        return out

    def primitives(self) -> np.ndarray:
        return self._prims

    @property
    def frame_rotation(self) -> np.ndarray:
        return self.rotation

    def surface(self, offset: float, view=None) -> Mesh:
        return hull_mesh(self.vertices) if offset <= 0 else offset_hull(self.vertices, offset)

    def external_geometry(self, prims, points, radii, t, out) -> None:
        """coal's signed distance, normal and witness from each A_i to the hull (see the module)."""
        import coal

        prim = prims[0]
        pose, at, res, req, point = self._pose, self._at, self._result, self._request, self._point
        pose.setRotation(prim[16:25].reshape(3, 3, order="F"))
        pose.setTranslation(prim[1:4] + prim[4:7] * (t - prim[7]))
        for i in range(points.shape[0]):
            at.setTranslation(points[i])
            res.clear()
            dist = coal.distance(self.hull, pose, point, at, req, res)
            out[i, 0, 0] = dist
            out[i, 0, 1:4] = res.normal
            out[i, 0, 4:7] = res.getNearestPoint1()
            out[i, 0, 7:10] = prim[4:7]

    def coal_geometries(self) -> list:
        return [self.hull]

    def __repr__(self) -> str:
        return f"ConvexMesh({self.vertices.shape[0]} vertices, center={self.center.tolist()})"
