r"""A point cloud obstacle (a sensor's points): only the K nearest points per critical point.

A cloud of N points (10,000 measured in the benchmark) would give a·N rows of (8)–(9). Here
it gives exactly a·K: for each critical point A_i, the K points p with the smallest
|p − A_i| among those within the influence distance, |p − A_i| − r_i ≤ ``influence``;
slots left empty (fewer than K points within influence) are inactive rows (J_o = 0,
B = :data:`~rnnctl.qp.obstacle_rows.INACTIVE`, as every row whose obstacle is absent).
The selection is compiled (:func:`nearest_k`): the points are sorted into a uniform grid
once per update (O(N)), and each critical point searches the cells around it, nearest
ring first, until no unvisited cell can hold a nearer point; the result is the exact K
nearest (tested against a full sort).

What this guarantees, at every tick and for every critical point A_i:

- every cloud point nearer to A_i than the K-th selected one, and within influence, has
  its row in the QP (nothing nearer is left out);
- a point p without a row is at least as far from A_i as the K-th selected point, whose
  row holds it at clearance ≥ d + margin (to first order in Δt, while QP (11) is
  feasible), or beyond the influence distance. So p can come closer than d to A_i only
  by moving, relative to A_i, more than that clearance minus d within one tick: its
  clearance at the next tick is ≥ d − (|Ȧ_i| + |ṗ|)·Δt (e.g. 1 mm at 1 m/s and 1 kHz),
  and from then on p is among the nearest and has a row. ``influence`` must exceed
  d + margin + (|Ȧ_i| + |ṗ|)·Δt for the same bound to hold for points entering from
  beyond it.

The points carry no identity between updates (a sensor's cloud is a fresh set each frame):
their velocities are measured ones (or zero), never estimated from successive clouds.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from rnnctl.exceptions import EmptyPointCloud, InvalidInput, InvalidObstacle, RnnctlError
from rnnctl.obstacles import reading
from rnnctl.obstacles.obstacle import Obstacle, nonnegative, positive
from rnnctl.obstacles.primitive import EXTERNAL, primitive
from rnnctl.obstacles.surfaces import Ball

#: Default number K of cloud points per critical point.
NEIGHBOURS = 8
#: Default influence distance [m] (clearance beyond which a point gets no row).
INFLUENCE = 0.3


@njit(cache=True)
def grid_shape(cloud):
    """A uniform grid over the cloud's bounding box, ~4 points per cell if spread evenly:
    (lower corner (3,) [m], cell size [m], cells per axis (3,) int64), at most 128 cells
    along an axis and 8N + 64 in all."""
    n = cloud.shape[0]
    lo, hi = _bounds(cloud)
    extent = np.maximum(hi - lo, 1e-9)
    cell = max(np.cbrt(extent[0] * extent[1] * extent[2] * 4.0 / n), extent.max() / 128.0, 1e-9)
    dims = np.empty(3, dtype=np.int64)
    while True:
        for k in range(3):
            dims[k] = int(np.floor(extent[k] / cell)) + 1
        if dims[0] * dims[1] * dims[2] <= 8 * n + 64:
            return lo, cell, dims
        cell *= 1.25


@njit(cache=True)
def _bounds(cloud):
    lo, hi = cloud[0].copy(), cloud[0].copy()
    for j in range(1, cloud.shape[0]):
        for k in range(3):
            lo[k] = min(lo[k], cloud[j, k])
            hi[k] = max(hi[k], cloud[j, k])
    return lo, hi


@njit(cache=True)
def grid_sort(cloud, lo, cell, dims, start, order):
    """Counting sort of the points by grid cell: cell k holds ``order[start[k]:start[k + 1]]``."""
    n = cloud.shape[0]
    ny, nz = dims[1], dims[2]
    cells = np.empty(n, dtype=np.int64)
    for k in range(start.shape[0]):
        start[k] = 0
    for j in range(n):
        ix = min(int((cloud[j, 0] - lo[0]) / cell), dims[0] - 1)
        iy = min(int((cloud[j, 1] - lo[1]) / cell), ny - 1)
        iz = min(int((cloud[j, 2] - lo[2]) / cell), nz - 1)
        c = (ix * ny + iy) * nz + iz
        cells[j] = c
        start[c + 1] += 1
    for k in range(1, start.shape[0]):
        start[k] += start[k - 1]
    fill = start[:-1].copy()
    for j in range(n):
        order[fill[cells[j]]] = j
        fill[cells[j]] += 1


@njit(cache=True)
def _visit(grid, c, A, limit, sq, best, i, count):
    """Offer the points of grid cell ``c`` to the sorted K best of critical point i."""
    cloud, velocity, dt, start, order = grid
    ax, ay, az = A
    K = sq.shape[0]
    for idx in range(start[c], start[c + 1]):
        j = order[idx]
        dx = ax - (cloud[j, 0] + velocity[j, 0] * dt)
        dy = ay - (cloud[j, 1] + velocity[j, 1] * dt)
        dz = az - (cloud[j, 2] + velocity[j, 2] * dt)
        s = dx * dx + dy * dy + dz * dz
        if s > limit or (count == K and s >= sq[K - 1]):
            continue
        slot = count if count < K else K - 1
        while slot > 0 and sq[slot - 1] > s:  # insertion into the sorted K best
            sq[slot] = sq[slot - 1]
            best[i, slot] = best[i, slot - 1]
            slot -= 1
        sq[slot] = s
        best[i, slot] = j
        if count < K:
            count += 1
    return count


@njit(cache=True)
def nearest_k(cloud, velocity, dt, points, radii, influence, out, best, lo, cell, dims, start, order):
    """The K nearest cloud points to each critical point, within the influence distance.

    The grid (:func:`grid_shape`, :func:`grid_sort`) is searched in rings of cells around
    A_i's cell, nearest first; the search stops when no unvisited cell can hold a point
    nearer than the K-th found (or within reach), so the result is exactly the K nearest.

    Args:
        cloud: Points p_k at their stamp, shape (N, 3) [m]; velocity: (N, 3) [m/s];
            dt: time since the stamp [s] (points move as p_k + v_k dt).
        points: Critical points A_i, (a, 3) [m]. radii: r_i, (a,) [m].
        influence: Largest clearance |p − A_i| − r_i that gets a row [m].
        out: (a, K, 10): distance (+inf: empty slot), unit normal from p to A_i, witness p,
            velocity of p; nearest first.
        best: (a, K) int64 scratch: the selected point indices (−1: empty).
        lo, cell, dims, start, order: The grid of the points at their stamp.
    """
    a, K = out.shape[0], out.shape[1]
    sq = np.empty(K)
    drift = 0.0  # the farthest a point has moved since the grid was built
    for j in range(cloud.shape[0]):
        v2 = velocity[j, 0] ** 2 + velocity[j, 1] ** 2 + velocity[j, 2] ** 2
        drift = max(drift, np.sqrt(v2) * abs(dt))
    nx_, ny_, nz_ = dims[0], dims[1], dims[2]
    for i in range(a):
        ax, ay, az = points[i, 0], points[i, 1], points[i, 2]
        reach = influence + radii[i]
        limit = reach * reach if reach > 0.0 else 0.0
        count = 0
        for k in range(K):
            best[i, k] = -1
            sq[k] = np.inf
        grid, A = (cloud, velocity, dt, start, order), (ax, ay, az)
        cx = int(np.floor((ax - lo[0]) / cell))
        cy = int(np.floor((ay - lo[1]) / cell))
        cz = int(np.floor((az - lo[2]) / cell))
        last = max(max(cx, nx_ - 1 - cx), max(max(cy, ny_ - 1 - cy), max(cz, nz_ - 1 - cz)))
        r = 0
        while r <= last:
            for ix in range(max(cx - r, 0), min(cx + r, nx_ - 1) + 1):
                for iy in range(max(cy - r, 0), min(cy + r, ny_ - 1) + 1):
                    base = (ix * ny_ + iy) * nz_
                    if abs(ix - cx) == r or abs(iy - cy) == r:
                        for iz in range(max(cz - r, 0), min(cz + r, nz_ - 1) + 1):
                            count = _visit(grid, base + iz, A, limit, sq, best, i, count)
                    else:
                        if 0 <= cz - r < nz_:
                            count = _visit(grid, base + cz - r, A, limit, sq, best, i, count)
                        if r > 0 and 0 <= cz + r < nz_:
                            count = _visit(grid, base + cz + r, A, limit, sq, best, i, count)
            bound = r * cell - drift  # every point in the rings beyond is at least this far
            if bound > 0.0 and (bound * bound > limit or (count == K and bound * bound >= sq[K - 1])):
                break
            r += 1
        for k in range(K):
            j = best[i, k]
            if j < 0:
                out[i, k, 0] = np.inf
                for c in range(1, 10):
                    out[i, k, c] = 0.0
                continue
            wx = cloud[j, 0] + velocity[j, 0] * dt
            wy = cloud[j, 1] + velocity[j, 1] * dt
            wz = cloud[j, 2] + velocity[j, 2] * dt
            dist = np.sqrt(sq[k])
            if dist > 1e-12:
                nx, ny, nz = (ax - wx) / dist, (ay - wy) / dist, (az - wz) / dist
            else:
                nx, ny, nz = 1.0, 0.0, 0.0
            out[i, k, 0] = dist
            out[i, k, 1], out[i, k, 2], out[i, k, 3] = nx, ny, nz
            out[i, k, 4], out[i, k, 5], out[i, k, 6] = wx, wy, wz
            out[i, k, 7], out[i, k, 8], out[i, k, 9] = velocity[j, 0], velocity[j, 1], velocity[j, 2]


@njit(cache=True)
def representatives(out, best, radii, prims):
    """Columns 1–3 of the cloud's K slots ``prims``: the distinct selected points of least
    clearance |p − A_i| − r_i over all critical points (the first slot's point repeated when
    fewer were selected); velocities 4–6 zero (the points are where they are at this tick)."""
    a, K = best.shape[0], best.shape[1]
    chosen = np.full(K, -1, dtype=np.int64)
    n = 0
    while n < K:
        pick, least = -1, np.inf
        for i in range(a):
            for k in range(K):
                j = best[i, k]
                if j < 0 or out[i, k, 0] - radii[i] >= least:
                    continue
                taken = False
                for c in range(n):
                    taken = taken or chosen[c] == j
                if not taken:
                    pick, least = i * K + k, out[i, k, 0] - radii[i]
        if pick < 0:
            break
        i, k = pick // K, pick % K
        chosen[n] = best[i, k]
        for c in range(3):
            prims[n, 1 + c] = out[i, k, 4 + c]
        n += 1
    for s in range(n, K):
        for c in range(3):
            prims[s, 1 + c] = prims[0, 1 + c]
    for s in range(K):
        for c in range(3):
            prims[s, 4 + c] = 0.0


class CloudGrid:
    """The grid of a cloud's points (built once per update), for :func:`nearest_k`."""

    def __init__(self, cloud: np.ndarray):
        self.lo, self.cell, self.dims = grid_shape(cloud)
        self.start = np.zeros(int(np.prod(self.dims)) + 1, dtype=np.int64)
        self.order = np.zeros(cloud.shape[0], dtype=np.int64)
        grid_sort(cloud, self.lo, self.cell, self.dims, self.start, self.order)

    def args(self) -> tuple:
        """The grid arguments of :func:`nearest_k`."""
        return self.lo, self.cell, self.dims, self.start, self.order


