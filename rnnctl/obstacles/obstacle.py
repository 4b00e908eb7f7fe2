"""Base class of obstacles: a fixed number of nearest points per critical point.

The obstacle rows (8)–(9) need, for every pair (critical point A_i, obstacle point O_j),
the distance |O_j A_i|, the unit vector of (7) and the velocity Ȯ_j. A point set gives
these directly; a shape gives, for each A_i, the nearest point of its surface (the
witness point) so that each (critical point, shape) pair is one row and the number of
rows, hence the size of the RNN state λ2, never changes.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import NamedTuple

import numpy as np

from rnnctl.exceptions import InvalidInput


class Proximity(NamedTuple):
    """Nearest obstacle points to a set of critical points.

    Attributes:
        distance: Signed distance from each A_i to each obstacle point or surface, shape
            (a, b), in [m] (negative inside a shape).
        normal: Unit vector from the witness point towards A_i (the gradient of distance
            with respect to A_i), shape (a, b, m).
        witness: The obstacle's nearest points O_ij, shape (a, b, m), in [m].
        velocity: Velocity of the obstacle at the witness points, shape (a, b, m), in [m/s].
    """

    distance: np.ndarray
    normal: np.ndarray
    witness: np.ndarray
    velocity: np.ndarray


def as_vector(value, dim: int | None, what: str) -> np.ndarray:
    """Validate a finite vector of dimension 2 or 3 (or exactly ``dim``)."""
    v = np.asarray(value, dtype=float)
    ok = v.ndim == 1 and (v.shape[0] in (2, 3) if dim is None else v.shape[0] == dim)
    if not ok or not np.all(np.isfinite(v)):
        expected = "2 or 3" if dim is None else str(dim)
        raise InvalidInput(f"{what} must be a vector of {expected} finite numbers, got {value!r}")
    return v


def unit_or_default(delta: np.ndarray, norm: np.ndarray) -> np.ndarray:
    """delta / norm along the last axis; the first axis where the norm vanishes."""
    out = np.zeros_like(delta)
    ok = norm > 1e-12
    out[ok] = delta[ok] / norm[ok][..., None]
    out[~ok, 0] = 1.0
    return out


class Obstacle(ABC):
    """An obstacle in the task space (dimension ``dim``), possibly moving with time."""

    dim: int

    @property
    @abstractmethod
    def count(self) -> int:
        """Number of obstacle points b_k each critical point is paired with."""

    @abstractmethod
    def proximity(self, points: np.ndarray, t: float) -> Proximity:
        """Nearest obstacle points to ``points`` (shape (a, dim)) at time ``t`` [s]."""

    @abstractmethod
    def reference_points(self, t: float) -> np.ndarray:
        """Points that locate the obstacle at ``t`` (for logs and figures), shape (count, dim)."""


class TranslatingShape(Obstacle):
    """A rigid shape moving at constant velocity: centre c(t) = c + v t, one row per point.

    Subclasses set ``center`` and ``velocity`` (shape (3,)) and implement :meth:`proximity`.
    """

    center: np.ndarray
    velocity: np.ndarray

    @property
    def count(self) -> int:
        return 1

    def center_at(self, t: float) -> np.ndarray:
        """Centre at time ``t`` [s], shape (3,), in [m]."""
        return self.center + self.velocity * t

    def reference_points(self, t: float) -> np.ndarray:
        return self.center_at(t)[None, :]
