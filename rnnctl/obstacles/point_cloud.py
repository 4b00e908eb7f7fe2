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
#: The velocities of a cloud given none: (0, 3), every point at rest.
_NO_VELOCITY = np.zeros((0, 3))


#: Points per cell the grids aim at (cubic cells over the axes the points span).
PER_CELL = 4.0
#: A cell holding more points than this gets a grid of its own (up to :data:`DEPTH` levels).
LEAF_MAX = 32
#: Levels of refinement below the top grid.
DEPTH = 3
#: Slot kinds (a slot is one grid cell): a list of points; a list of identical points (same
#: position and velocity); a value >= 0 is the node (grid) refining the cell.
LEAF, SAME = -1, -2


@njit(cache=True)
def _cell_size(lo, hi, count):
    """Cell size [m] and cells per axis for ``count`` points in the box [lo, hi] (3,): about
    :data:`PER_CELL` points per cell over the axes the box spans (a flat cloud gets a 2-D
    grid, a line a 1-D one, a single position one cell), at most 4·count/PER_CELL + 8 cells."""
    target = max(count / PER_CELL, 1.0)
    e = np.empty(3)
    for k in range(3):
        e[k] = max(hi[k] - lo[k], 0.0)
    s = np.sort(e)[::-1]  # largest extent first
    cell = 0.0
    for axes in (3, 2, 1):
        prod = 1.0
        for k in range(axes):
            prod *= s[k]
        if prod <= 0.0:
            continue
        c = (prod / target) ** (1.0 / axes)
        if axes == 1 or c <= s[axes - 1]:  # the thinnest spanned axis is at least a cell wide
            cell = c
            break
    dims = np.ones(3, dtype=np.int64)
    if cell <= 0.0:
        return 1.0, dims
    while True:
        total = 1
        for k in range(3):
            dims[k] = int(e[k] / cell) + 1
            total *= dims[k]
        if total <= 4.0 * target + 8.0:
            return cell, dims
        cell *= 1.25


@njit(cache=True)
def ingest(src, dst, lohi):
    """Copy the points ``src`` (N, 3), any layout, into ``dst`` (N, 3) and bound them: their
    lower and upper corners into ``lohi`` (2, 3).

    Returns:
        The first row holding a NaN or an inf, or −1.
    """
    lx = ly = lz = np.inf
    hx = hy = hz = -np.inf
    s = 0.0  # NaN and inf propagate through x·0 (cheaper than a test per value)
    for j in range(src.shape[0]):
        x, y, z = src[j, 0], src[j, 1], src[j, 2]
        dst[j, 0], dst[j, 1], dst[j, 2] = x, y, z
        s += x * 0.0 + y * 0.0 + z * 0.0
        lx = x if x < lx else lx
        ly = y if y < ly else ly
        lz = z if z < lz else lz
        hx = x if x > hx else hx
        hy = y if y > hy else hy
        hz = z if z > hz else hz
    lohi[0, 0], lohi[0, 1], lohi[0, 2], lohi[1, 0], lohi[1, 1], lohi[1, 2] = lx, ly, lz, hx, hy, hz
    if s == 0.0:
        return -1
    for j in range(src.shape[0]):
        if not (np.isfinite(src[j, 0]) and np.isfinite(src[j, 1]) and np.isfinite(src[j, 2])):
            return j
    return -1


