"""Base class of obstacles: a fixed number of primitives, each one row per critical point.

The obstacle rows (8)–(9) need, for every pair (critical point A_i, obstacle point O_j),
the distance |O_j A_i|, the unit vector of (7) and the velocity Ȯ_j. An obstacle is
*packed* into primitives (:mod:`rnnctl.obstacles.proximity`): a point set into one per
point, a shape into one whose nearest surface point to each A_i is its witness point. So
the number of rows, hence the size of the RNN state λ2, never changes.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, ClassVar, NamedTuple

import numpy as np

from rnnctl.exceptions import InvalidInput
from rnnctl.obstacles.surfaces import Outline, Surface, View, projected_outline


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
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInput(f"{what} must be a vector of numbers, got {value!r}") from exc
    ok = v.ndim == 1 and (v.shape[0] in (2, 3) if dim is None else v.shape[0] == dim)
    if not ok or not np.all(np.isfinite(v)):
        expected = "2 or 3" if dim is None else str(dim)
        raise InvalidInput(f"{what} must be a vector of {expected} finite numbers, got {value!r}")
    return v


def positive(value, what: str) -> float:
    """Validate a positive finite number (numpy scalars included)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InvalidInput(f"{what} must be a positive number [m], got {value!r}")
    if not (np.isfinite(value) and value > 0):
        raise InvalidInput(f"{what} must be a positive number [m], got {value!r}")
    return float(value)


