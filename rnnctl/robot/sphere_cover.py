r"""Compiled kernels of the sphere cover: which balls hold which triangles, greedy set cover.

A ball (c, R) *holds* a triangle when its three vertices v satisfy |v − c| + m_v ≤ R, with
m_v the vertex's margin (how far the true surface may lie beyond the enclosing mesh): a
ball is convex, so it then holds the whole triangle and the true surface it stands for.
The vertices sit in a uniform grid (:func:`vertex_grid`), so a ball visits only the cells
it overlaps.

- :func:`incidence`: for every candidate ball, the triangles it holds (CSR arrays).
- :func:`greedy_cover`: the greedy set cover (Chvátal's ln-factor approximation): take the
  ball that holds the most uncovered area, until none adds any.
- :func:`prune` drops chosen balls that the others make redundant.
- :func:`assign` gives each triangle to the chosen ball where it reaches least beyond the
  ball's inscribed radius, and shrinks every ball to the triangles it keeps.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def vertex_grid(vertices, lo, cell, dims):
    """The grid cell of each vertex, as a flat index, shape (V,) (cells of size ``cell``)."""
    nv = vertices.shape[0]
    keys = np.empty(nv, dtype=np.int64)
    for i in range(nv):
        k = 0
        for a in range(3):
            j = int((vertices[i, a] - lo[a]) / cell)
            j = min(max(j, 0), dims[a] - 1)
            k = k * dims[a] + j
        keys[i] = k
    return keys


@njit(cache=True)
def _held(c, r, surface, grid, scratch, out_t, out_slack):
    """Triangles the ball (c, r) holds into ``out_t`` with their slack; returns how many.

    ``surface`` = (vertices, margin, tris, first_start, first_tris) with the vertices sorted
    by grid cell, ``grid`` = (lo, cell, dims, start): cell k holds the vertices
    ``start[k]:start[k + 1]``; ``scratch`` = (inside (V,) all False, reach (V,), touched (V,)).
    Slack: r less the largest |v − c| + m_v of the triangle's vertices [m].
    """
    vertices, margin, tris, first_start, first_tris = surface
    lo, cell, dims, start = grid
    inside, reach, touched = scratch
    cells = np.empty((2, 3), dtype=np.int64)
    for a in range(3):
        cells[0, a] = min(max(int((c[a] - r - lo[a]) / cell), 0), dims[a] - 1)
        cells[1, a] = min(max(int((c[a] + r - lo[a]) / cell), 0), dims[a] - 1)
    nt = 0
    for x in range(cells[0, 0], cells[1, 0] + 1):
        for y in range(cells[0, 1], cells[1, 1] + 1):
            for z in range(cells[0, 2], cells[1, 2] + 1):
                k = (x * dims[1] + y) * dims[2] + z
                for v in range(start[k], start[k + 1]):
                    room = r - margin[v]
                    if room < 0.0:
                        continue
                    d2 = (
                        (vertices[v, 0] - c[0]) ** 2
                        + (vertices[v, 1] - c[1]) ** 2
                        + (vertices[v, 2] - c[2]) ** 2
                    )
                    if d2 <= room * room:
                        inside[v] = True
                        reach[v] = np.sqrt(d2) + margin[v]
                        touched[nt] = v
                        nt += 1
    n = 0
    for j in range(nt):
        v = touched[j]
        for s in range(first_start[v], first_start[v + 1]):
            t = first_tris[s]
            a, b = tris[t, 1], tris[t, 2]
            if inside[a] and inside[b]:
                out_t[n] = t
                out_slack[n] = r - max(reach[v], max(reach[a], reach[b]))
                n += 1
    for j in range(nt):
        inside[touched[j]] = False
    return n


@njit(cache=True)
def incidence(surface, grid, centres, radii):
    """For each ball (centres[i], radii[i]), the triangles it holds: CSR (start (C + 1,), inc (nnz,)).

    Args:
        surface: (vertices (V, 3) [m], margin (V,) [m], tris (T, 3), first_start (V + 1,),
            first_tris (T,)): vertices sorted by grid cell, triangles by their first vertex
            in CSR form.
        grid: (lo (3,), cell, dims (3,), start (ncells + 1,)): cell k holds the vertices
            ``start[k]:start[k + 1]``.
        centres: Candidate centres, shape (C, 3) [m].
        radii: Their radii, shape (C,) [m].
    """
    nv, nt = surface[0].shape[0], surface[2].shape[0]
    scratch = (np.zeros(nv, dtype=np.bool_), np.zeros(nv), np.empty(nv, dtype=np.int64))
    out_t, out_slack = np.empty(nt, dtype=np.int64), np.empty(nt)
    nc = centres.shape[0]
    inc_start = np.zeros(nc + 1, dtype=np.int64)
    inc = np.empty(max(1024, 64 * nc), dtype=np.int32)
    nnz = 0
    for i in range(nc):
        n = _held(centres[i], radii[i], surface, grid, scratch, out_t, out_slack)
        if nnz + n > inc.shape[0]:
            grown = np.empty(max(2 * inc.shape[0], nnz + n), dtype=np.int32)
            grown[:nnz] = inc[:nnz]
            inc = grown
        inc[nnz : nnz + n] = out_t[:n]
        nnz += n
        inc_start[i + 1] = nnz
    return inc_start, inc[:nnz].copy()


@njit(cache=True)
def _transpose(nt, inc_start, inc):
    """The balls holding each triangle (CSR)."""
    nc = inc_start.shape[0] - 1
    t_start = np.zeros(nt + 1, dtype=np.int64)
    for s in range(inc.shape[0]):
        t_start[inc[s] + 1] += 1
    for t in range(nt):
        t_start[t + 1] += t_start[t]
    fill = t_start[:-1].copy()
    t_inc = np.empty(inc.shape[0], dtype=np.int32)
    for i in range(nc):
        for s in range(inc_start[i], inc_start[i + 1]):
            t = inc[s]
            t_inc[fill[t]] = i
            fill[t] += 1
    return t_start, t_inc


@njit(cache=True)
def greedy_cover(weight, covered, inc_start, inc):
    """Greedy set cover: indices of the balls chosen, in order; ``covered`` (T,) is updated in place.

    Each ball's gain (the uncovered weight it holds) is kept exact: covering a triangle
    takes its weight off every ball that holds it.

    Args:
        weight: Per triangle, > 0 (its area, with a floor), shape (T,).
        covered: Per triangle, True where already held (left as is); set for those the
            chosen balls hold.
        inc_start, inc: :func:`incidence` of the candidates.
    """
    nc, nt = inc_start.shape[0] - 1, weight.shape[0]
    t_start, t_inc = _transpose(nt, inc_start, inc)
    gains = np.zeros(nc)
    for i in range(nc):
        for s in range(inc_start[i], inc_start[i + 1]):
            if not covered[inc[s]]:
                gains[i] += weight[inc[s]]
    chosen = []
    while True:
        best = np.argmax(gains)
        if gains[best] <= 0.0:
            break
        exact = 0.0
        for s in range(inc_start[best], inc_start[best + 1]):
            if not covered[inc[s]]:
                exact += weight[inc[s]]
        gains[best] = 0.0
        if exact <= 0.0:  # rounding left a positive gain on an exhausted ball
            continue
        chosen.append(best)
        for s in range(inc_start[best], inc_start[best + 1]):
            t = inc[s]
            if covered[t]:
                continue
            covered[t] = True
            for u in range(t_start[t], t_start[t + 1]):
                gains[t_inc[u]] -= weight[t]
    return np.array(chosen, dtype=np.int64)


@njit(cache=True)
def prune(nt, inc_start, inc, chosen):
    """Drop chosen balls whose every triangle another chosen ball holds (latest first)."""
    count = np.zeros(nt, dtype=np.int64)
    for i in chosen:
        for s in range(inc_start[i], inc_start[i + 1]):
            count[inc[s]] += 1
    keep = np.ones(chosen.shape[0], dtype=np.bool_)
    for k in range(chosen.shape[0] - 1, -1, -1):
        i = chosen[k]
        redundant = True
        for s in range(inc_start[i], inc_start[i + 1]):
            if count[inc[s]] < 2:
                redundant = False
                break
        if redundant:
            keep[k] = False
            for s in range(inc_start[i], inc_start[i + 1]):
                count[inc[s]] -= 1
    return chosen[keep]


@njit(cache=True)
def assign(nt, surface, grid, centres, radii, depth, chosen):
    """Each triangle to the chosen ball where it reaches least beyond the ball's depth; shrunk radii.

    Args:
        nt: Number of triangles.
        surface, grid: As for :func:`incidence`.
        centres, radii: The candidates (full radii) [m].
        depth: Candidate inscribed radii −sd(centre) [m], shape (C,) (negative outside).
        chosen: The candidates chosen, shape (S,).

    Returns:
        (radii (S,) [m], owner (T,): the index into ``chosen`` each triangle went to, −1 if
        none holds it). A triangle at distance ``need`` from ball i reaches need − depth[i]
        beyond the ball inscribed there; the owner minimises that, so the largest of these
        over all triangles, the bound on the overhang, is as small as the chosen centres allow.
    """
    nv = surface[0].shape[0]
    scratch = (np.zeros(nv, dtype=np.bool_), np.zeros(nv), np.empty(nv, dtype=np.int64))
    out_t, out_slack = np.empty(nt, dtype=np.int64), np.empty(nt)
    best = np.full(nt, np.inf)
    need_best = np.zeros(nt)
    owner = np.full(nt, -1, dtype=np.int64)
    for k in range(chosen.shape[0]):
        i = chosen[k]
        n = _held(centres[i], radii[i], surface, grid, scratch, out_t, out_slack)
        for j in range(n):
            t = out_t[j]
            need = radii[i] - out_slack[j]
            cost = need - depth[i]
            if cost < best[t]:
                best[t] = cost
                need_best[t] = need
                owner[t] = k
    out = np.zeros(chosen.shape[0])
    for t in range(nt):
        if owner[t] >= 0:
            out[owner[t]] = max(out[owner[t]], need_best[t])
    return out, owner
