"""How much of a robot's collision geometry its critical-point spheres cover, measured.

:func:`coverage` places the collision geometry at a configuration with Pinocchio
(``updateGeometryPlacements``), the spheres (A_i, r_i) with the robot's own frames, and
counts the share of geometry points that lie in the union of the spheres. The points are
the mesh vertices and, with ``surface_samples > 0``, random points on the true surfaces
(mesh triangles, and primitives sampled analytically, not through their polyhedra).
Geometry fixed to the world (the base, parent joint 0) counts when the robot has points on
it (generated with ``include_fixed``), else it is left out.
"""

from __future__ import annotations

from typing import NamedTuple

import coal
import numpy as np
import pinocchio as pin
from scipy.spatial import cKDTree

from rnnctl.exceptions import RobotModelError
from rnnctl.robot.robot import Robot
from rnnctl.robot.tessellation import mesh_vertices, triangles


class Coverage(NamedTuple):
    """Coverage of the collision geometry at one configuration.

    Attributes:
        share: Share of the points inside the union of spheres, in [0, 1].
        points: Number of points tested.
        worst: Largest distance of a point outside every sphere [m] (0 if all are inside).
    """

    share: float
    points: int
    worst: float


def _unit(rng: np.random.Generator, n: int) -> np.ndarray:
    u = rng.normal(size=(n, 3))
    return u / np.linalg.norm(u, axis=1, keepdims=True)


def _disk(rng, n: int, radius: float, z: float) -> np.ndarray:
    rho, a = radius * np.sqrt(rng.uniform(size=n)), rng.uniform(0, 2 * np.pi, n)
    return np.stack([rho * np.cos(a), rho * np.sin(a), np.full(n, z)], axis=1)


def _lateral(rng, n: int, radius_bottom: float, radius_top: float, half: float) -> np.ndarray:
    z, a = rng.uniform(-half, half, n), rng.uniform(0, 2 * np.pi, n)
    rho = radius_bottom + (radius_top - radius_bottom) * (z + half) / (2 * half)
    return np.stack([rho * np.cos(a), rho * np.sin(a), z], axis=1)


def surface_samples(geometry: coal.CollisionGeometry, n: int, rng: np.random.Generator) -> np.ndarray:
    """About ``n`` random points on the surface of a coal geometry, in its frame, shape (N, 3) [m]."""
    g = geometry
    if isinstance(g, coal.Sphere):
        return g.radius * _unit(rng, n)
    if isinstance(g, coal.Ellipsoid):
        return np.asarray(g.radii) * _unit(rng, n)
    if isinstance(g, coal.Box):
        h = np.asarray(g.halfSide, dtype=float)
        p = rng.uniform(-1, 1, (n, 3)) * h
        axis = rng.integers(0, 3, n)
        p[np.arange(n), axis] = np.where(rng.uniform(size=n) < 0.5, -1, 1) * h[axis]
        return p
    if isinstance(g, coal.Cylinder):
        r, h = g.radius, g.halfLength
        return np.concatenate(
            [_lateral(rng, n, r, r, h), _disk(rng, n // 4, r, -h), _disk(rng, n // 4, r, h)]
        )
    if isinstance(g, coal.Cone):
        r, h = g.radius, g.halfLength
        return np.concatenate([_lateral(rng, n, r, 0.0, h), _disk(rng, n // 4, r, -h)])
    if isinstance(g, coal.Capsule):
        cap = g.radius * _unit(rng, n)
        cap[:, 2] += np.where(cap[:, 2] >= 0, g.halfLength, -g.halfLength)
        return np.concatenate([cap, _lateral(rng, n, g.radius, g.radius, g.halfLength)])
    v, t = triangles(g)  # meshes and convex shapes: their own triangles
    a, b, c = (v[t[:, k]] for k in range(3))
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    pick = rng.choice(len(t), size=n, p=area / area.sum())
    u, w = rng.uniform(size=(2, n))
    flip = u + w > 1
    u, w = np.where(flip, 1 - u, u), np.where(flip, 1 - w, w)
    return a[pick] + u[:, None] * (b - a)[pick] + w[:, None] * (c - a)[pick]


def geometry_points(
    geometry: coal.CollisionGeometry, surface_samples_per_object: int, rng: np.random.Generator
) -> np.ndarray:
    """Mesh vertices (or, for a primitive, surface samples) plus random surface samples."""
    if isinstance(geometry, coal.BVHModelBase):
        base = mesh_vertices(geometry)
    else:
        base = surface_samples(geometry, max(surface_samples_per_object, 500), rng)
    if surface_samples_per_object <= 0:
        return base
    return np.concatenate([base, surface_samples(geometry, surface_samples_per_object, rng)])


def coverage(
    robot: Robot,
    q: np.ndarray,
    surface_samples_per_object: int = 0,
    seed: int = 0,
    tolerance: float = 1e-9,
    include_fixed: bool | None = None,
) -> Coverage:
    """Share of the collision geometry's points inside the union of critical-point spheres.

    Args:
        robot: A robot with a collision model.
        q: Configuration, shape (nq,).
        surface_samples_per_object: Random surface points added per geometry object.
        seed: Seed of those samples.
        tolerance: A point counts as inside when within ``radius + tolerance`` [m].
        include_fixed: Count the geometry fixed to the base (parent joint 0); None: when
            the robot has critical points there (:attr:`Robot.fixed_points`).
    """
    gm = robot.collision_model
    if gm is None:
        raise RobotModelError(f"{robot.name} has no collision model to measure coverage on")
    data, gdata = robot.model.createData(), pin.GeometryData(gm)
    q = robot.check_configuration(q)
    pin.updateGeometryPlacements(robot.model, data, gm, gdata, q)
    pin.updateFramePlacements(robot.model, data)
    if include_fixed is None:
        include_fixed = bool(robot.fixed_points.any())
    rng = np.random.default_rng(seed)
    world = []
    for i, go in enumerate(gm.geometryObjects):
        if go.parentJoint == 0 and not include_fixed:
            continue
        p = geometry_points(go.geometry, surface_samples_per_object, rng)
        M = gdata.oMg[i]
        world.append(p @ M.rotation.T + M.translation)
    points = np.concatenate(world)
    centres = np.array([data.oMf[f].translation for f in robot.point_frame_ids])
    inside = np.zeros(len(points), dtype=bool)
    tree = cKDTree(points)
    for c, r in zip(centres, robot.radii, strict=True):
        inside[tree.query_ball_point(c, r + tolerance)] = True
    outside = points[~inside]
    worst = 0.0
    if len(outside):
        gap = np.full(len(outside), np.inf)
        for c, r in zip(centres, robot.radii, strict=True):
            gap = np.minimum(gap, np.linalg.norm(outside - c, axis=1) - r)
        worst = float(gap.max())
    return Coverage(float(inside.mean()), len(points), worst)
