r"""Pair inequalities J_o θ̇ ≤ B of (7)–(9), for any pair of bodies (A, B).

A is a robot body (a critical sphere: centre A_i, radius r_i, Jacobian J_ai of (6)); B is an
obstacle primitive j (the paper's (8)–(9): no Jacobian, velocity Ȯ_j), or another robot
sphere k on a link the self-collision pairs allow (Jacobian J_ak). With n the unit vector
from B towards A (the gradient of their distance) and D the margin beyond the kept
distance,

.. math::

    -n^T (J_A - J_B)\,\dot\theta \le \mathrm{sgn}(D)\, g_{\Delta t}(|D|) - n^T \dot O_B

with J_B = 0 and Ȯ_B = Ȯ_j for an obstacle, D = |O_j A_i| − r_i − d − m_j (m_j an obstacle's
own margin, :func:`~rnnctl.obstacles.noise_margin`), and Ȯ_B = 0 (its motion is in J_B)
for a self pair, D = |A_i A_k| − r_i − r_k − d_self. g_Δt is the class-K function capped for
the control period (:mod:`rnnctl.qp.class_k`). One row type serves obstacles, planes (an
obstacle kind) and self-collision alike.

Broadphase. Only pairs with D below the *activation distance* get a row, the nearest first,
in a fixed budget of R rows (*slots*): the QP keeps its size, an unused slot is inactive
(J_o = 0, B = :data:`INACTIVE`), and the cost follows the near pairs, not points ×
obstacles. Spheres are grouped by the joint that carries them; a group's bounding sphere
bounds its members' distances from below (distances are 1-Lipschitz), so a group far from
an obstacle, or from another group, is skipped whole. A pair keeps its slot while it stays
active (so a solver's warm start stays with it); a slot given to a new pair is marked
*fresh* (the RNN starts its multiplier at 0).

Unavoidable rows. A row that no θ̇ in the box (11c) meets (min over the box of J_o θ̇ > B:
its body cannot move away fast enough, or not at all — an obstacle driving into the base)
is flagged, and relaxed to ask for the fastest separation the box allows (nothing better is
possible), so that it does not make the whole QP infeasible on its own and the other rows
keep acting. The flag is the assembly's, the same for every solver.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from rnnctl.obstacles.proximity import MARGIN_COLUMN, proximity
from rnnctl.qp.buffers import (
    CL_A,
    CL_B,
    CL_CLEAR,
    CL_IA,
    CL_IB,
    H_KCODE,
    H_STAMP,
    P_ACTIVATION,
    P_DROPPED,
    P_DT,
    P_KGAIN,
    P_KSLOPE,
    P_SAFETY,
    P_SELF_MARGIN,
    ROW_WIDTH,
)
from rnnctl.qp.class_k import CUSTOM, class_k, signed_rate
from rnnctl.robot.kinematics import point_jacobian

#: Right-hand side of an inactive row [m/s] (finite: every solver accepts it).
INACTIVE = 1e10
#: Columns of the per-slot geometry buffer ``rows``: distance (centre of A to B's surface),
#: clearance (A's surface to B's), D, normal (from B towards A), witness (B's nearest point),
#: B's velocity, pair kind (:data:`NO_PAIR`, :data:`OBSTACLE_PAIR`, :data:`SELF_PAIR`), A's
#: sphere index, B's index (obstacle primitive or sphere), unavoidable flag.
DIST, CLEAR, MARGIN, NORMAL, WITNESS, VELOCITY, KIND, PAIR_A, PAIR_B, UNAVOIDABLE = (
    0, 1, 2, 3, 6, 9, 12, 13, 14, 15,
)  # fmt: skip
NO_PAIR, OBSTACLE_PAIR, SELF_PAIR = -1, 0, 1
#: A row is unavoidable when min over the box of J_o θ̇ exceeds B by more than this [m/s].
UNAVOIDABLE_TOLERANCE = 1e-9
#: Columns of ``near`` (per sphere): nearest obstacle clearance [m] and primitive (−1: the
#: value is a lower bound from a skipped group), nearest self clearance [m] and sphere.
NEAR_OBSTACLE, NEAR_PRIM, NEAR_SELF, NEAR_PARTNER = 0, 1, 2, 3


@njit(cache=True)
def _add_candidate(key, D, cand_key, cand_d, count, worst):
    """Add (key, D) to the bounded candidate list; returns (count, worst index, dropped 0/1)."""
    cap = cand_key.shape[0]
    if count < cap:
        cand_key[count], cand_d[count] = key, D
        if count == 0 or D > cand_d[worst]:
            worst = count
        return count + 1, worst, 0
    if D >= cand_d[worst]:
        return count, worst, 1
    cand_key[worst], cand_d[worst] = key, D
    for c in range(cap):
        if cand_d[c] > cand_d[worst]:
            worst = c
    return count, worst, 1


@njit(cache=True)
def _obstacle_geometry(prims, ext, ext_col, j, s, px, py, pz, t):
    """(distance, normal, witness, velocity) of primitive ``j`` to sphere ``s``'s centre."""
    col = ext_col[j]
    if col >= 0:
        e = ext[s, col]
        return e[0], e[1], e[2], e[3], e[4], e[5], e[6], e[7], e[8], e[9]
    prim = prims[j]
    dist, nx, ny, nz, wx, wy, wz = proximity(prim, px, py, pz, t)
    return dist, nx, ny, nz, wx, wy, wz, prim[4], prim[5], prim[6]


