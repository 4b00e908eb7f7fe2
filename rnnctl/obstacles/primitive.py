r"""The packed form of an obstacle: *primitives*, one row of :data:`WIDTH` floats each.

Every primitive gives one row of (8)–(9) per critical point; its kind code (column 0)
selects the compiled signed distance of :func:`rnnctl.obstacles.proximity.proximity`, which
each kind's module defines next to its class.

Every primitive translates: its reference point is c(t) = c₀ + v (t − t₀), where t₀ is the
time of the last update (0 for a scenario's obstacles). Layout of a primitive row:

====== ===========================================================
column meaning
====== ===========================================================
0      kind code (the ``CODE`` of the kind's module)
1–3    c₀: centre / point [m]
4–6    v: velocity [m/s]
7      t₀ [s]
8      R: radius [m] (sphere, cylinder, capsule)
9      h: half height (cylinder), half length (capsule) [m]
10–12  axis, unit (cylinder, capsule)
13–15  a vector normal to the axis (cylinder) / half extents (box) [m]
16–24  rotation of a box, column-major (box frame → world); of a mesh (EXTERNAL)
25     margin [m]: added to the safety distance d for this primitive's rows (a
       measured obstacle's noise allowance, :func:`~rnnctl.obstacles.noise_margin`)
====== ===========================================================

EXTERNAL primitives (convex meshes, point-cloud slots) have no compiled distance: their
rows' geometry is filled in before the compiled assembly, each tick, by the obstacle
itself (:meth:`rnnctl.obstacles.Obstacle.external_geometry`).

2-D obstacles (the planar arm) use the first two coordinates of each vector. A kind may
use the columns 8–24 as its own row needs.
"""

from __future__ import annotations

import numpy as np

#: Floats per primitive row.
WIDTH = 26
#: Column of the margin added to d (see the layout above).
MARGIN_COLUMN = 25
#: Kind code of the primitives whose rows' geometry is filled by the obstacle itself, in
#: Python, before the compiled assembly (convex meshes, point-cloud slots).
EXTERNAL = 5
#: Below this a length counts as zero in the compiled distances [m].
TINY = 1e-12


def primitive(code: int, center, velocity=None, margin: float = 0.0) -> np.ndarray:
    """A primitive row of :data:`WIDTH` floats (t₀ = 0): kind ``code``, centre, velocity, margin."""
    row = np.zeros(WIDTH)
    row[0] = code
    row[MARGIN_COLUMN] = margin
    c = np.asarray(center, dtype=float)
    row[1 : 1 + c.shape[0]] = c
    if velocity is not None:
        v = np.asarray(velocity, dtype=float)
        row[4 : 4 + v.shape[0]] = v
    return row
