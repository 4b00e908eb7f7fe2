r"""Nearest obstacle point to a critical point, for every obstacle kind (compiled).

An obstacle is packed (:meth:`rnnctl.obstacles.Obstacle.pack`) as *primitives*, one row
of :data:`WIDTH` floats each; every primitive gives one row of (8)–(9) per critical point.
:func:`proximity` returns, for a point A (in the task space, 2-D or 3-D) and time t, the
signed distance from A to the primitive (negative inside a solid), the unit gradient n of
that distance (the unit vector of (7), from the obstacle towards A), the witness point
O = A − dist·n on the obstacle, and the obstacle's velocity Ȯ there.

The layout of a primitive row is :mod:`rnnctl.obstacles.primitive`'s. Each kind's module
defines its signed distance next to its class (``distance(prim, cx, cy, cz, px, py, pz)``
with c the primitive's reference point at t); :func:`proximity` dispatches on the kind code
of column 0. EXTERNAL primitives (convex meshes, point-cloud slots) have no compiled
distance: their rows' geometry is filled in before the compiled assembly, each tick, by the
obstacle itself (:meth:`rnnctl.obstacles.Obstacle.external_geometry`).

2-D obstacles (the planar arm) use the first two coordinates of each vector.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from rnnctl.obstacles import box, cylinder, plane, point_set, sphere
from rnnctl.obstacles.obstacle import set_dispatch
from rnnctl.obstacles.primitive import EXTERNAL, MARGIN_COLUMN, WIDTH

#: Kind codes of the compiled primitives (column 0), and EXTERNAL.
POINT, SPHERE, CYLINDER, BOX, CAPSULE = (
    point_set.CODE,
    sphere.CODE,
    cylinder.CODE,
    box.BOX_CODE,
    box.CAPSULE_CODE,
)
KINDS = {"point": POINT, "sphere": SPHERE, "cylinder": CYLINDER, "box": BOX, "capsule": CAPSULE}
__all__ = ["BOX", "CAPSULE", "CYLINDER", "EXTERNAL", "KINDS", "MARGIN_COLUMN", "POINT", "SPHERE", "WIDTH"]


@njit(cache=True)
def proximity(prim, px, py, pz, t):
    """Signed distance [m] from the point (px, py, pz) to the primitive ``prim`` at time ``t`` [s].

    2-D primitives (the planar arm) take pz = 0 and have zero z components.

    Args:
        prim: One primitive row, shape (:data:`WIDTH`,).
        px, py, pz: The critical point A, in [m].
        t: Time in [s].

    Returns:
        (distance, nx, ny, nz, wx, wy, wz): the signed distance (negative inside a solid),
        the unit gradient n of the distance at A and the nearest obstacle point O = A − d·n.
        The obstacle's velocity at O is the primitive's, ``prim[4:7]``; an unknown or
        EXTERNAL code gives +inf (no row).
    """
    kind = int(prim[0])
    dt = t - prim[7]
    cx, cy, cz = prim[1] + prim[4] * dt, prim[2] + prim[5] * dt, prim[3] + prim[6] * dt
    if kind == POINT:
        return point_set.distance(prim, cx, cy, cz, px, py, pz)
    if kind == SPHERE:
        return sphere.distance(prim, cx, cy, cz, px, py, pz)
    if kind == CYLINDER:
        return cylinder.distance(prim, cx, cy, cz, px, py, pz)
    if kind == BOX:
        return box.box_distance(prim, cx, cy, cz, px, py, pz)
    if kind == CAPSULE:
        return box.capsule_distance(prim, cx, cy, cz, px, py, pz)
    if kind == plane.CODE:
        return plane.distance(prim, cx, cy, cz, px, py, pz)
    return np.inf, 0.0, 0.0, 0.0, px, py, pz


@njit(cache=True)
def proximity_table(prims, points, t, dist, normal, witness, velocity):
    """:func:`proximity` for every (point, primitive) pair."""
    m = points.shape[1]
    for i in range(points.shape[0]):
        pz = points[i, 2] if m == 3 else 0.0
        for j in range(prims.shape[0]):
            d, nx, ny, nz, wx, wy, wz = proximity(prims[j], points[i, 0], points[i, 1], pz, t)
            dist[i, j] = d
            normal[i, j, 0], normal[i, j, 1] = nx, ny
            witness[i, j, 0], witness[i, j, 1] = wx, wy
            velocity[i, j, 0], velocity[i, j, 1] = prims[j, 4], prims[j, 5]
            if m == 3:
                normal[i, j, 2], witness[i, j, 2], velocity[i, j, 2] = nz, wz, prims[j, 6]


set_dispatch(proximity_table)
