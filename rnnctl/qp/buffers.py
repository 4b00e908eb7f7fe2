"""The buffers of one controller's tick, in two flat arrays (one place for the layout).

Compiled code pays for every array it is given (~0.1 µs each), and a tick touches some
thirty. So a controller keeps them as segments of one float64 array ``fb`` and one int64
array ``ib``; :func:`unpack` cuts them into the named views of :class:`Views`, in compiled
code (once per call) and in Python (once, for the attributes of
:class:`~rnnctl.qp.assembly.Assembly`). The sizes come from the header ``ib[:N_HEADER]``
(slots ``H_*``), the settings from the ``params`` segment (slots ``P_*``); :func:`offsets`
is the only place the order is written.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

#: Header slots: sizes (n velocities, nq coordinates, f frames, mt task rows, r rows (11d) in
#: the QP, R pair-row slots, W RNN workspace), settings (task kind, obstacle dimension,
#: class-K code, posture on/off, RNN variant and step budget), axes.
(H_N, H_NQ, H_F, H_MT, H_R, H_ROWS, H_W, H_TASK, H_MO, H_KCODE, H_POSTURE, H_VARIANT, H_STEPS,
 H_NTAX) = range(14)  # fmt: skip
H_OAX, H_TAX = 14, 17
#: Pair tables (:mod:`rnnctl.qp.bodies`): obstacle primitives B, body groups, self pairs,
#: group pairs, pair keys, candidate capacity, EXTERNAL primitives; which pair kinds get rows;
#: the tick counter of the slot bookkeeping.
(H_B, H_NG, H_NP, H_NQP, H_NK, H_NC, H_NE, H_OBST, H_SELF, H_STAMP) = range(20, 30)  # fmt: skip
#: Float settings and tick outputs of the ``params`` segment.
(P_GAIN, P_ALPHA, P_SAFETY, P_DT, P_KGAIN, P_KSLOPE, P_POSTURE_GAIN, P_MU1, P_MU2, P_TOL, P_REG,
 P_RATIO, P_STEPS, P_RESIDUAL, P_EQRES, P_CLIP, P_EXACT_STEPS, P_EXACT_TOL, P_SWITCH,
 P_PHASE, P_ACTIVATION, P_SELF_MARGIN, P_UNAVOIDABLE, P_DROPPED, P_ROWRES) = range(25)  # fmt: skip
N_PARAMS = 25
#: Float segments, in order; their sizes are in :func:`offsets`.
FLOAT_SEGMENTS = (
    "params", "frames_f", "joints", "radii", "cost", "pos", "jac", "rot", "M", "rhs", "box", "qlin",
    "rows", "task", "C", "dmu", "fw", "gbound", "gworld", "cand_d", "near", "closest",
)  # fmt: skip
#: Int segments (after the header), in order; sizes in :func:`int_offsets`.
INT_SEGMENTS = (
    "frames_i", "iw", "group", "gstart", "gmembers", "spairs", "gpairs", "gpstart", "slot_key",
    "key_slot", "fresh", "seen", "cand_key", "ext_col", "jstamp",
)  # fmt: skip
N_FSEG, N_ISEG = len(FLOAT_SEGMENTS), len(INT_SEGMENTS)
#: Where :func:`allocate` stores the segments' starts (so no call recomputes them).
H_OFFSETS = 30
H_IOFFSETS = H_OFFSETS + N_FSEG + 1
N_HEADER = H_IOFFSETS + N_ISEG + 1
#: Floats per slot of the pairs' geometry (columns in :mod:`rnnctl.qp.obstacle_rows`).
ROW_WIDTH = 16
#: Columns of ``closest``: the nearest pair's two points, its clearance [m] and its A, B.
CL_A, CL_B, CL_CLEAR, CL_IA, CL_IB = 0, 3, 6, 7, 8
CLOSEST_WIDTH = 9

Views = namedtuple(
    "Views",
    [*FLOAT_SEGMENTS[:8], "A", "G", "b", "h", *FLOAT_SEGMENTS[10:], *INT_SEGMENTS, "oaxes", "taxes"],
)
Views.__doc__ = """Named views of ``ib`` and ``fb`` (:func:`unpack`).

