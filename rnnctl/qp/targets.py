"""Desired task-space paths x_d(t) and their velocities ẋ_d(t) for (11b)."""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from rnnctl.exceptions import InvalidInput
from rnnctl.obstacles.obstacle import as_vector


class Target(ABC):
    """A desired path in the task space (dimension ``dim``)."""

    dim: int

    @abstractmethod
    def position(self, t: float) -> np.ndarray:
        """x_d(t), shape (dim,), in [m]."""

    @abstractmethod
    def velocity(self, t: float) -> np.ndarray:
        """ẋ_d(t), shape (dim,), in [m/s]."""


class Circle(Target):
    r"""x_d(t) = c + r (cos(ωt + φ) u + sin(ωt + φ) v).

    The paper's paths (§4.2, §4.4, §4.7). In 2-D, u and v are the x and y axes; in 3-D
    they default to the world x and y axes (a horizontal circle) and can be any pair of
    orthonormal vectors.

    Args:
        center: c, shape (2,) or (3,), in [m].
        radius: r in [m], positive.
        angular_velocity: ω in [rad/s].
        phase: φ in [rad].
        axes: Optional (u, v) spanning the circle's plane in 3-D.
    """

    def __init__(self, center, radius: float, angular_velocity: float, phase: float = 0.0, axes=None):
        self.center = as_vector(center, None, "circle center")
        self.dim = self.center.shape[0]
        for name, value in (("radius", radius), ("angular_velocity", angular_velocity), ("phase", phase)):
            if not (isinstance(value, (int, float)) and np.isfinite(value)):
                raise InvalidInput(f"circle {name} must be a finite number, got {value!r}")
        if radius <= 0:
            raise InvalidInput(f"circle radius must be positive [m], got {radius!r}")
        self.radius, self.omega, self.phase = float(radius), float(angular_velocity), float(phase)
        if axes is None:
            u, v = np.eye(self.dim)[0], np.eye(self.dim)[1]
        else:
            u, v = (as_vector(a, self.dim, "circle axis") for a in axes)
            if abs(np.linalg.norm(u) - 1) > 1e-9 or abs(np.linalg.norm(v) - 1) > 1e-9 or abs(u @ v) > 1e-9:
                raise InvalidInput(f"circle axes must be two orthonormal vectors, got {axes!r}")
        self.u, self.v = u, v

    def position(self, t: float) -> np.ndarray:
        s = self.omega * t + self.phase
        return self.center + self.radius * (np.cos(s) * self.u + np.sin(s) * self.v)

    def velocity(self, t: float) -> np.ndarray:
        s = self.omega * t + self.phase
        return self.radius * self.omega * (-np.sin(s) * self.u + np.cos(s) * self.v)


class FixedPoint(Target):
    """A constant target x_d(t) = p (regulation instead of tracking)."""

    def __init__(self, point):
        self.point = as_vector(point, None, "target point")
        self.dim = self.point.shape[0]

    def position(self, t: float) -> np.ndarray:
        return self.point.copy()

    def velocity(self, t: float) -> np.ndarray:
        return np.zeros(self.dim)