@njit(cache=True)
def _bucket(pts, src_i, b, e, lo, cell, dims, slot0, slots, dst_i, cellof, fill):
    """Counting sort of the points ``src_i[b:e]`` (rows of ``pts``; ``src_i`` empty: rows
    b:e themselves) by cell of the grid (lo, cell, dims) into ``dst_i[b:e]``: cell c
    becomes slot ``slot0 + c``, the range ``dst_i[slots[slot0 + c, 1]:slots[slot0 + c, 2]]``.

    The histogram and the scatter go through the points in four interleaved streams: a
    sensor's points come in scan order, several in a row falling in one cell, and one
    stream would wait on each increment of that cell's counter."""
    nx1, ny, nz = dims[0] - 1, dims[1], dims[2]
    ny1, nz1 = ny - 1, nz - 1
    ncell = dims[0] * ny * nz
    inv = 1.0 / cell  # a rounding of the index is covered by the search's slack
    lx, ly, lz = lo[0], lo[1], lo[2]
    direct = src_i.shape[0] == 0
    if direct:  # the top grid: rows in order (a loop of its own, without the indirection)
        for k in range(b, e):  # x >= lo: truncation is the floor (and 0 for a rounding below)
            ix = np.int64((pts[k, 0] - lx) * inv)
            iy = np.int64((pts[k, 1] - ly) * inv)
            iz = np.int64((pts[k, 2] - lz) * inv)
            ix = ix if ix < nx1 else nx1
            iy = iy if iy < ny1 else ny1
            iz = iz if iz < nz1 else nz1
            cellof[k] = (ix * ny + iy) * nz + iz
    else:
        for k in range(b, e):
            j = src_i[k]
            ix = np.int64((pts[j, 0] - lx) * inv)
            iy = np.int64((pts[j, 1] - ly) * inv)
            iz = np.int64((pts[j, 2] - lz) * inv)
            ix = ix if ix < nx1 else nx1
            iy = iy if iy < ny1 else ny1
            iz = iz if iz < nz1 else nz1
            cellof[k] = (ix * ny + iy) * nz + iz
    for c in range(ncell):
        fill[c] = 0
    q = (e - b) // 4
    for k in range(b, b + q):
        fill[cellof[k]] += 1
        fill[cellof[k + q]] += 1
        fill[cellof[k + 2 * q]] += 1
        fill[cellof[k + 3 * q]] += 1
    for k in range(b + 4 * q, e):
        fill[cellof[k]] += 1
    run = b
    for c in range(ncell):
        count = fill[c]
        slots[slot0 + c, 0], slots[slot0 + c, 1], slots[slot0 + c, 2] = LEAF, run, run + count
        fill[c] = run
        run += count
    for k0 in range(b, b + q):
        for k in (k0, k0 + q, k0 + 2 * q, k0 + 3 * q):
            c = cellof[k]
            row = fill[c]
            fill[c] = row + 1
            dst_i[row] = k
    for k in range(b + 4 * q, e):
        c = cellof[k]
        row = fill[c]
        fill[c] = row + 1
        dst_i[row] = k
    if not direct:  # dst_i holds positions k in src_i: map them to rows
        for k in range(b, e):
            dst_i[k] = src_i[dst_i[k]]


def capacity(n: int) -> tuple[int, int, int]:
    """Sizes of an index of n points: (grids, slots, cells of one grid) at most."""
    nodes = 1 + DEPTH * (n // (LEAF_MAX + 1) + 1)
    cells = int(4.0 * n / PER_CELL + 8.0) + 1
    return nodes, (DEPTH + 1) * cells + 8 * nodes + 8, cells


class IndexBuffers:
    """The arrays of one index of up to ``n`` points (:func:`build_into` fills them), kept
    by a cloud between updates: a fresh cloud allocates nothing."""

    def __init__(self, n: int):
        nodes, slots, cells = capacity(n)
        self.n = n
        self.pts, self.lohi = np.empty((n, 3)), np.empty((2, 3))
        self.idx, self.cellof = np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64)
        self.fill = np.empty(cells, dtype=np.int64)
        self.slots = np.empty((slots, 3), dtype=np.int64)
        self.node_f, self.node_i = np.empty((nodes, 7)), np.empty((nodes, 4), dtype=np.int64)

    def build(self, vel: np.ndarray) -> tuple:
        """The index of ``self.pts`` (bounded in ``self.lohi``) for :func:`nearest_k`."""
        nodes, used, vmax, slack = build_into(self.pts, vel, self.lohi, self.idx, self.cellof, self.fill,
                                              self.slots, self.node_f, self.node_i)  # fmt: skip
        return (
            self.pts,
            vel,
            self.idx,
            self.node_f[:nodes],
            self.node_i[:nodes],
            self.slots[:used],
            vmax,
            slack,
        )


