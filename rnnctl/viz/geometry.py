"""Obstacle geometry for drawing, kind-neutral: true shapes, keep-out surfaces, outlines in a plane.

Each obstacle kind gives its body and its keep-out surface at distance d
(:meth:`~rnnctl.obstacles.Obstacle.surface`, :meth:`~rnnctl.obstacles.Obstacle.outline`)
as the drawing primitives of :mod:`rnnctl.obstacles.surfaces` (re-exported here); the
viewers render those and know no kind.

The obstacles move by translation only, so every obstacle is described in its own frame
(origin at its reference point); the drawing code places it at the reference points
logged in ``trajectory.npz`` (``obstacle_points``).
"""

from __future__ import annotations

import numpy as np

from rnnctl.obstacles.surfaces import (
    Ball,
    Mesh,
    Outline,
    View,
    align_z,
    convex_hull,
    cylinder_profile,
    lathe,
    orthonormal_basis,
)

__all__ = [
    "Ball",
    "Mesh",
    "Outline",
    "View",
    "align_z",
    "convex_hull",
    "cylinder_profile",
    "lathe",
    "orthonormal_basis",
    "outlines",
    "surface_points",
    "view_around",
]


def outlines(obstacle, offset: float, axes: tuple[int, int], view: View | None = None):
    """The body's and the keep-out surface's outlines projected on the plane of ``axes``.

    Args:
        obstacle: Any obstacle.
        offset: Safety distance d [m].
        axes: The two world axes of the drawing plane (e.g. (0, 1): x and y).
        view: What is worth drawing of a large obstacle (relative to its reference point).

    Returns:
        (body, keep_out); body is None for a point.
    """
    return obstacle.outline(0.0, axes, view), obstacle.outline(offset, axes, view)


def view_around(lo, hi, ref) -> View:
    """The view box (lo, hi) [m] (world) relative to the reference point ``ref`` (3,)."""
    ref = np.asarray(ref, dtype=float)
    return np.asarray(lo, dtype=float) - ref, np.asarray(hi, dtype=float) - ref


def surface_points(surface, rotation: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Points (k, 3) [m] that bound a surface placed at ``ref`` (for the axes' limits)."""
    if surface is None:
        return ref[None]
    if isinstance(surface, Ball):
        return np.vstack([ref - surface.radius, ref + surface.radius])
    return surface.vertices @ np.asarray(rotation).T + ref