@njit(cache=True)
def pair_rows(ib, v, J, oMi, prims, ext, t, obstacles_on, self_on, G, h):
    """Broadphase, slot bookkeeping and the rows (9) of every slot into G (r × n), h (r,).

    Frame positions ``v.pos`` must be filled; the Jacobians of the spheres that get a row
    are computed here (:func:`~rnnctl.robot.kinematics.point_jacobian`). Writes the slots'
    geometry (``v.rows``), the per-sphere nearest pairs (``v.near``), the nearest obstacle
    and self pair (``v.closest``) and the count of pairs left out by the budget
    (``params[P_DROPPED]``). With G of 0 rows only the geometry is computed.

    Args:
        ib: The int buffer (header slots of :mod:`rnnctl.qp.buffers`).
        v: Its :data:`~rnnctl.qp.buffers.Views`.
        J, oMi: Pinocchio's joint Jacobians and placements.
        prims: Obstacle primitives (B, WIDTH) (:mod:`rnnctl.obstacles.proximity`).
        ext: Geometry of the EXTERNAL primitives per sphere, (a, E, 10) (distance, normal,
            witness, velocity; :meth:`rnnctl.obstacles.Obstacle.external_geometry`).
        t: Time [s].
        obstacles_on, self_on: Which pair kinds get rows.
    """
    pos, rows, near, radii, params = v.pos, v.rows, v.near, v.radii, v.params
    a, B, R = radii.shape[0], prims.shape[0], rows.shape[0]
    m = v.oaxes.shape[0]
    x0, x1 = v.oaxes[0], v.oaxes[1]
    x2 = v.oaxes[2] if m == 3 else 0
    act, safety, smargin = params[P_ACTIVATION], params[P_SAFETY], params[P_SELF_MARGIN]
    dt, kcode, kgain, kslope = params[P_DT], ib[H_KCODE], params[P_KGAIN], params[P_KSLOPE]
    write = G.shape[0] > 0
    stamp = ib[H_STAMP] + 1
    ib[H_STAMP] = stamp
    gbound, gworld, gstart, gmembers = v.gbound, v.gworld, v.gstart, v.gmembers
    ng = gbound.shape[0]
    for g in range(ng):
        joint = v.frames_i[1 + gmembers[gstart[g]], 0]
        M = oMi[joint]
        for r in range(3):
            s = M[9 + r]
            for c in range(3):
                s += M[3 * c + r] * gbound[g, c]
            gworld[g, r] = s
    for s in range(a):
        near[s, NEAR_OBSTACLE], near[s, NEAR_PRIM] = np.inf, -1.0
        near[s, NEAR_SELF], near[s, NEAR_PARTNER] = np.inf, -1.0
    cand_key, cand_d = v.cand_key, v.cand_d
    count, worst, dropped = 0, 0, 0
    # -- obstacle pairs: group bound first, then the members of groups within reach
    for j in range(B):
        prim = prims[j]
        extra = safety + prim[MARGIN_COLUMN]
        external = v.ext_col[j] >= 0
        for g in range(ng):
            if not external:
                gz = gworld[g, x2] if m == 3 else 0.0
                bound = proximity(prim, gworld[g, x0], gworld[g, x1], gz, t)[0] - gbound[g, 3]
                if bound - extra >= act:
                    for q in range(gstart[g], gstart[g + 1]):
                        s = gmembers[q]
                        if bound < near[s, NEAR_OBSTACLE]:
                            near[s, NEAR_OBSTACLE], near[s, NEAR_PRIM] = bound, -1.0
                    continue
            for q in range(gstart[g], gstart[g + 1]):
                s = gmembers[q]
                pz = pos[1 + s, x2] if m == 3 else 0.0
                dist = _obstacle_geometry(prims, ext, v.ext_col, j, s, pos[1 + s, x0], pos[1 + s, x1], pz, t)[
                    0
                ]
                if not dist < np.inf:
                    continue
                clear = dist - radii[s]
                if clear < near[s, NEAR_OBSTACLE]:
                    near[s, NEAR_OBSTACLE], near[s, NEAR_PRIM] = clear, j
                D = clear - extra
                if obstacles_on and D < act:
                    count, worst, drop = _add_candidate(s * B + j, D, cand_key, cand_d, count, worst)
                    dropped += drop
    # -- self pairs: group pairs first, then their sphere pairs
    spairs, gpairs, gpstart = v.spairs, v.gpairs, v.gpstart
    for q in range(gpairs.shape[0]):
        g1, g2 = gpairs[q, 0], gpairs[q, 1]
        dx = gworld[g1, 0] - gworld[g2, 0]
        dy = gworld[g1, 1] - gworld[g2, 1]
        dz = gworld[g1, 2] - gworld[g2, 2]
        bound = np.sqrt(dx * dx + dy * dy + dz * dz) - gbound[g1, 3] - gbound[g2, 3]
        if bound - smargin >= act:
            for p in range(gpstart[q], gpstart[q + 1]):
                for s in (spairs[p, 0], spairs[p, 1]):
                    if bound < near[s, NEAR_SELF]:
                        near[s, NEAR_SELF], near[s, NEAR_PARTNER] = bound, -1.0
            continue
        for p in range(gpstart[q], gpstart[q + 1]):
            s, k = spairs[p, 0], spairs[p, 1]
            dx, dy, dz = (
                pos[1 + s, 0] - pos[1 + k, 0],
                pos[1 + s, 1] - pos[1 + k, 1],
                pos[1 + s, 2] - pos[1 + k, 2],
            )
            clear = np.sqrt(dx * dx + dy * dy + dz * dz) - radii[s] - radii[k]
            if clear < near[s, NEAR_SELF]:
                near[s, NEAR_SELF], near[s, NEAR_PARTNER] = clear, k
            if clear < near[k, NEAR_SELF]:
                near[k, NEAR_SELF], near[k, NEAR_PARTNER] = clear, s
            D = clear - smargin
            if self_on and D < act:
                count, worst, drop = _add_candidate(a * B + p, D, cand_key, cand_d, count, worst)
                dropped += drop
    # -- the R nearest candidates keep or take a slot
    if count > R:
        order = np.argsort(cand_d[:count])
        chosen = cand_key[:count][order[:R]]
        cand_key[:R] = chosen
        dropped += count - R
        count = R
    keep = cand_key[:count]
    for c in range(1, count):  # key order: slots are assigned the same way every run
        key = keep[c]
        i = c - 1
        while i >= 0 and keep[i] > key:
            keep[i + 1] = keep[i]
            i -= 1
        keep[i + 1] = key
    params[P_DROPPED] = dropped
    slot_key, key_slot, fresh, seen = v.slot_key, v.key_slot, v.fresh, v.seen
    for c in range(count):
        sl = key_slot[keep[c]]
        if sl >= 0:
            seen[sl] = stamp
    for sl in range(R):
        fresh[sl] = 0
        if slot_key[sl] >= 0 and seen[sl] != stamp:
            key_slot[slot_key[sl]] = -1
            slot_key[sl] = -1
    free = 0
    for c in range(count):
        key = keep[c]
        if key_slot[key] >= 0:
            continue
        while slot_key[free] >= 0:
            free += 1
        slot_key[free], key_slot[key], fresh[free], seen[free] = key, free, 1, stamp
    # -- the rows of the slots
    jstamp, jac, n = v.jstamp, v.jac, J.shape[1]
    for sl in range(R):
        key = slot_key[sl]
        row = rows[sl]
        if key < 0:
            row[DIST] = row[CLEAR] = row[MARGIN] = np.inf
            for c in range(NORMAL, ROW_WIDTH):
                row[c] = 0.0
            row[KIND], row[PAIR_A], row[PAIR_B] = NO_PAIR, -1.0, -1.0
            if write:
                h[sl] = INACTIVE
                for c in range(n):
                    G[sl, c] = 0.0
            continue
        if key < a * B:
            s, j = key // B, key % B
            pz = pos[1 + s, x2] if m == 3 else 0.0
            dist, nx, ny, nz, wx, wy, wz, vx, vy, vz = _obstacle_geometry(
                prims, ext, v.ext_col, j, s, pos[1 + s, x0], pos[1 + s, x1], pz, t
            )
            clear = dist - radii[s]
            D = clear - safety - prims[j, MARGIN_COLUMN]
            row[KIND], row[PAIR_A], row[PAIR_B] = OBSTACLE_PAIR, s, j
            k = -1
        else:
            s, k = spairs[key - a * B, 0], spairs[key - a * B, 1]
            dx, dy, dz = (
                pos[1 + s, 0] - pos[1 + k, 0],
                pos[1 + s, 1] - pos[1 + k, 1],
                pos[1 + s, 2] - pos[1 + k, 2],
            )
            dist = np.sqrt(dx * dx + dy * dy + dz * dz)
            if dist > 1e-12:
                nx, ny, nz = dx / dist, dy / dist, dz / dist
            else:
                nx, ny, nz = 1.0, 0.0, 0.0
            rk = radii[k]
            wx, wy, wz = pos[1 + k, 0] + rk * nx, pos[1 + k, 1] + rk * ny, pos[1 + k, 2] + rk * nz
            vx = vy = vz = 0.0
            clear = dist - radii[s] - rk
            D = clear - smargin
            row[KIND], row[PAIR_A], row[PAIR_B] = SELF_PAIR, s, k
        row[DIST], row[CLEAR], row[MARGIN] = dist, clear, D
        row[NORMAL], row[NORMAL + 1], row[NORMAL + 2] = nx, ny, nz
        row[WITNESS], row[WITNESS + 1], row[WITNESS + 2] = wx, wy, wz
        row[VELOCITY], row[VELOCITY + 1], row[VELOCITY + 2] = vx, vy, vz
        row[UNAVOIDABLE] = 0.0
        if not write:
            continue
        if jstamp[s] != stamp:
            point_jacobian(J, v.frames_i, 1 + s, pos, jac)
            jstamp[s] = stamp
        if k >= 0 and jstamp[k] != stamp:
            point_jacobian(J, v.frames_i, 1 + k, pos, jac)
            jstamp[k] = stamp
        if k < 0:  # an obstacle: n on the obstacle space's axes
            for c in range(n):
                srow = nx * jac[1 + s, x0, c] + ny * jac[1 + s, x1, c]
                if m == 3:
                    srow += nz * jac[1 + s, x2, c]
                G[sl, c] = -srow
        else:
            for c in range(n):
                G[sl, c] = -(
                    nx * (jac[1 + s, 0, c] - jac[1 + k, 0, c])
                    + ny * (jac[1 + s, 1, c] - jac[1 + k, 1, c])
                    + nz * (jac[1 + s, 2, c] - jac[1 + k, 2, c])
                )
        if kcode != CUSTOM:
            h[sl] = signed_rate(D, class_k(kcode, kgain, kslope, abs(D)), dt) - (nx * vx + ny * vy + nz * vz)
    _closest(v, prims, ext, t, m, x0, x1, x2)