def build_index(pts: np.ndarray, vel: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple:
    """The search index of a cloud (:func:`build_into` on arrays of its own)."""
    buf = IndexBuffers(pts.shape[0])
    buf.pts[:], buf.lohi[0], buf.lohi[1] = pts, lo, hi
    return buf.build(vel)


@njit(cache=True)
def build_into(pts, vel, lohi, idx, cellof, fill, slots, node_f, node_i):
    """The search index of a cloud: a uniform grid over its bounding box, cells of more than
    :data:`LEAF_MAX` points refined by grids over their own points (:data:`DEPTH` levels), a
    cell of identical points (position and velocity) marked :data:`SAME`. O(N) per level: a
    counting sort per grid, no comparison sort; the points themselves are not moved.

    Args:
        pts: Points at their stamp, shape (N, 3) [m], N >= 1, finite, C-contiguous.
        vel: Their velocities, shape (N, 3) [m/s], or (0, 3): all zero.
        lohi: The points' bounding box (2, 3) [m] (:func:`ingest`).
        idx, cellof, fill, slots, node_f, node_i: Arrays sized by :func:`capacity`, filled:
            idx (N,): rows of ``pts`` in cell order; node_f (M, 7): lower corner, cell size
            and upper corner of each grid (a cell's box is clipped to the corners, which
            bound the grid's points); node_i (M, 4): cells per axis and first slot; slots
            (S, 3): kind (:data:`LEAF`, :data:`SAME` or a node), first and end position in
            ``idx``. cellof, fill: scratch.

    Returns:
        (grids M, slots S, the largest speed [m/s], slack [m]: a bound on the rounding of
        cell indices). Only scalars: a compiled function returning arrays boxes each
        (unpickling its dtype), which costs microseconds a call.
    """
    n = pts.shape[0]
    vmax = 0.0
    for j in range(vel.shape[0]):
        v2 = vel[j, 0] * vel[j, 0] + vel[j, 1] * vel[j, 1] + vel[j, 2] * vel[j, 2]
        vmax = v2 if v2 > vmax else vmax
    big = 0.0
    lo, hi = lohi[0], lohi[1]
    for k in range(3):
        big = max(big, abs(lo[k]), abs(hi[k]))
    lo, hi = lohi[0], lohi[1]
    max_nodes, max_slots = node_f.shape[0], slots.shape[0]
    cell, dims = _cell_size(lo, hi, n)
    node_f[0, :3], node_f[0, 3], node_f[0, 4:] = lo, cell, hi
    node_i[0, :3], node_i[0, 3] = dims, 0
    _bucket(pts, idx[:0], 0, n, lo, cell, dims, 0, slots, idx, cellof, fill)
    nodes = 1
    used = dims[0] * dims[1] * dims[2]
    level_begin, level_end = 0, used  # the slots of the current level
    tmp = idx[:0]  # a copy of a refined cell's positions (made on first use)
    moving = vmax > 0.0
    for depth in range(DEPTH + 1):
        for s in range(level_begin, level_end):
            b, e = slots[s, 1], slots[s, 2]
            if e - b <= LEAF_MAX:
                continue
            same = True
            j0 = idx[b]
            clo, chi = pts[j0].copy(), pts[j0].copy()
            for q in range(b + 1, e):
                j = idx[q]
                for k in range(3):
                    x = pts[j, k]
                    clo[k] = min(clo[k], x)
                    chi[k] = max(chi[k], x)
                    same = same and x == pts[j0, k] and (not moving or vel[j, k] == vel[j0, k])
            if same:
                slots[s, 0] = SAME
                continue
            if depth == DEPTH:
                continue
            cell, dims = _cell_size(clo, chi, e - b)
            ncell = dims[0] * dims[1] * dims[2]
            if ncell == 1 or used + ncell > max_slots or nodes == max_nodes:
                continue
            if tmp.shape[0] == 0:
                tmp = idx.copy()
            else:
                tmp[b:e] = idx[b:e]
            node_f[nodes, :3], node_f[nodes, 3], node_f[nodes, 4:] = clo, cell, chi
            node_i[nodes, :3], node_i[nodes, 3] = dims, used
            _bucket(pts, tmp, b, e, clo, cell, dims, used, slots, idx, cellof, fill)
            slots[s, 0] = nodes
            nodes += 1
            used += ncell
        level_begin, level_end = level_end, used
        if level_begin == level_end:
            break
    slack = 1e-12 * (1.0 + big)
    return nodes, used, np.sqrt(vmax), slack


@njit(cache=True, inline="always")
def _gap(ax, ay, az, node, cell, ix, iy, iz):
    """Distance [m] from A to the box of cell (ix, iy, iz) of a grid (``node``: its row of
    ``node_f``), clipped to the box of the grid's points."""
    g2 = 0.0
    for k in range(3):
        x = ax if k == 0 else (ay if k == 1 else az)
        i = ix if k == 0 else (iy if k == 1 else iz)
        a = node[k] + i * cell
        b = a + cell
        b = b if b < node[4 + k] else node[4 + k]
        if x < a:
            g2 += (a - x) * (a - x)
        elif x > b:
            g2 += (x - b) * (x - b)
    return np.sqrt(g2)


@njit(cache=True, inline="always")
def _scan(pts, vel, idx, b, e, same, moving, ax, ay, az, dt, limit, sq, best, i, count):
    """Offer the points ``idx[b:e]`` to the sorted K best (``sq``, ``best[i]``) of A."""
    K = sq.shape[0]
    for q in range(b, e):
        k = idx[q]
        if moving:
            dx = ax - (pts[k, 0] + vel[k, 0] * dt)
            dy = ay - (pts[k, 1] + vel[k, 1] * dt)
            dz = az - (pts[k, 2] + vel[k, 2] * dt)
        else:
            dx, dy, dz = ax - pts[k, 0], ay - pts[k, 1], az - pts[k, 2]
        d2 = dx * dx + dy * dy + dz * dz
        if d2 > limit or (count == K and d2 >= sq[K - 1]):
            if same:
                break  # the same distance for every point of the cell
            continue
        slot = count if count < K else K - 1
        while slot > 0 and sq[slot - 1] > d2:  # insertion into the sorted K best
            sq[slot] = sq[slot - 1]
            best[i, slot] = best[i, slot - 1]
            slot -= 1
        sq[slot] = d2
        best[i, slot] = k
        if count < K:
            count += 1
    return count


@njit(cache=True)
def _visit(index, s, A, dt, limit, margin, sq, best, i, count, stack):
    """Offer the points of a refined slot ``s`` (through its grids) to the sorted K best of
    critical point i; ``margin`` is subtracted from every cell's distance (drift, rounding)."""
    pts, vel, idx, node_f, node_i, slots = index[0], index[1], index[2], index[3], index[4], index[5]
    ax, ay, az = A[0], A[1], A[2]
    K = sq.shape[0]
    moving = index[6] > 0.0
    stack[0] = s
    top = 1
    while top > 0:
        top -= 1
        s = stack[top]
        kind, b, e = slots[s, 0], slots[s, 1], slots[s, 2]
        if kind >= 0:  # a refined cell: its own grid's cells, those that can hold a nearer point
            node, cell = node_f[kind], node_f[kind, 3]
            nx_, ny_, nz_, first = node_i[kind, 0], node_i[kind, 1], node_i[kind, 2], node_i[kind, 3]
            for ix in range(nx_):
                for iy in range(ny_):
                    for iz in range(nz_):
                        c = first + (ix * ny_ + iy) * nz_ + iz
                        if slots[c, 2] == slots[c, 1]:
                            continue
                        g = _gap(ax, ay, az, node, cell, ix, iy, iz) - margin
                        if g > 0.0 and (g * g > limit or (count == K and g * g >= sq[K - 1])):
                            continue
                        stack[top] = c
                        top += 1
            continue
        count = _scan(pts, vel, idx, b, e, kind == SAME, moving, ax, ay, az, dt, limit, sq, best, i, count)
    return count


@njit(cache=True)
def nearest_k(index, dt, points, radii, influence, out, best):
    """The K nearest cloud points to each critical point, within the influence distance.

    The top grid of :func:`build_index` is searched in rings of cells around the cell
    nearest A_i, nearest ring first; a cell (or a refining grid's cell) is opened only if
    its box can hold a point nearer than the K-th found and within reach, and the search
    stops when the region beyond the rings visited cannot (its distance from A_i is exact,
    A_i inside the grid's box or not). So the result is exactly the K nearest, at a cost
    that follows the points near A_i, not the grid's size: a point 0.3 m above a flat table
    opens a few cells.

    Args:
        index: :func:`build_index` of the points at their stamp (they move as p_k + v_k dt).
        dt: Time since the stamp [s].
        points: Critical points A_i, (a, 3) [m]. radii: r_i, (a,) [m].
        influence: Largest clearance |p − A_i| − r_i that gets a row [m].
        out: (a, K, 10): distance (+inf: empty slot), unit normal from p to A_i, witness p,
            velocity of p; nearest first.
        best: (a, K) int64: the selected points' indices in the cloud (−1: empty).
    """
    pts, vel, idx, node_f, node_i, slots, vmax, slack = index
    a, K = out.shape[0], out.shape[1]
    sq = np.empty(K)
    pick = np.empty((a, K), dtype=np.int64)
    stack = np.empty(slots.shape[0] + 1, dtype=np.int64)
    margin = vmax * abs(dt) + slack  # how far a point may be from its cell's box
    top_node, lo, hi, cell = node_f[0], node_f[0, :3], node_f[0, 4:], node_f[0, 3]
    moving = vmax > 0.0
    nx_, ny_, nz_ = node_i[0, 0], node_i[0, 1], node_i[0, 2]
    n_ = (nx_, ny_, nz_)
    A, c, outk = np.empty(3), np.empty(3, dtype=np.int64), np.empty(3)
    for i in range(a):
        A[0], A[1], A[2] = points[i, 0], points[i, 1], points[i, 2]
        ax, ay, az = A[0], A[1], A[2]
        reach = influence + radii[i]
        limit = reach * reach if reach > 0.0 else 0.0
        count = 0
        for k in range(K):
            pick[i, k] = -1
            sq[k] = np.inf
        out2 = 0.0  # squared distance from A to the box of the points, and per axis
        for k in range(3):
            c[k] = min(max(int(np.floor((A[k] - lo[k]) / cell)), 0), n_[k] - 1)
            outk[k] = 0.0
            if A[k] < lo[k]:
                outk[k] = lo[k] - A[k]
            elif A[k] > hi[k]:
                outk[k] = A[k] - hi[k]
            out2 += outk[k] ** 2
        g = np.sqrt(out2) - margin
        if g > 0.0 and g * g > limit:
            r = -1  # the whole cloud is out of reach
        else:
            r = 0
        while r >= 0:
            for ix in range(max(c[0] - r, 0), min(c[0] + r, nx_ - 1) + 1):
                for iy in range(max(c[1] - r, 0), min(c[1] + r, ny_ - 1) + 1):
                    shell = abs(ix - c[0]) == r or abs(iy - c[1]) == r
                    for iz in range(max(c[2] - r, 0), min(c[2] + r, nz_ - 1) + 1):
                        if not shell and abs(iz - c[2]) != r:
                            continue
                        s = (ix * ny_ + iy) * nz_ + iz
                        kind, b, e = slots[s, 0], slots[s, 1], slots[s, 2]
                        if e == b:
                            continue
                        g = _gap(ax, ay, az, top_node, cell, ix, iy, iz) - margin
                        if g > 0.0 and (g * g > limit or (count == K and g * g >= sq[K - 1])):
                            continue
                        if kind < 0:
                            count = _scan(pts, vel, idx, b, e, kind == SAME, moving, ax, ay, az, dt, limit,
                                          sq, pick, i, count)  # fmt: skip
                        else:
                            count = _visit(index, s, A, dt, limit, margin, sq, pick, i, count, stack)
            # every cell beyond ring r lies in a slab of the grid's box beyond a face of the
            # rings visited: the nearest such slab bounds every point not yet seen
            bound2 = np.inf
            for k in range(3):
                if c[k] + r < n_[k] - 1:
                    gk = max(lo[k] + (c[k] + r + 1) * cell - A[k], 0.0)
                    bound2 = min(bound2, out2 - outk[k] ** 2 + gk * gk)
                if c[k] - r > 0:
                    gk = max(A[k] - (lo[k] + (c[k] - r) * cell), 0.0)
                    bound2 = min(bound2, out2 - outk[k] ** 2 + gk * gk)
            if bound2 == np.inf:
                break  # every cell visited
            g = np.sqrt(bound2) - margin
            if g > 0.0 and (g * g > limit or (count == K and g * g >= sq[K - 1])):
                break
            r += 1
        for k in range(K):
            p = pick[i, k]
            if p < 0:
                best[i, k] = -1
                out[i, k, 0] = np.inf
                for col in range(1, 10):
                    out[i, k, col] = 0.0
                continue
            best[i, k] = p
            vx, vy, vz = (vel[p, 0], vel[p, 1], vel[p, 2]) if vel.shape[0] else (0.0, 0.0, 0.0)
            wx, wy, wz = pts[p, 0] + vx * dt, pts[p, 1] + vy * dt, pts[p, 2] + vz * dt
            dist = np.sqrt(sq[k])
            if dist > 1e-12:
                nx, ny, nz = (ax - wx) / dist, (ay - wy) / dist, (az - wz) / dist
            else:
                nx, ny, nz = 1.0, 0.0, 0.0
            out[i, k, 0] = dist
            out[i, k, 1], out[i, k, 2], out[i, k, 3] = nx, ny, nz
            out[i, k, 4], out[i, k, 5], out[i, k, 6] = wx, wy, wz
            out[i, k, 7], out[i, k, 8], out[i, k, 9] = vx, vy, vz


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
    """The search index of a cloud's points (:func:`build_index`), for :func:`nearest_k`.

    Args:
        cloud: Points, shape (N, 3) [m], finite, N >= 1.
        velocity: Their velocities, (N, 3) or (3,) [m/s]; zero by default.
    """

    def __init__(self, cloud: np.ndarray, velocity: np.ndarray | None = None):
        cloud = np.asarray(cloud, dtype=float)
        buf = IndexBuffers(cloud.shape[0])
        bad = ingest(cloud, buf.pts, buf.lohi)
        if bad >= 0:
            raise InvalidObstacle(f"point cloud point {bad} is not finite")
        vel = (
            np.zeros((0, 3))
            if velocity is None
            else np.ascontiguousarray(np.broadcast_to(np.asarray(velocity, dtype=float), cloud.shape))
        )
        #: The tuple :func:`nearest_k` takes.
        self.index = buf.build(vel)

    @property
    def shape(self) -> tuple[int, int, int]:
        """Cells per axis of the top grid."""
        return tuple(int(x) for x in self.index[4][0, :3])

    @property
    def refined(self) -> int:
        """Number of cells refined by grids of their own."""
        return int(self.index[3].shape[0] - 1)


def _array(value, what: str) -> np.ndarray:
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidObstacle(
            f"{what} must be an (N, 3) array of numbers, got {type(value).__name__}"
        ) from exc


def _shape(p: np.ndarray, what: str, count: int | None = None) -> None:
    """Refuse anything but (N, 3) (N = ``count`` if given, else N >= 1)."""
    if p.ndim == 2 and p.shape[0] == 0 or p.size == 0:
        raise EmptyPointCloud(f"{what} is empty: a point cloud needs at least one point")
    if p.ndim != 2 or p.shape[1] != 3 or (count is not None and p.shape[0] != count):
        want = "(N, 3)" if count is None else f"({count}, 3)"
        raise InvalidObstacle(f"{what} must have shape {want}, got shape {p.shape}")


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

    def validate(self, positions, velocities=None) -> tuple[np.ndarray, np.ndarray, tuple]:
        """Checked points and velocities and their search index, for :meth:`assign` (the
        obstacle is not changed); raises as :meth:`set_positions`.

        The points are copied (a caller may reuse its buffer for the next frame) in the one
        compiled pass that checks them, and indexed (:func:`build_index`): O(N), no sort.
        """
        p = _array(positions, "point cloud positions")
        _shape(p, "point cloud positions")
        n = p.shape[0]
        spare = self.__dict__.get("_spare")  # two sets of buffers in turn: no allocation per frame
        buf = spare if spare is not None and spare.n == n else IndexBuffers(n)
        bad = ingest(p, buf.pts, buf.lohi)
        if bad >= 0:
            raise InvalidObstacle(f"point cloud positions hold a non-finite point, the first at index {bad}")
        if velocities is None:
            vel = _NO_VELOCITY
        else:
            v = _array(velocities, "point cloud velocities")
            if v.shape == (3,):
                v = np.broadcast_to(v, (n, 3))
            _shape(v, "point cloud velocities", n)
            vel = np.empty((n, 3))
            if ingest(v, vel, np.empty((2, 3))) >= 0:
                raise InvalidObstacle(
                    f"point cloud velocities hold a non-finite velocity, the first at index "
                    f"{int(np.argmax(~np.isfinite(v).all(axis=1)))}"
                )
        self._staged = buf
        return buf.pts, vel, buf.build(vel)

    def assign(self, points: np.ndarray, velocities: np.ndarray, index: tuple | None = None) -> None:
        """Take what :meth:`validate` returned (points (N, 3), velocities (N, 3) or (0, 3):
        zero, and their index)."""
        staged = self.__dict__.get("_staged")
        if index is None or staged is None or staged.pts is not points:
            index = CloudGrid(points, velocities if velocities.size else None).index
            staged = None
        self.points, self._velocities = index[0], velocities
        #: The search index (:func:`build_index`), built by :meth:`validate`: a tick only searches it.
        self.index = index
        current = self.__dict__.get("_buffers")
        self._buffers, self._spare, self._staged = staged, current, None

    @property
    def velocities(self) -> np.ndarray:
        """Velocity of every point, shape (N, 3) [m/s]."""
        v = self._velocities
        return v if v.shape[0] else np.zeros_like(self.points)

    def external_geometry(self, prims, points, radii, t, out) -> None:
        """The K nearest points per critical point (:func:`nearest_k`); ``prims`` are this
        cloud's slots in the problem (column 7: time of the last update). Their columns
        1–3 are set to the selected points nearest to any critical point (the points
        logged and measured by coal for this cloud)."""
        a = points.shape[0]
        if self._best.shape[0] != a:
            self._best = np.zeros((a, self.neighbours), dtype=np.int64)
        dt = float(t - prims[0, 7])
        nearest_k(self.index, dt, points, radii, self.influence, out, self._best)
        representatives(out, self._best, radii, prims)

    def coal_geometries(self) -> list:
        import coal

        return [coal.Sphere(0.0) for _ in range(self.neighbours)]

    def __repr__(self) -> str:
        return (
            f"PointCloud({self.points.shape[0]} points, neighbours={self.neighbours}, "
            f"influence={self.influence}, margin={self.margin})"
        )
