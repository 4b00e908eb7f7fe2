r"""Obstacle inequalities J_o θ̇ ≤ B of (7)–(9).

For every pair of critical point A_i and obstacle point O_j (row order i-major, as in
(9)), with D = |O_j A_i| − r_i − d the margin beyond the safety distance d (r_i is the
body radius at A_i, 0 in the paper):

.. math::

    J_{o,ij} = -n_{ij}^T J_{ai}, \qquad
    B_{ij} = \mathrm{sgn}(D)\, g(|D|) - n_{ij}^T \dot O_j

where n_ij is the unit vector from O_j to A_i (for a shape, from its nearest surface
point; the gradient of the distance).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from rnnctl.obstacles.obstacle import Obstacle
from rnnctl.qp.class_k import ClassK
from rnnctl.robot.robot import Kinematics


class ObstacleRows(NamedTuple):
    """The rows (9) and the geometry they came from.

    Attributes:
        G: J_o, shape (a·b, n).
        h: B, shape (a·b,), in [m/s].
        clearance: |O_j A_i| − r_i for every row, shape (a·b,), in [m].
        witness: Obstacle point of every row, shape (a·b, m), in [m].
    """

    G: np.ndarray
    h: np.ndarray
    clearance: np.ndarray
    witness: np.ndarray


def obstacle_rows(
    kin: Kinematics,
    radii: np.ndarray,
    obstacles: Sequence[Obstacle],
    t: float,
    safety_distance: float,
    class_k: ClassK,
) -> ObstacleRows:
    """Assemble (9) for all (critical point, obstacle point) pairs at time ``t`` [s]."""
    a, m, n = kin.point_jacobians.shape
    if not obstacles:
        return ObstacleRows(np.zeros((0, n)), np.zeros(0), np.zeros(0), np.zeros((0, m)))
    prox = [ob.proximity(kin.points, t) for ob in obstacles]
    dist = np.concatenate([p.distance for p in prox], axis=1)  # (a, b)
    normal = np.concatenate([p.normal for p in prox], axis=1)  # (a, b, m)
    witness = np.concatenate([p.witness for p in prox], axis=1)
    velocity = np.concatenate([p.velocity for p in prox], axis=1)
    clearance = dist - radii[:, None]
    D = clearance - safety_distance
    G = -np.einsum("abm,amn->abn", normal, kin.point_jacobians)
    h = class_k.signed(D) - np.einsum("abm,abm->ab", normal, velocity)
    b = dist.shape[1]
    return ObstacleRows(
        G.reshape(a * b, n), h.reshape(a * b), clearance.reshape(a * b), witness.reshape(a * b, m)
    )