def nonnegative(value, what: str) -> float:
    """Validate a finite number >= 0 (numpy scalars included)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InvalidInput(f"{what} must be a number >= 0 [m], got {value!r}")
    if not (np.isfinite(value) and value >= 0):
        raise InvalidInput(f"{what} must be a number >= 0 [m], got {value!r}")
    return float(value)


def noise_margin(sigma: float, sigmas: float = 4.0) -> float:
    r"""The margin [m] that makes avoidance robust to Gaussian position noise of std ``sigma``.

    A measured obstacle whose position carries independent Gaussian noise of standard
    deviation σ per axis [m] is off by e·n ~ N(0, σ²) along any unit normal n, so its
    measured distance to a critical point is off by at most ``sigmas``·σ except with
    probability P(N(0, 1) > sigmas) per tick (3.2e-5 for 4σ, 2.9e-7 for 5σ). Adding
    m = ``sigmas``·σ to d for that obstacle's rows (the ``margin`` of every obstacle)
    keeps the true clearance ≥ d whenever the rows hold the measured clearance ≥ d + m
    (to first order in Δt, while QP (11) is feasible) and the noise of that tick is within
    m. Assumed: zero-mean Gaussian noise, independent between ticks, and a velocity
    estimated through :class:`~rnnctl.qp.ControlProblem`'s filter (raw differences of 1 mm
    noise at 1 kHz are ±1.4 m/s). See README "Obstacles a sensor gives".

    Args:
        sigma: σ, standard deviation of the position noise per axis [m], >= 0.
        sigmas: How many σ the margin covers (> 0).
    """
    sigma = nonnegative(sigma, "noise sigma")
    if isinstance(sigmas, bool) or not isinstance(sigmas, (int, float, np.number)) or not sigmas > 0:
        raise InvalidInput(f"sigmas must be a positive number, got {sigmas!r}")
    return float(sigmas) * sigma


#: The compiled distances of every (point, primitive) pair, the kinds' dispatch
#: :func:`rnnctl.obstacles.proximity.proximity_table`: that module imports every kind's module
#: (each defines its distance), so it hands the dispatch in here (:func:`set_dispatch`) when
#: it loads instead of this module importing it.
_DISPATCH: list = [None]


def set_dispatch(table) -> None:
    """Take the compiled dispatch ``table(prims, points, t, dist, normal, witness, velocity)``."""
    _DISPATCH[0] = table


class Obstacle(ABC):
    """An obstacle in the task space (dimension ``dim``), possibly moving with time.

    Each kind of obstacle is one subclass in its own module, registered by its scenario
    name (``class Sphere(TranslatingShape, kind="sphere")``), and owns all that is
    particular to it:

    - its rows: :meth:`primitives` (the packed rows, whose kind code selects the compiled
      distance its module defines) or :meth:`external_geometry`;
    - its scenario table: :meth:`from_table` reads it, :meth:`to_table` writes it;
    - its drawing: :meth:`surface` and :meth:`outline` (:mod:`rnnctl.obstacles.surfaces`);
    - its true shape for coal: :meth:`coal_geometries` and :meth:`coal_placement`.

    Attributes:
        kind: The scenario-file name of the kind (``[[obstacles]] kind = ...``).
        margin: Distance [m] added to the safety distance d for this obstacle's rows
            (0 by default; see :func:`noise_margin` for a measured obstacle).
        external: Whether the rows' geometry comes from :meth:`external_geometry` (filled
            in Python each tick) instead of the compiled
            :func:`~rnnctl.obstacles.proximity.proximity`.
    """

    kind: ClassVar[str]
    dim: int
    margin: float = 0.0
    external: bool = False
    #: Whether the obstacle keeps its measured positions itself (a point cloud), instead of
    #: in its primitives' centres.
    keeps_positions: bool = False
    #: Whether the body is bounded; an unbounded one (a plane) is drawn only inside a view.
    bounded: bool = True
    _registry: ClassVar[dict[str, type[Obstacle]]] = {}

    def __init_subclass__(cls, kind: str | None = None, **keywords) -> None:
        super().__init_subclass__(**keywords)
        if kind is not None:
            known = Obstacle._registry.get(kind)
            if known is not None and known.__qualname__ != cls.__qualname__:
                raise TypeError(
                    f"obstacle kind {kind!r} is registered twice ({known.__name__}, {cls.__name__})"
                )
            cls.kind = kind
            Obstacle._registry[kind] = cls

    @staticmethod
    def kinds() -> dict[str, type[Obstacle]]:
        """The registered kinds, scenario name → class, by name."""
        return dict(sorted(Obstacle._registry.items()))

    # -- scenario files ------------------------------------------------------------------------

    @classmethod
    @abstractmethod
    def from_table(cls, r) -> Obstacle:
        """The obstacle of one ``[[obstacles]]`` table (``r``: a :class:`~rnnctl.reader.TableReader`
        whose ``kind`` is read; the caller calls ``r.finish()``). Errors name the file and key."""

    @abstractmethod
    def fields(self) -> dict[str, Any]:
        """The keys of this obstacle's table but ``kind`` and ``margin``: numbers, strings and
        (nested) lists of numbers, as :meth:`from_table` reads them back."""

    def to_table(self) -> dict[str, Any]:
        """The ``[[obstacles]]`` table of this obstacle: read back by :meth:`from_table`, it
        gives the same obstacle (``margin`` only where it is not 0)."""
        table = {"kind": self.kind, **self.fields()}
        if self.margin:
            table["margin"] = float(self.margin)
        return table

    # -- rows ---------------------------------------------------------------------------------

    def external_geometry(
        self, prims: np.ndarray, points: np.ndarray, radii: np.ndarray, t: float, out: np.ndarray
    ) -> None:
        """Fill the geometry of this obstacle's rows (EXTERNAL obstacles only).

        Args:
            prims: This obstacle's primitives as the problem holds them (centre, velocity
                and time of the last update), shape (count, WIDTH).
            points: Critical points A_i, shape (a, 3) [m].
            radii: Body radius r_i of each, shape (a,) [m].
            t: Time [s].
            out: Shape (a, count, 10): per (point, primitive) the signed distance [m] (+inf:
                no obstacle point there, the row is inactive), the unit normal from the
                obstacle towards A_i, the witness point [m] and the obstacle's velocity
                there [m/s].
        """
        raise NotImplementedError(f"{type(self).__name__} has compiled rows (it is not EXTERNAL)")

    @abstractmethod
    def primitives(self) -> np.ndarray:
        """The packed primitives at t₀ = 0, shape (count, WIDTH)."""

    @property
    def count(self) -> int:
        """Number of primitives (rows per critical point)."""
        return self.primitives().shape[0]

    def reference_points(self, t: float) -> np.ndarray:
        """Points that locate the obstacle at ``t`` (centres, or the points), shape (count, dim)."""
        p = self.primitives()
        return p[:, 1 : 1 + self.dim] + p[:, 4 : 4 + self.dim] * (t - p[:, 7:8])

    def proximity(self, points: np.ndarray, t: float) -> Proximity:
        """Nearest obstacle points to ``points`` (shape (a, dim)) at time ``t`` [s]."""
        points = np.ascontiguousarray(points, dtype=float)
        prims = self.primitives()
        a, b, m = points.shape[0], prims.shape[0], points.shape[1]
        if self.external:  # a mesh or a cloud: its own distance, points of radius 0
            geo = np.zeros((a, b, 10))
            self.external_geometry(prims.copy(), points, np.zeros(a), float(t), geo)
            return Proximity(geo[:, :, 0], geo[:, :, 1:4], geo[:, :, 4:7], geo[:, :, 7:10])
        out = Proximity(np.empty((a, b)), np.empty((a, b, m)), np.empty((a, b, m)), np.empty((a, b, m)))
        _DISPATCH[0](prims, points, float(t), *out)
        return out

    # -- drawing ------------------------------------------------------------------------------

    @property
    def frame_rotation(self) -> np.ndarray:
        """Rotation (3, 3) of the frame :meth:`surface` is drawn in, to the world."""
        return np.eye(3)

    def surface(self, offset: float, view: View | None = None) -> Surface | None:
        """The surface at distance ``offset`` [m] from the obstacle (0: the body itself), in its
        frame around each reference point; None for a body of no size (a point, drawn as a
        marker). ``view`` bounds what is worth drawing of a large obstacle."""
        return None

    def outline(self, offset: float, axes: tuple[int, int], view: View | None = None) -> Outline | None:
        """The outline of :meth:`surface` seen along the world axis not in ``axes`` (e.g. (0, 1):
        from above); None where the surface is None."""
        surface = self.surface(offset, view)
        return None if surface is None else projected_outline(surface, self.frame_rotation, axes)

    # -- coal -----------------------------------------------------------------------------------

    def coal_geometries(self) -> list:
        """One coal geometry per primitive, in its own frame (see :meth:`coal_placement`)."""
        import coal

        return [coal.Sphere(0.0) for _ in range(self.count)]

    def coal_placement(self, prim: np.ndarray, center: np.ndarray):
        """The world placement (``pinocchio.SE3``) of a primitive's coal geometry at ``center``
        (its reference point, (dim,) [m])."""
        import pinocchio as pin

        c = np.zeros(3)
        c[: center.shape[0]] = center
        return pin.SE3(self.frame_rotation, c)


class TranslatingShape(Obstacle):
    """A rigid 3-D shape moving at constant velocity: centre c(t) = c + v t, one primitive.

    Subclasses set ``center`` and ``velocity`` (shape (3,)) and implement :meth:`primitives`.
    """

    def motion_fields(self) -> dict[str, Any]:
        """``center`` and, if it moves, ``velocity``: the keys every shape's table starts with."""
        out: dict[str, Any] = {"center": self.center.tolist()}
        if np.any(self.velocity != 0):
            out["velocity"] = self.velocity.tolist()
        return out

    dim = 3
    center: np.ndarray
    velocity: np.ndarray

    def center_at(self, t: float) -> np.ndarray:
        """Centre at time ``t`` [s], shape (3,), in [m]."""
        return self.center + self.velocity * t

    def _init_motion(self, center, velocity, what: str, margin=0.0) -> None:
        self.margin = nonnegative(margin, f"{what} margin")
        self.center = as_vector(center, 3, f"{what} center")
        self.velocity = np.zeros(3) if velocity is None else as_vector(velocity, 3, f"{what} velocity")
