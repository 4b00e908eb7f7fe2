r"""Velocity damper of NEO (Haviland & Corke 2021) and mink, in QP (11).

.. math::

    \dot d_{ij} \ge -\xi\,\frac{d_{ij} - d_s}{d_i - d_s}\quad (d_{ij} < d_i), \qquad
    \dot d_{ij} = n_{ij}^T (J_{ai}\dot\theta - \dot O_j)

i.e. J_{o,ij} θ̇ ≤ ξ D_ij / (d_i − d_s) − nᵀȮ_j within the influence distance d_i, and no
row beyond it (B = :data:`~rnnctl.qp.obstacle_rows.INACTIVE`). d_ij is the clearance
|O_j A_i| − r_i, d_s the stopping distance (the scene's safety distance d, so D = d − d_s
is the margin of (5)). Sources: J. Haviland and P. Corke, "NEO: A novel expeditious
optimisation algorithm for reactive motion control of manipulators", IEEE RA-L 6(2), 2021,
eq. (13) (d_i = 0.3 m, d_s = 0.05 m, ξ = 1); mink's ``CollisionAvoidanceLimit`` is the
same damper per step. The rest is QP (11), solved exactly (:class:`ExactQP`).
"""

from __future__ import annotations

import numpy as np

from rnnctl.exceptions import InvalidInput
from rnnctl.methods.exact import ExactQP
from rnnctl.qp.obstacle_rows import INACTIVE, MARGIN, NORMAL, VELOCITY

#: ξ [m/s] (NEO's value).
DAMPER_GAIN = 1.0
#: d_i − d_s [m] (NEO's 0.3 m − 0.05 m).
INFLUENCE_WIDTH = 0.25


class VelocityDamper(ExactQP):
    """QP (11) with the velocity-damper rows of NEO.

    Args:
        gain: ξ in [m/s] (default :data:`DAMPER_GAIN`).
        influence_width: d_i − d_s in [m] (default :data:`INFLUENCE_WIDTH`).
        feasibility_tolerance, control_dt: As :class:`~rnnctl.methods.exact.ExactQP`.
    """

    name = "damper"

    def __init__(
        self,
        gain: float = DAMPER_GAIN,
        influence_width: float = INFLUENCE_WIDTH,
        feasibility_tolerance: float = 1e-6,
        control_dt: float = 1e-3,
    ):
        for what, value in (("gain", gain), ("influence_width", influence_width)):
            if not (np.isfinite(value) and value > 0):
                raise InvalidInput(f"damper {what} must be a positive number, got {value!r}")
        super().__init__(feasibility_tolerance, control_dt=control_dt)
        self.gain, self.influence_width = float(gain), float(influence_width)

    def describe(self) -> dict:
        return {**super().describe(), "gain": self.gain, "influence_width": self.influence_width}

    def obstacle_bounds(self, assembly) -> None:
        h = assembly.h
        if not h.shape[0]:
            return
        rows = assembly.rows
        D = rows[:, MARGIN]
        inside = D < self.influence_width  # False for absent obstacles (D = inf)
        nv = np.einsum("ij,ij->i", rows[:, NORMAL : NORMAL + 3], rows[:, VELOCITY : VELOCITY + 3])
        h[:] = np.where(inside, self.gain * np.where(inside, D, 0.0) / self.influence_width - nv, INACTIVE)