def _cloud(value, what: str, count: int | None = None) -> np.ndarray:
    """A finite (N, 3) array (N = ``count`` if given, else N >= 1)."""
    try:
        p = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidObstacle(
            f"{what} must be an (N, 3) array of numbers, got {type(value).__name__}"
        ) from exc
    if p.ndim == 2 and p.shape[0] == 0 or p.size == 0:
        raise EmptyPointCloud(f"{what} is empty: a point cloud needs at least one point")
    if p.ndim != 2 or p.shape[1] != 3 or (count is not None and p.shape[0] != count):
        want = "(N, 3)" if count is None else f"({count}, 3)"
        raise InvalidObstacle(f"{what} must have shape {want}, got shape {p.shape}")
    if np.isfinite(p.sum()):  # one pass; a NaN or inf anywhere makes the sum non-finite
        return np.ascontiguousarray(p)
    bad = ~np.isfinite(p).all(axis=1)  # (or the sum overflowed: then no row is bad)
    if bad.any():
        raise InvalidObstacle(
            f"{what} holds {int(bad.sum())} non-finite point(s), the first at index {int(np.argmax(bad))}"
        )
    return np.ascontiguousarray(p)


class PointCloud(Obstacle, kind="cloud"):
    """Obstacle points from a sensor, up to 10,000 measured; a·K rows (see the module).

    Args:
        points: The points, shape (N, 3) [m], N >= 1 (N may change at every update).
        neighbours: K, cloud points per critical point that get a row (>= 1).
        influence: Clearance [m] beyond which a point gets no row (> 0).
        velocity: Velocity of every point, shape (3,) or (N, 3) [m/s]; zero by default.
        margin: Distance added to d for these points [m] (:func:`~rnnctl.obstacles.noise_margin`).

    Raises:
        EmptyPointCloud: No point.
        InvalidObstacle: Wrong shape or non-finite values.
    """

    dim = 3
    external = True
    keeps_positions = True

    def __init__(self, points, neighbours: int = NEIGHBOURS, influence: float = INFLUENCE, velocity=None,
                 margin: float = 0.0):  # fmt: skip
        if isinstance(neighbours, bool) or not isinstance(neighbours, (int, np.integer)) or neighbours < 1:
            raise InvalidInput(f"point cloud neighbours must be an integer >= 1, got {neighbours!r}")
        self.neighbours = int(neighbours)
        self.influence = positive(influence, "point cloud influence")
        self.margin = nonnegative(margin, "point cloud margin")
        self.set_positions(points, velocity)
        self._prims = np.array([primitive(EXTERNAL, self.points[0], None, self.margin)] * self.neighbours)
        self._prims[:, 16:25] = np.eye(3).reshape(-1)
        self._best = np.zeros((0, self.neighbours), dtype=np.int64)

    @classmethod
    def from_table(cls, r) -> PointCloud:
        """``points`` (rows of 3 numbers) or ``file`` (an (N, 3) ``.npy`` beside the scenario),
        ``neighbours?``, ``influence?`` [m], ``velocity?``, ``margin?``."""
        if reading.one_of(r, "points") == "file":
            path = reading.file(r)
            if path.suffix != ".npy":
                raise r.error("file", f"expected a .npy file of (N, 3) points, got {str(path)!r}")
            try:
                points, key = np.load(path, allow_pickle=False), "file"
            except (OSError, ValueError, EOFError) as exc:
                raise r.error("file", f"cannot read {str(path)!r} as a .npy array: {exc}") from exc
        else:
            points, key = r.matrix("points", (3,)), "points"
        neighbours = r.integer("neighbours", NEIGHBOURS)
        influence = r.number("influence", INFLUENCE, "m", positive=True)
        velocity = reading.velocity(r)
        try:
            return cls(points, neighbours, influence, velocity, reading.margin(r))
        except RnnctlError as exc:
            raise r.error(key, str(exc)) from exc

    def fields(self) -> dict:
        """The points inline, K and the influence; a common velocity (per-point velocities
        are measured ones and are not written)."""
        out: dict = {
            "points": self.points.tolist(),
            "neighbours": self.neighbours,
            "influence": self.influence,
        }
        v = self.velocities
        if v.shape[0] and np.any(v != 0) and np.all(v == v[0]):
            out["velocity"] = v[0].tolist()
        return out

    def primitives(self) -> np.ndarray:
        return self._prims

    def surface(self, offset: float, view=None) -> Ball | None:
        """Drawn as its K representative points (markers, keep-out balls of radius d)."""
        return Ball(offset) if offset > 0 else None

    def set_positions(self, positions, velocities=None) -> None:
        """Replace the points (shape (N, 3) [m]) and their velocities ((3,) or (N, 3) [m/s]).

        Raises:
            EmptyPointCloud: No point.
            InvalidObstacle: Wrong shape or non-finite values.
        """
        self.assign(*self.validate(positions, velocities))

    def validate(self, positions, velocities=None) -> tuple[np.ndarray, np.ndarray]:
        """Checked (points (N, 3), velocities (N, 3)) for :meth:`assign`; raises as :meth:`set_positions`."""
        points = _cloud(positions, "point cloud positions")
        if velocities is None:
            zeros = getattr(self, "_zeros", None)
            if zeros is None or zeros.shape != points.shape:
                zeros = self._zeros = np.zeros_like(points)
            return points, zeros
        try:
            v = np.asarray(velocities, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InvalidObstacle(
                f"point cloud velocities must be numbers, got {type(velocities).__name__}"
            ) from exc
        if v.shape == (3,):
            v = np.broadcast_to(v, points.shape)
        return points, _cloud(v, "point cloud velocities", points.shape[0])

    def assign(self, points: np.ndarray, velocities: np.ndarray) -> None:
        """Take points and velocities that :meth:`validate` returned."""
        self.points, self.velocities = points, np.ascontiguousarray(velocities)
        self._grid = None  # built at the next tick that needs it

    def external_geometry(self, prims, points, radii, t, out) -> None:
        """The K nearest points per critical point (:func:`nearest_k`); ``prims`` are this
        cloud's slots in the problem (column 7: time of the last update). Their columns
        1–3 are set to the selected points nearest to any critical point (the points
        logged and measured by coal for this cloud)."""
        a = points.shape[0]
        if self._best.shape[0] != a:
            self._best = np.zeros((a, self.neighbours), dtype=np.int64)
        if self._grid is None:
            self._grid = CloudGrid(self.points)
        dt = float(t - prims[0, 7])
        nearest_k(self.points, self.velocities, dt, points, radii, self.influence, out, self._best,
                  *self._grid.args())  # fmt: skip
        representatives(out, self._best, radii, prims)

    def coal_geometries(self) -> list:
        import coal

        return [coal.Sphere(0.0) for _ in range(self.neighbours)]

    def __repr__(self) -> str:
        return (
            f"PointCloud({self.points.shape[0]} points, neighbours={self.neighbours}, "
            f"influence={self.influence}, margin={self.margin})"
        )
