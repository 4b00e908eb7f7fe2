r"""Joint-limit escape bounds combined with velocity limits, constraint (11c).

.. math::

    \max(\alpha(\theta^- - \theta), \dot\theta^-) \le \dot\theta \le
    \min(\dot\theta^+, \alpha(\theta^+ - \theta))

Outside the joint limits the paper's lower bound exceeds its upper bound (an empty box).
Clipping both escape terms into [θ̇⁻, θ̇⁺] instead gives the same box inside the limits
and, outside them, the box of velocities that move back at full speed.
"""

from __future__ import annotations

import numpy as np


def velocity_bounds(
    q: np.ndarray, q_min: np.ndarray, q_max: np.ndarray, v_max: np.ndarray, alpha: float
) -> tuple[np.ndarray, np.ndarray]:
    """Bounds (lb, ub) of (11c), each shape (n,), in [rad/s]; always lb <= ub.

    Args:
        q: Joint angles θ, shape (n,), in [rad].
        q_min: θ⁻, shape (n,), in [rad].
        q_max: θ⁺, shape (n,), in [rad].
        v_max: θ̇⁺ = −θ̇⁻, shape (n,), in [rad/s].
        alpha: Escape gain α of (11c) in [1/s].
    """
    lb = np.clip(alpha * (q_min - q), -v_max, v_max)
    ub = np.clip(alpha * (q_max - q), -v_max, v_max)
    return lb, ub