@njit(cache=True)
def _closest(v, prims, ext, t, m, x0, x1, x2):
    """The nearest obstacle pair and the nearest self pair of this tick into ``v.closest``:
    both surface points (3-D), the clearance [m] and the two indices (clearance +inf, points
    NaN and −1: no such pair, or only lower bounds from skipped groups)."""
    near, pos, radii, cl = v.near, v.pos, v.radii, v.closest
    for w in range(2):
        col, idx = (NEAR_OBSTACLE, NEAR_PRIM) if w == 0 else (NEAR_SELF, NEAR_PARTNER)
        best, s = np.inf, -1
        for i in range(near.shape[0]):
            if near[i, idx] >= 0 and near[i, col] < best:
                best, s = near[i, col], i
        cl[w, CL_CLEAR], cl[w, CL_IA] = best, s
        cl[w, CL_IB] = -1.0 if s < 0 else near[s, idx]
        if s < 0:
            for c in range(6):
                cl[w, c] = np.nan
            continue
        k = int(near[s, idx])
        normal, other = np.zeros(3), np.zeros(3)
        if w == 0:  # the obstacle's surface point; n on the obstacle space's axes
            pz = pos[1 + s, x2] if m == 3 else 0.0
            geo = _obstacle_geometry(prims, ext, v.ext_col, k, s, pos[1 + s, x0], pos[1 + s, x1], pz, t)
            other[:] = pos[1 + s]
            normal[x0], normal[x1], other[x0], other[x1] = geo[1], geo[2], geo[4], geo[5]
            if m == 3:
                normal[x2], other[x2] = geo[3], geo[6]
        else:
            d = pos[1 + s] - pos[1 + k]
            dist = np.sqrt(np.sum(d * d))
            normal[:] = d / dist if dist > 1e-12 else np.array([1.0, 0.0, 0.0])
            other[:] = pos[1 + k] + radii[k] * normal
        for c in range(3):
            cl[w, CL_A + c] = pos[1 + s, c] - radii[s] * normal[c]
            cl[w, CL_B + c] = other[c]


