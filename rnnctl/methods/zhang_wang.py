r"""Escape-velocity inequality of Zhang & Wang (2004): the linear special case of (5).

.. math::

    J_{o,ij}\,\dot\theta \le k\,D_{ij}, \qquad D_{ij} = |O_j A_i| - r_i - d

Source: Y. Zhang and J. Wang, "Obstacle avoidance for kinematically redundant
manipulators using a dual neural network", IEEE Trans. SMC-B 34(1), 2004; Xu, Zhou & Li
(2019) Remark 2 name it the special case g(|D|) = k|D| of (5), and their Table 1 marks
it "dynamic obstacles not considered": the row has no obstacle-velocity term −nᵀȮ_j.
Everything else is QP (11) (same task, box, critical points), solved exactly
(:class:`~rnnctl.methods.exact.ExactQP`). With the same k as the paper's g = 200|D| it
differs from the paper's QP on moving obstacles only — which is what the sweep measures.
The discrete-time cap min(k|D|, |D|/Δt) of :mod:`rnnctl.qp.class_k` is kept (it does not
bind for kΔt ≤ 1).
"""

from __future__ import annotations

import numpy as np

from rnnctl.exceptions import InvalidInput
from rnnctl.methods.exact import ExactQP
from rnnctl.qp.assembly import P_DT
from rnnctl.qp.obstacle_rows import INACTIVE, MARGIN

#: Default escape gain k [1/s]: the paper's K1 = 200 (§4.2), so that only the missing
#: obstacle-velocity term tells the two apart.
ESCAPE_GAIN = 200.0


class ZhangWang(ExactQP):
    """QP (11) with the escape-velocity rows B_ij = k D_ij (no obstacle velocity).

    Args:
        gain: k in [1/s] (default :data:`ESCAPE_GAIN`).
        feasibility_tolerance, control_dt: As :class:`~rnnctl.methods.exact.ExactQP`.
    """

    name = "zhang-wang"

    def __init__(
        self, gain: float = ESCAPE_GAIN, feasibility_tolerance: float = 1e-6, control_dt: float = 1e-3
    ):
        if not (np.isfinite(gain) and gain > 0):
            raise InvalidInput(f"zhang-wang gain must be a positive number [1/s], got {gain!r}")
        super().__init__(feasibility_tolerance, control_dt=control_dt)
        self.gain = float(gain)

    def describe(self) -> dict:
        return {**super().describe(), "gain": self.gain}

    def obstacle_bounds(self, assembly) -> None:
        h = assembly.h
        if not h.shape[0]:
            return
        D = assembly.rows[:, MARGIN]
        dt = assembly.params[P_DT]
        rate = self.gain if dt <= 0 else min(self.gain, 1.0 / dt)
        active = np.isfinite(D)
        h[:] = np.where(active, rate * np.where(active, D, 0.0), INACTIVE)