Float views: params (N_PARAMS,), frames_f (f, 12), joints (n, 5), radii (a,), cost (2, n),
pos (f, 3), jac (f, 6, n), rot (3, 3), A (mt, n), G (r, n), b (mt,), h (r,), box (2, n),
qlin (n,), rows (R, ROW_WIDTH), task (3, 6), C (mt + r, n), dmu (2, mt + r), fw (W,),
gbound (groups, 4), gworld (groups, 3), cand_d (capacity,), near (a, 4), closest (2, 9).
Int views: frames_i (f, 1 + n), iw (mt + r + n,), group (a,), gstart (groups + 1,),
gmembers (a,), spairs (pairs, 2), gpairs (group pairs, 2), gpstart (group pairs + 1,),
slot_key (R,), key_slot (keys,), fresh (R,), seen (R,), cand_key (capacity,), ext_col (B,),
jstamp (a,); oaxes, taxes (views of the header).
"""


@njit(cache=True)
def offsets(ib):
    """Start of every float segment (in :data:`FLOAT_SEGMENTS` order) and the total size.

    Computed from the sizes in the header; :func:`allocate` stores them at ``H_OFFSETS``.
    """
    n, f, mt, r, R, W = ib[H_N], ib[H_F], ib[H_MT], ib[H_R], ib[H_ROWS], ib[H_W]
    ng, nc, a = ib[H_NG], ib[H_NC], ib[H_F] - 1
    k = mt + r
    sizes = (N_PARAMS, 12 * f, 5 * n, a, 2 * n, 3 * f, 6 * n * f, 9, k * n, k, 2 * n, n, ROW_WIDTH * R, 18,
             k * n, 2 * k, W, 4 * ng, 3 * ng, nc, 4 * a, 2 * CLOSEST_WIDTH)  # fmt: skip
    out = np.empty(len(sizes) + 1, dtype=np.int64)
    o = 0
    for i in range(len(sizes)):
        out[i] = o
        o += sizes[i]
    out[len(sizes)] = o
    return out


@njit(cache=True)
def int_offsets(ib):
    """Start of every int segment (in :data:`INT_SEGMENTS` order, after the header) and the end."""
    n, f, mt, r, R = ib[H_N], ib[H_F], ib[H_MT], ib[H_R], ib[H_ROWS]
    ng, npairs, nq, nk, nc, B = ib[H_NG], ib[H_NP], ib[H_NQP], ib[H_NK], ib[H_NC], ib[H_B]
    a = f - 1
    sizes = (f * (1 + n), mt + r + n, a, ng + 1, a, 2 * npairs, 2 * nq, nq + 1, R, nk, R, R, nc, B, a)
    out = np.empty(len(sizes) + 1, dtype=np.int64)
    o = N_HEADER
    for i in range(len(sizes)):
        out[i] = o
        o += sizes[i]
    out[len(sizes)] = o
    return out


@njit(cache=True)
def unpack(ib, fb):
    """Named views of ``ib`` and ``fb`` (a :data:`Views` tuple)."""
    n, f, mt, r, R = ib[H_N], ib[H_F], ib[H_MT], ib[H_R], ib[H_ROWS]
    ng, npairs, nq = ib[H_NG], ib[H_NP], ib[H_NQP]
    k, a = mt + r, f - 1
    o = ib[H_OFFSETS : H_OFFSETS + N_FSEG + 1]
    s = ib[H_IOFFSETS : H_IOFFSETS + N_ISEG + 1]
    return Views(
        fb[o[0] : o[1]],
        fb[o[1] : o[2]].reshape((f, 12)),
        fb[o[2] : o[3]].reshape((n, 5)),
        fb[o[3] : o[4]],
        fb[o[4] : o[5]].reshape((2, n)),
        fb[o[5] : o[6]].reshape((f, 3)),
        fb[o[6] : o[7]].reshape((f, 6, n)),
        fb[o[7] : o[8]].reshape((3, 3)),
        fb[o[8] : o[8] + mt * n].reshape((mt, n)),
        fb[o[8] + mt * n : o[9]].reshape((r, n)),
        fb[o[9] : o[9] + mt],
        fb[o[9] + mt : o[10]],
        fb[o[10] : o[11]].reshape((2, n)),
        fb[o[11] : o[12]],
        fb[o[12] : o[13]].reshape((R, ROW_WIDTH)),
        fb[o[13] : o[14]].reshape((3, 6)),
        fb[o[14] : o[15]].reshape((k, n)),
        fb[o[15] : o[16]].reshape((2, k)),
        fb[o[16] : o[17]],
        fb[o[17] : o[18]].reshape((ng, 4)),
        fb[o[18] : o[19]].reshape((ng, 3)),
        fb[o[19] : o[20]],
        fb[o[20] : o[21]].reshape((a, 4)),
        fb[o[21] : o[22]].reshape((2, CLOSEST_WIDTH)),
        ib[s[0] : s[1]].reshape((f, 1 + n)),
        ib[s[1] : s[2]],
        ib[s[2] : s[3]],
        ib[s[3] : s[4]],
        ib[s[4] : s[5]],
        ib[s[5] : s[6]].reshape((npairs, 2)),
        ib[s[6] : s[7]].reshape((nq, 2)),
        ib[s[7] : s[8]],
        ib[s[8] : s[9]],
        ib[s[9] : s[10]],
        ib[s[10] : s[11]],
        ib[s[11] : s[12]],
        ib[s[12] : s[13]],
        ib[s[13] : s[14]],
        ib[s[14] : s[15]],
        ib[H_OAX : H_OAX + ib[H_MO]],
        ib[H_TAX : H_TAX + ib[H_NTAX]],
    )


def allocate(header: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Zeroed ``ib`` (with ``header`` in front) and ``fb`` sized for that header."""
    head = np.zeros(N_HEADER, dtype=np.int64)
    head[: header.shape[0]] = header
    io = int_offsets(head)
    ib = np.zeros(int(io[-1]), dtype=np.int64)
    ib[:N_HEADER] = head
    o = offsets(ib)
    ib[H_OFFSETS : H_OFFSETS + o.shape[0]] = o
    ib[H_IOFFSETS : H_IOFFSETS + io.shape[0]] = io
    fb = np.zeros(int(o[-1]))
    return ib, fb