@njit(cache=True)
def relax_unavoidable(G, h, box, rows):
    """Flag and relax the rows no θ̇ in the box meets; returns how many there are.

    A row is unavoidable when min over lb ≤ θ̇ ≤ ub of G θ̇ (= Σ_c min(G_c lb_c, G_c ub_c))
    exceeds h; it then asks for the fastest separation the box allows (h = that min: every
    joint that moves the pair apart at its bound), so that it no longer makes QP (11)
    infeasible on its own. A body that cannot move at all (J_o = 0) gets 0 ≤ 0.
    """
    count = 0
    lb, ub = box[0], box[1]
    for r in range(G.shape[0]):
        if rows[r, KIND] == NO_PAIR:
            rows[r, UNAVOIDABLE] = 0.0
            continue
        lo = 0.0
        for c in range(G.shape[1]):
            lo += min(G[r, c] * lb[c], G[r, c] * ub[c])
        if lo > h[r] + UNAVOIDABLE_TOLERANCE:
            rows[r, UNAVOIDABLE] = 1.0
            h[r] = lo
            count += 1
        else:
            rows[r, UNAVOIDABLE] = 0.0
    return count


@njit(cache=True)
def finish_rows(rows, gvals, dt, h):
    """B of (8) from g(|D|) computed outside (a user's class-K callable)."""
    for row in range(h.shape[0]):
        D = rows[row, MARGIN]
        if not D < np.inf:
            continue
        nv = 0.0
        for k in range(3):
            nv += rows[row, NORMAL + k] * rows[row, VELOCITY + k]
        h[row] = signed_rate(D, gvals[row], dt) - nv
