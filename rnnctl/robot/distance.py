"""The true clearance of a robot's collision geometry, to obstacles and to itself, by coal.

Critical points approximate the robot; this module measures the robot itself.
:class:`CollisionClearance` is built once per robot. Each call to
:meth:`CollisionClearance.distance` places the robot geometry at q
(``pinocchio.updateGeometryPlacements``) and the obstacle shapes where the caller says, then:

1. ``pinocchio.computeDistances`` (one C++ call) on a twin geometry model whose meshes are
   replaced by their convex hulls (qhull through coal, :func:`hull_twin`): a hull contains
   its mesh, so its distance is a lower bound; for primitives it is the distance;
2. pairs in increasing order of that bound until it exceeds the best distance found: a
   mesh's hull distance is its exact distance when the hull's witness point lies on the
   mesh (a convex part of the link faces the obstacle), which ``coal.collide`` of the mesh
   with a sphere of radius ``tolerance`` there shows; otherwise (a concavity faces the
   obstacle, or the shapes overlap) coal's distance to the mesh's triangles is computed.

Why: coal's mesh-to-shape distance costs 25 µs (200 triangles) to 10 ms (23,000) when the
shapes are apart, a hull distance ~2 µs and a collision test ~10 µs. With ``exact=False``
step 2 is skipped: the result is the hull distance, a lower bound (conservative for a
safety check), at a cost that does not grow with the meshes. Requests, results and
``ComputeDistance`` functors are reused; the twin model is rebuilt only when the obstacle
geometry objects change (not their placements). Distances are signed where coal signs them.

:class:`SelfClearance` measures the robot against itself, over the link pairs a
:class:`~rnnctl.robot.pairs.CollisionPairs` allows, signed (penetration depth < 0).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import coal
import numpy as np
import pinocchio as pin

from rnnctl.exceptions import InvalidInput, RobotModelError
from rnnctl.robot.robot import Robot


class Clearance(NamedTuple):
    """The closest robot geometry to the obstacles at one configuration.

    Attributes:
        distance: Minimum distance over robot geometry and obstacles [m].
        geometry: Name of the robot geometry object where it is reached.
        obstacle: Index of the obstacle shape (in the sequence given).
        robot_point: Witness point on the robot geometry, world frame, shape (3,) [m].
        obstacle_point: Witness point on the obstacle, world frame, shape (3,) [m].
        exact: True for coal's distance to the geometry itself; False for the lower bound
            given by the convex hull of a mesh (``CollisionClearance(exact=False)``).
    """

    distance: float
    geometry: str
    obstacle: int
    robot_point: np.ndarray
    obstacle_point: np.ndarray
    exact: bool = True


Shape = tuple[coal.CollisionGeometry, pin.SE3]


def hull_twin(go: pin.GeometryObject) -> pin.GeometryObject:
    """A copy of a geometry object whose mesh is replaced by its convex hull (qhull, through coal).

    Primitives (and convex shapes) are kept: they are their own hull. coal's distance
    between convex shapes is signed (GJK, then EPA inside), which between meshes it is not.
    ``buildConvexHull``, not ``buildConvexRepresentation``: the latter wraps the mesh's own
    vertices and triangles as a ``Convex`` without computing a hull, and GJK's hill-climbing
    support search on a concave mesh's graph stops at local maxima (two xArm 7 links 19.1 mm
    into each other read 13.7-18.9 mm with the warm start of earlier calls, and -1.9 mm or
    +26 mm with the arguments swapped; DEVELOPERS.md).
    """
    twin = go.copy()
    if isinstance(go.geometry, coal.BVHModelBase):
        hull = go.geometry.clone()
        hull.buildConvexHull(False, "Qt")
        twin.geometry = hull.convex
    return twin


class CollisionClearance:
    """Distance from a robot's collision geometry to obstacle shapes, every tick.

    Args:
        robot: A robot with a collision model.
        include_base: Whether geometry fixed to the world (the base) counts.
        tolerance: Accuracy of distances to meshes taken from their hulls [m].
        exact: False: return the hull lower bound, never coal's mesh distance (fast, conservative).

    Raises:
        RobotModelError: The robot has no collision geometry.
    """

    def __init__(self, robot: Robot, include_base: bool = True, tolerance: float = 1e-7, exact: bool = True):
        gm = robot.collision_model
        if gm is None or gm.ngeoms == 0:
            raise RobotModelError(f"{robot.name} has no collision geometry to measure clearance on")
        self.robot, self.exact = robot, exact
        self._model, self._data = robot.model, robot.model.createData()
        self._robot_geoms = [
            i for i, go in enumerate(gm.geometryObjects) if include_base or go.parentJoint != 0
        ]
        self._exact = [gm.geometryObjects[i].geometry for i in range(gm.ngeoms)]
        self._names = [go.name for go in gm.geometryObjects]
        self._hull_objects = [hull_twin(go) for go in gm.geometryObjects]
        self._is_mesh = [isinstance(g, coal.BVHModelBase) for g in self._exact]
        self._shapes: tuple[int, ...] = ()
        self._request, self._result = coal.DistanceRequest(), coal.DistanceResult()
        self._probe = coal.Sphere(tolerance)
        self._collision_request, self._collision_result = coal.CollisionRequest(), coal.CollisionResult()

    def _rebuild(self, geometries: Sequence[coal.CollisionGeometry]) -> None:
        gm = pin.GeometryModel()
        for go in self._hull_objects:
            gm.addGeometryObject(go)
        self._obstacle_ids = [
            gm.addGeometryObject(pin.GeometryObject(f"rnnctl_obstacle_{k}", 0, 0, pin.SE3.Identity(), g))
            for k, g in enumerate(geometries)
        ]
        self._pairs = [(i, k) for k in range(len(geometries)) for i in self._robot_geoms]
        for i, k in self._pairs:
            gm.addCollisionPair(pin.CollisionPair(i, self._obstacle_ids[k]))
        self._functors = [coal.ComputeDistance(self._exact[i], geometries[k]) for i, k in self._pairs]
        self._geom_model, self._geom_data = gm, pin.GeometryData(gm)
        for req in self._geom_data.distanceRequests:
            req.gjk_tolerance = 1e-9
        self._bounds = np.empty(len(self._pairs))
        # References into the geometry data's result vector (computeDistances fills it in
        # place): reading them is ~10x cheaper than indexing distanceResults every call.
        self._hull_results = [self._geom_data.distanceResults[p] for p in range(len(self._pairs))]
        self._shapes = tuple(id(g) for g in geometries)

    def distance(self, q: np.ndarray, shapes: Sequence[Shape]) -> Clearance:
        """The minimum distance between the robot at ``q`` and the obstacle shapes.

        Args:
            q: Configuration, shape (nq,).
            shapes: ``(coal geometry, pinocchio.SE3 placement in the world)`` per obstacle.

        Raises:
            InvalidInput: No shapes, or a shape that is not a (coal geometry, SE3) pair.
        """
        try:
            geometries = [g for g, _ in shapes]
            placements = [M for _, M in shapes]
        except (TypeError, ValueError) as exc:
            raise InvalidInput("shapes must be (coal geometry, pinocchio.SE3) pairs") from exc
        if not geometries:
            raise InvalidInput("distance needs at least one obstacle shape")
        if tuple(id(g) for g in geometries) != self._shapes:
            if not all(isinstance(g, coal.CollisionGeometry) for g in geometries):
                raise InvalidInput("shapes must be (coal geometry, pinocchio.SE3) pairs")
            self._rebuild(geometries)
        if not all(isinstance(M, pin.SE3) for M in placements):
            raise InvalidInput("shapes must be (coal geometry, pinocchio.SE3) pairs")
        gm, gd = self._geom_model, self._geom_data
        pin.updateGeometryPlacements(self._model, self._data, gm, gd, np.asarray(q, dtype=float))
        for oid, M in zip(self._obstacle_ids, placements, strict=True):
            gd.oMg[oid] = M
        pin.computeDistances(gm, gd)
        bounds = self._bounds
        for p, res in enumerate(self._hull_results):
            bounds[p] = res.min_distance
        if not self.exact:
            p = int(np.argmin(bounds))
            i, k = self._pairs[p]
            res = self._hull_results[p]
            points = np.array(res.getNearestPoint1()), np.array(res.getNearestPoint2())
            return Clearance(float(bounds[p]), self._names[i], k, *points, exact=not self._is_mesh[i])
        best, best_pair, witness = np.inf, -1, None
        for p in np.argsort(bounds).tolist():
            if bounds[p] >= best:
                break
            d, points = self._pair_distance(p, placements)
            if d < best:
                best, best_pair, witness = d, p, points
        i, k = self._pairs[best_pair]
        return Clearance(float(best), self._names[i], k, witness[0], witness[1])

    def _pair_distance(self, p: int, placements: Sequence[pin.SE3]) -> tuple[float, tuple]:
        """Exact distance of pair ``p`` and its witness points (robot, obstacle)."""
        i, k = self._pairs[p]
        gd = self._geom_data
        hull = self._hull_results[p]
        on_robot = np.array(hull.getNearestPoint1())
        if not self._is_mesh[i]:
            return hull.min_distance, (on_robot, np.array(hull.getNearestPoint2()))
        if hull.min_distance > 0:
            creq, cres = self._collision_request, self._collision_result
            cres.clear()
            probe = pin.SE3(np.eye(3), on_robot)
            if coal.collide(self._exact[i], gd.oMg[i], self._probe, probe, creq, cres):
                return hull.min_distance, (on_robot, np.array(hull.getNearestPoint2()))
        req, res = self._request, self._result
        res.clear()
        d = self._functors[p](gd.oMg[i], placements[k], req, res)
        return d, (np.array(res.getNearestPoint1()), np.array(res.getNearestPoint2()))


class SelfContact(NamedTuple):
    """The closest pair of a robot's own links at one configuration.

    Attributes:
        distance: Signed distance [m]: > 0 apart, < 0 the penetration depth (see
            :class:`SelfClearance` for how it is measured).
        links: The two links ``(link_a, link_b)``.
        geometries: The two collision geometry objects.
        point_a: Witness point on ``geometries[0]``, world frame, shape (3,) [m].
        point_b: Witness point on ``geometries[1]``, world frame, shape (3,) [m].
        exact: False when the distance is the convex hulls' (a penetration of meshes).
    """

    distance: float
    links: tuple[str, str]
    geometries: tuple[str, str]
    point_a: np.ndarray
    point_b: np.ndarray
    exact: bool = True


class SelfClearance:
    """Signed distance between a robot's own links, over every pair a pair set allows.

    The grader of self-collision: coal on the robot's collision geometry, not on its
    critical spheres. For every allowed link pair (``pairs.allowed``) and every pair of
    their geometry objects, :meth:`distance` measures:

    1. the signed distance of the convex hulls (:func:`hull_twin`; primitives are their
       own hulls), all pairs in one ``pinocchio.computeDistances``: coal's
       GJK/EPA gives the penetration depth of convex shapes, while its mesh-to-mesh
       distance reads 0 once meshes intersect;
    2. pairs in increasing order of that value (a lower bound of what step 3 returns) until
       it exceeds the best found: for primitives it is exact; for meshes, when the hulls
       are apart, it is exact if both hull witness points lie on the meshes (coal.collide
       of a small sphere there), else coal's mesh-to-mesh distance is taken; when the
       hulls overlap, ``coal.collide`` of the two meshes decides: no contact gives coal's
       mesh distance (> 0), contact gives the hulls' (negative) penetration depth.

    Concave meshes: the sign is exact (it is coal's collision test of the meshes
    themselves), a positive distance is exact, and a penetration depth is the hulls':
    at least the meshes' own depth (a translation separating the hulls separates the
    meshes), so it never understates a collision. A mesh wholly inside another, no
    triangles crossing, is not seen by coal's triangle test: it reads as apart.

    Args:
        robot: A robot with collision geometry.
        pairs: The link pairs to check (:class:`~rnnctl.robot.pairs.CollisionPairs`, or
            anything with ``allowed(link_a, link_b)``); None: :func:`~rnnctl.robot.pairs.default_pairs`.
        tolerance: Radius of the probe that decides whether a hull witness lies on its mesh [m].

    Raises:
        RobotModelError: The robot has no collision geometry, or no allowed pair has any.
    """

    def __init__(self, robot: Robot, pairs=None, tolerance: float = 1e-7):
        from rnnctl.robot.pairs import default_pairs, link_tree

        gm = robot.collision_model
        if gm is None or gm.ngeoms == 0:
            raise RobotModelError(f"{robot.name} has no collision geometry to measure its self clearance on")
        self.robot = robot
        self.pairs = default_pairs(robot) if pairs is None else pairs
        self._model, self._data = robot.model, robot.model.createData()
        links = link_tree(robot.model, gm).geometry_links
        self._names = [go.name for go in gm.geometryObjects]
        self._exact = [go.geometry for go in gm.geometryObjects]
        self._is_mesh = [isinstance(g, coal.BVHModelBase) for g in self._exact]
        hulls = pin.GeometryModel()
        for go in gm.geometryObjects:
            hulls.addGeometryObject(hull_twin(go))
        self._pairs: list[tuple[int, int]] = []
        for i in range(gm.ngeoms):
            for j in range(i + 1, gm.ngeoms):
                if links[i] != links[j] and self.pairs.allowed(links[i], links[j]):
                    hulls.addCollisionPair(pin.CollisionPair(i, j))
                    self._pairs.append((i, j))
        if not self._pairs:
            raise RobotModelError(f"{robot.name}: no allowed link pair has collision geometry on both links")
        self._links = links
        self._hulls, self._gd = hulls, pin.GeometryData(hulls)
        for req in self._gd.distanceRequests:
            req.gjk_tolerance = 1e-9
        self._results = [self._gd.distanceResults[k] for k in range(len(self._pairs))]
        self._bounds = np.empty(len(self._pairs))
        self._probe = coal.Sphere(tolerance)
        self._creq, self._cres = coal.CollisionRequest(), coal.CollisionResult()
        self._dreq, self._dres = coal.DistanceRequest(), coal.DistanceResult()

    @property
    def geometry_pairs(self) -> int:
        """Number of geometry-object pairs measured per call."""
        return len(self._pairs)

    def _on_mesh(self, i: int, point: np.ndarray) -> bool:
        self._cres.clear()
        probe = pin.SE3(np.eye(3), point)
        return coal.collide(self._exact[i], self._gd.oMg[i], self._probe, probe, self._creq, self._cres)

    def _mesh_distance(self, i: int, j: int) -> tuple[float, np.ndarray, np.ndarray]:
        self._dres.clear()
        gd = self._gd
        d = coal.distance(self._exact[i], gd.oMg[i], self._exact[j], gd.oMg[j], self._dreq, self._dres)
        return d, np.array(self._dres.getNearestPoint1()), np.array(self._dres.getNearestPoint2())

    def _pair(self, k: int) -> tuple[float, np.ndarray, np.ndarray, bool]:
        """Signed distance of geometry pair ``k``, its witness points, and whether it is exact."""
        i, j = self._pairs[k]
        res = self._results[k]
        d, pa, pb = res.min_distance, np.array(res.getNearestPoint1()), np.array(res.getNearestPoint2())
        if not (self._is_mesh[i] or self._is_mesh[j]):
            return d, pa, pb, True
        gd = self._gd
        if d > 0:
            if (not self._is_mesh[i] or self._on_mesh(i, pa)) and (
                not self._is_mesh[j] or self._on_mesh(j, pb)
            ):
                return d, pa, pb, True
            return (*self._mesh_distance(i, j), True)
        self._cres.clear()
        if coal.collide(self._exact[i], gd.oMg[i], self._exact[j], gd.oMg[j], self._creq, self._cres):
            return d, pa, pb, False
        return (*self._mesh_distance(i, j), True)

    def _update(self, q: np.ndarray) -> None:
        pin.computeDistances(self._model, self._data, self._hulls, self._gd, np.asarray(q, dtype=float))
        for k, res in enumerate(self._results):
            self._bounds[k] = res.min_distance

    def distance(self, q: np.ndarray) -> SelfContact:
        """The closest allowed pair of links at ``q`` and its signed distance.

        Args:
            q: Configuration, shape (nq,).
        """
        self._update(q)
        best, found = np.inf, None
        for k in np.argsort(self._bounds, kind="stable").tolist():
            if self._bounds[k] >= best:
                break
            d, pa, pb, exact = self._pair(k)
            if d < best:
                best, found = d, (k, pa, pb, exact)
        k, pa, pb, exact = found
        i, j = self._pairs[k]
        return SelfContact(
            float(best), (self._links[i], self._links[j]), (self._names[i], self._names[j]), pa, pb, exact
        )

    def link_distances(self, q: np.ndarray) -> dict[tuple[str, str], float]:
        """Signed distance of every allowed link pair ``(a, b)``, ``a < b``, at ``q`` [m].

        Each pair is measured as :meth:`distance` measures the closest.
        """
        self._update(q)
        out: dict[tuple[str, str], float] = {}
        for k, (i, j) in enumerate(self._pairs):
            key = tuple(sorted((self._links[i], self._links[j])))
            out[key] = min(out.get(key, np.inf), self._pair(k)[0])
        return out
