"""Obstacles (§2.1): point sets, shapes, convex meshes and point clouds, with the nearest
point to each critical point.

Each kind is one module and one class, registered under its scenario name by its class
statement (``class Sphere(TranslatingShape, kind="sphere")``) when this package imports
it: :func:`kinds` lists them. A new kind is its module plus its import line here (and, for
compiled rows, its distance in :func:`rnnctl.obstacles.proximity.proximity`'s dispatch).
"""

from rnnctl.obstacles import proximity  # noqa: F401  (the compiled dispatch of every kind)
from rnnctl.obstacles.box import Box, Capsule
from rnnctl.obstacles.cylinder import Cylinder
from rnnctl.obstacles.mesh import ConvexMesh
from rnnctl.obstacles.obstacle import Obstacle, Proximity, noise_margin
from rnnctl.obstacles.plane import Plane
from rnnctl.obstacles.point_cloud import PointCloud
from rnnctl.obstacles.point_set import PointSet
from rnnctl.obstacles.sphere import Sphere

#: The kind of an ``[[obstacles]]`` table without a ``kind`` key.
DEFAULT_KIND = PointSet.kind


def kinds() -> dict[str, type[Obstacle]]:
    """Every obstacle kind, scenario name → class (``[[obstacles]] kind = NAME``)."""
    return Obstacle.kinds()


__all__ = [
    "DEFAULT_KIND",
    "Box",
    "Capsule",
    "ConvexMesh",
    "Cylinder",
    "Obstacle",
    "Plane",
    "PointCloud",
    "PointSet",
    "Proximity",
    "Sphere",
    "kinds",
    "noise_margin",
]
