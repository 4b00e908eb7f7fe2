r"""The readable reference form of QP (11), in numpy, for the tests only.

Written from the paper, independently of the compiled assembly (rnnctl.qp.assembly): the
kinematics through Pinocchio's ``getFrameJacobian``, the obstacle geometry from the
shapes' definitions, (11b), (11c), (8)–(9) and the class-K function term by term.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import qpsolvers

from rnnctl.qp.obstacle_rows import INACTIVE

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def frames(robot, q):
    """Positions (f, 3) and LWA Jacobians (f, 6, n) of the task frame and critical points."""
    model, data = robot.model, robot.model.createData()
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    ids = [robot.task_frame_id, *robot.point_frame_ids]
    pos = np.array([data.oMf[f].translation for f in ids])
    jac = np.array([pin.getFrameJacobian(model, data, f, LWA) for f in ids])
    return pos, jac, data.oMf[robot.task_frame_id].rotation.copy()


def cloud_nearest(ob, p, r, t, stamp=0.0):
    """The K nearest cloud points to p within the influence (|x − p| − r ≤ influence), by a
    full sort; empty slots as (inf, 0, 0)."""
    pts = ob.points + ob.velocities * (t - stamp)
    dist = np.linalg.norm(p - pts, axis=1)
    order = [j for j in np.argsort(dist, kind="stable") if dist[j] - r <= ob.influence][: ob.neighbours]
    out = [(dist[j], (p - pts[j]) / dist[j], ob.velocities[j]) for j in order]
    return out + [(np.inf, np.zeros(3), np.zeros(3))] * (ob.neighbours - len(out))


def polytope_distance(ob, p, t):
    """Signed distance and normal of p to a convex mesh, from scipy's hull facets (not coal):
    outside, the nearest point of {x : a_k·x + o_k ≤ 0} by a QP (quadprog); inside, the
    largest facet value."""
    from scipy.spatial import ConvexHull

    hull = ConvexHull(ob.vertices)
    normals, offsets = hull.equations[:, :3], hull.equations[:, 3]
    local = ob.rotation.T @ (p - (ob.center + ob.velocity * t))
    values = normals @ local + offsets
    if values.max() <= 0:
        k = int(np.argmax(values))
        return values[k], ob.rotation @ normals[k]
    x = qpsolvers.solve_qp(np.eye(3), -local, normals, -offsets, solver="quadprog")
    delta = local - x
    dist = np.linalg.norm(delta)
    return dist, ob.rotation @ (delta / dist)


def _points(ob, p, t, r, stamp):
    out = []
    for c in ob.points0 + ob.velocity * t:
        delta = p - c
        out.append((np.linalg.norm(delta), delta / np.linalg.norm(delta), ob.velocity))
    return out


def _sphere(ob, p, t, r, stamp):
    delta = p - (ob.center + ob.velocity * t)
    return [(np.linalg.norm(delta) - ob.radius, delta / np.linalg.norm(delta), ob.velocity)]


def _capsule(ob, p, t, r, stamp):
    c = ob.center + ob.velocity * t
    s = c + np.clip((p - c) @ ob.axis, -ob.length / 2, ob.length / 2) * ob.axis
    delta = p - s
    return [(np.linalg.norm(delta) - ob.radius, delta / np.linalg.norm(delta), ob.velocity)]


def _cylinder(ob, p, t, r, stamp):
    rel = p - (ob.center + ob.velocity * t)
    h = rel @ ob.axis
    radial = rel - h * ob.axis
    rho = np.linalg.norm(radial)
    e_r, e_h = radial / rho, np.sign(h) * ob.axis
    dr, dz = rho - ob.radius, abs(h) - ob.height / 2
    if dr > 0 and dz > 0:
        dist = np.hypot(dr, dz)
        return [(dist, (dr * e_r + dz * e_h) / dist, ob.velocity)]
    return [(dr, e_r, ob.velocity)] if dr >= dz else [(dz, e_h, ob.velocity)]


def _box(ob, p, t, r, stamp):
    local = ob.rotation.T @ (p - (ob.center + ob.velocity * t))
    qv = np.abs(local) - ob.half_extents
    outside = np.maximum(qv, 0.0) * np.sign(local)
    if np.any(qv > 0):
        dist = np.linalg.norm(outside)
        return [(dist, ob.rotation @ (outside / dist), ob.velocity)]
    k = int(np.argmax(qv))
    n = np.zeros(3)
    n[k] = np.sign(local[k])
    return [(qv[k], ob.rotation @ n, ob.velocity)]


def _plane(ob, p, t, r, stamp):
    """The foot of the perpendicular from p on the plane {x : n·(x − p0(t)) = 0}, n unit."""
    n = np.asarray(ob.normal) / np.linalg.norm(ob.normal)
    return [(float(n @ (p - (ob.point + ob.velocity * t))), n, ob.velocity)]


def _mesh(ob, p, t, r, stamp):
    dist, n = polytope_distance(ob, p, t)
    return [(dist, n, ob.velocity)]


#: The reference distance of each obstacle kind (by its scenario name), from the shape's
#: definition: written here, independently of the kinds' compiled distances.
NEAREST = {
    "points": _points,
    "sphere": _sphere,
    "capsule": _capsule,
    "cylinder": _cylinder,
    "box": _box,
    "mesh": _mesh,
    "cloud": cloud_nearest,
    "plane": _plane,
}


def nearest(ob, p, t, r=0.0, stamp=0.0):
    """(signed distance, unit normal towards p, obstacle velocity) of p to each primitive of ob
    (r: the critical point's radius, for a point cloud's influence distance; stamp: the time
    of the cloud's last update)."""
    return NEAREST[ob.kind](ob, p, r=r, t=t, stamp=stamp)


class Rows:
    """Pair rows keyed as the assembly keys its pairs: ``key`` (K,) ascending, ``G`` (K, n),
    ``h`` (K,), ``D`` (K,) (arrays: a generated-sphere arm has tens of thousands of pairs)."""

    def __init__(self, key, G, h, D):
        order = np.argsort(key, kind="stable")
        self.key, self.G, self.h, self.D = key[order], G[order], h[order], D[order]

    def row(self, key):
        """(G row, h, D) of ``key``."""
        p = int(np.searchsorted(self.key, key))
        assert p < self.key.shape[0] and self.key[p] == key, f"no reference row for pair key {key}"
        return self.G[p], self.h[p], self.D[p]


def capped_array(D, g, control_dt):
    """:func:`capped` of arrays."""
    rate = np.minimum(g, np.abs(D) / control_dt) if control_dt > 0 else g
    return np.sign(D) * rate


def pair_rows(problem, q, t, control_dt=0.0):
    """Every pair row (8)–(9) of ``problem`` at (q, t), keyed as the assembly keys its pairs.

    Obstacle pairs (critical point i, primitive j) get key i·B + j, self pairs the key
    a·B + p (p: the pair's index in ``problem.bodies.self_pairs``, the problem's own pair
    list — which links are checked is the robot's setting, not the row).

    Returns:
        :class:`Rows` with J_o = −nᵀ(J_A − J_B), B = sgn(D) g_Δt(|D|) − nᵀ Ȯ.
    """
    robot, par = problem.robot, problem.parameters
    axes = list(robot.task_axes) if problem.space_dim != 3 else [0, 1, 2]
    pos, jac, _ = frames(robot, q)
    a, B, n_dof = robot.a, problem.obstacle_count, robot.n

    keys, Gs, hs, Ds = [], [], [], []
    for i in range(robot.a):
        p = pos[1 + i, axes]
        j = 0
        for o, ob in enumerate(problem.obstacles):
            stamp = problem.prims[sum(problem._counts[:o]), 7]
            for dist, n, v in nearest(ob, p, t, robot.radii[i], stamp):
                if np.isfinite(dist):
                    D = dist - robot.radii[i] - par.safety_distance - ob.margin
                    g = par.class_k(np.array([abs(D)]))[0]
                    keys.append(i * B + j)
                    Gs.append(-n @ jac[1 + i, :3][axes])
                    hs.append(capped(D, g, control_dt) - n @ v)
                    Ds.append(D)
                j += 1
    key = np.array(keys, dtype=np.int64)
    G = np.array(Gs).reshape(-1, n_dof)
    h, D = np.array(hs, dtype=float), np.array(Ds, dtype=float)
    margin = problem.self_collision.margin
    pairs = problem.bodies.self_pairs
    if pairs.shape[0]:  # all pairs at once, the same formula
        i, k = pairs[:, 0], pairs[:, 1]
        delta = pos[1 + i] - pos[1 + k]
        dist = np.linalg.norm(delta, axis=1)
        nrm = delta / dist[:, None]
        Ds_self = dist - robot.radii[i] - robot.radii[k] - margin
        G_self = -np.einsum("pc,pcn->pn", nrm, jac[1 + i, :3] - jac[1 + k, :3])
        h_self = capped_array(Ds_self, par.class_k(np.abs(Ds_self)), control_dt)
        key = np.concatenate([key, a * B + np.arange(pairs.shape[0])])
        G, h, D = np.vstack([G, G_self]), np.concatenate([h, h_self]), np.concatenate([D, Ds_self])
    return Rows(key, G, h, D)


def relaxed(G_row, h, lb, ub):
    """h of a row made meetable: the fastest separation the box allows, if h asks more."""
    lo = np.sum(np.minimum(G_row * lb, G_row * ub))
    if lo > h + 1e-9:
        return lo
    return h


_INDEXES: dict = {}


def _pair_index(pairs):
    """{(i, k): p} of a self-pair list (built once per list)."""
    entry = _INDEXES.get(id(pairs))
    if entry is None or entry[0] is not pairs:
        entry = _INDEXES[id(pairs)] = (pairs, {tuple(pair): p for p, pair in enumerate(pairs.tolist())})
    return entry[1]


def assert_rows_match(problem, tick, q, t, control_dt=0.0, atol=1e-12):
    """The assembled rows (11d) of ``tick`` (a TickQP) are the reference's rows of the pairs
    within the activation distance (the nearest ``row_budget``), unavoidable ones relaxed;
    every other slot is inactive."""
    ref = pair_rows(problem, q, t, control_dt)
    par = problem.parameters
    a, B = problem.robot.a, problem.obstacle_count
    is_self = ref.key >= a * B
    wanted = (ref.D < par.activation_distance) & np.where(is_self, problem.self_rows, problem.obstacle_rows)
    near = np.flatnonzero(wanted)
    near = near[np.argsort(ref.D[near], kind="stable")][: par.row_budget]
    keep = set(ref.key[near].tolist())
    got = tick.problem
    lb, ub = got.lb, got.ub
    index = _pair_index(problem.bodies.self_pairs)
    seen = set()
    for slot, (kind, i, j) in enumerate(tick.pairs):
        if kind < 0:
            assert np.all(got.G[slot] == 0) and got.h[slot] == INACTIVE
            continue
        key = i * B + j if kind == 0 else a * B + index[(i, j)]
        G_row, h, D = ref.row(key)
        assert key in keep, f"slot {slot}: pair {(kind, i, j)} (D = {D:.4f}) should have no row"
        scale = max(1.0, np.abs(G_row).max(), abs(h))
        np.testing.assert_allclose(got.G[slot], G_row, rtol=0, atol=atol * scale, err_msg=f"G of {key}")
        np.testing.assert_allclose(got.h[slot], relaxed(G_row, h, lb, ub), rtol=0, atol=atol * scale)
        seen.add(key)
    assert seen == keep, f"pairs without a row: {sorted(keep - seen)}"


def capped(D, g, control_dt):
    """sgn(D)·g_Δt(|D|), g_Δt = min(g(|D|), |D|/Δt): the discrete-time cap of rnnctl.qp.class_k
    (a step of Δt at the capped rate cannot carry D past 0); ``control_dt`` = 0: no cap."""
    rate = min(g, abs(D) / control_dt) if control_dt > 0 else g
    return np.sign(D) * rate


def qp11(problem, q, t, control_dt=0.0):
    """QP (11) of ``problem`` at (q, t) (position task) as a Problem, with the discrete-time
    cap of the period ``control_dt`` [s] on g (0: the continuous-time rows as written)."""
    robot, par = problem.robot, problem.parameters
    axes = list(robot.task_axes)
    pos, jac, _ = frames(robot, q)
    # (11b): J θ̇ = ẋ_d + k (x_d − x)
    xd, vd = problem.target.position(t), problem.target.velocity(t)
    A = jac[0, :3][axes]
    b = vd + par.gain * (xd - pos[0, axes])
    # (11c): max(α(θ⁻ − θ), θ̇⁻) ≤ θ̇ ≤ min(θ̇⁺, α(θ⁺ − θ)), both clipped into ±θ̇⁺
    theta = robot.joint_angles(q)
    lb = np.clip(par.joint_limit_gain * (robot.q_min - theta), -robot.v_max, robot.v_max)
    ub = np.clip(par.joint_limit_gain * (robot.q_max - theta), -robot.v_max, robot.v_max)
    # (8)–(9): for each (A_i, O_j), J_o = −nᵀ J_ai, B = sgn(D) g(|D|) − nᵀ Ȯ_j
    G, h = [], []
    for i in range(robot.a):
        p = pos[1 + i, axes]
        for o, ob in enumerate(problem.obstacles):
            stamp = problem.prims[sum(problem._counts[:o]), 7]
            for dist, n, v in nearest(ob, p, t, robot.radii[i], stamp):
                if not np.isfinite(dist):  # an empty slot: inactive
                    G.append(np.zeros(robot.n))
                    h.append(INACTIVE)
                    continue
                D = dist - robot.radii[i] - par.safety_distance - ob.margin
                G.append(-n @ jac[1 + i, :3][axes])
                h.append(capped(D, par.class_k(np.array([abs(D)]))[0], control_dt) - n @ v)
    G = np.array(G) if G and par.avoidance else None
    h = np.array(h) if h and par.avoidance else None
    n = robot.n
    return qpsolvers.Problem(np.eye(n), np.zeros(n), G, h, A, b, lb, ub)
