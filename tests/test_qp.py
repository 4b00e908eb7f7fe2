"""QP (11): RNN solve mode vs exact solvers on frozen QPs; (11c) bounds; class-K; rows (8)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import qpsolvers
from helpers import planar_problems, random_q
from reference import relaxed

from rnnctl.exceptions import InvalidClassK
from rnnctl.qp import ClassK
from rnnctl.qp.class_k import KINDS, signed_rate
from rnnctl.qp.joint_limits import velocity_bounds
from rnnctl.solvers import RNN, OSQPSolver, ProxQPSolver
from rnnctl.solvers.kkt import kkt_residuals

N_FEASIBLE = 120
MAX_DRAWS = 200_000


@pytest.fixture(scope="module")
def problems():
    return planar_problems()


@pytest.fixture(scope="module")
def frozen_qps(problems):
    """≥ N_FEASIBLE feasible QPs (11) at random states (q within limits, t in [0, 20] s).

    Uniform q puts the end effector far from x_d(t), where b = ẋ_d + k(x_d − x) asks
    more than ±θ̇⁺ can give (> 98 % infeasible); states with |x − x_d| > 0.2 m are
    dropped before the QP is built, the rest are graded by daqp (exact active set).
    """
    rng = np.random.default_rng(11)
    out = []
    draws = built = 0
    while len(out) < N_FEASIBLE and draws < MAX_DRAWS:
        name, sc, robot, cp = problems[draws % len(problems)]
        draws += 1
        q = random_q(rng, robot)
        t = float(rng.uniform(0.0, sc.duration))
        if np.linalg.norm(robot.kinematics(q).x - sc.target.position(t)) > 0.2:
            continue
        built += 1
        problem = cp.build(q, t).problem
        ref = qpsolvers.solve_problem(problem, "daqp")
        if not ref.found or ref.x is None:
            continue
        out.append((name, q, t, problem, ref))
    assert len(out) >= N_FEASIBLE, f"only {len(out)} feasible QPs in {built} built ({draws} draws)"
    assert len({name for name, *_ in out}) == len(problems), "every planar scenario must be represented"
    return out


def test_rnn_solve_mode_matches_exact_solvers(frozen_qps):
    failures = []
    for k, (name, q, t, problem, ref) in enumerate(frozen_qps):
        assert problem.G is not None and problem.G.shape[0] >= 7
        sol = RNN().solve(problem, tolerance=1e-10)
        osqp = OSQPSolver("high").solve_hard(problem)
        prox = ProxQPSolver("high").solve_hard(problem)
        where = f"#{k} {name} q={q.tolist()} t={t:.4f}"
        if not sol.found:
            failures.append(f"{where}: RNN found=False ({sol.extras})")
            continue
        kkt = kkt_residuals(problem, sol.x)  # multipliers from x alone, not the RNN's own
        if kkt.worst > 1e-6:
            failures.append(f"{where}: RNN KKT residuals {(kkt.primal, kkt.dual, kkt.complementarity)}")
        for label, other in (("daqp", ref), ("osqp", osqp), ("proxqp", prox)):
            if not other.found or other.x is None:
                failures.append(f"{where}: {label} found no solution ({other.extras})")
                continue
            err = float(np.max(np.abs(sol.x - other.x)))
            if err > 1e-5:
                failures.append(f"{where}: |x_rnn - x_{label}|inf = {err:.3g}")
    assert not failures, f"{len(failures)} of {len(frozen_qps)} QPs:\n" + "\n".join(failures[:20])


def test_reused_proxqp_workspace_solves_every_feasible_qp(frozen_qps):
    solver = ProxQPSolver("high")
    bad = []
    for k, (name, _, _, problem, ref) in enumerate(frozen_qps):
        sol = solver.solve_hard(problem)
        if not sol.found or sol.x is None or np.max(np.abs(sol.x - ref.x)) > 1e-5:
            bad.append(f"#{k} {name}: {sol.extras}")
    assert not bad, f"{len(bad)} of {len(frozen_qps)}:\n" + "\n".join(bad)


def test_reused_osqp_workspace_solves_every_feasible_qp(frozen_qps):
    solver = OSQPSolver("high")
    for _, _, _, problem, ref in frozen_qps:
        sol = solver.solve_hard(problem)
        assert sol.found
        np.testing.assert_allclose(sol.x, ref.x, atol=1e-5)


def _task_point(robot, q) -> np.ndarray:
    """x(q): the task point from Pinocchio's forward kinematics of the frame placements alone."""
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    return np.array(data.oMf[robot.task_frame_id].translation)[list(robot.task_axes)]


def test_qp_data_is_qp_11(problems):
    """P = I, q = 0, A = ∂x/∂θ (central differences of the forward kinematics, not the
    Jacobian kernel that assembles A), b = ẋ_d + k(x_d − x)."""
    rng = np.random.default_rng(3)
    h = 1e-6
    for _, sc, robot, cp in problems:
        q = random_q(rng, robot)
        t = float(rng.uniform(0, 20))
        tick = cp.build(q, t)
        P = tick.problem
        kin = robot.kinematics(q)
        np.testing.assert_array_equal(P.P, np.eye(4))
        np.testing.assert_array_equal(P.q, np.zeros(4))
        steps = np.eye(robot.n) * h
        fd = np.column_stack([_task_point(robot, q + e) - _task_point(robot, q - e) for e in steps]) / (2 * h)
        np.testing.assert_allclose(P.A, fd, atol=1e-8)
        np.testing.assert_allclose(kin.x, _task_point(robot, q), atol=1e-14)
        xd = sc.target.position(t)
        np.testing.assert_allclose(tick.xd, xd, atol=1e-14)
        np.testing.assert_allclose(P.b, sc.target.velocity(t) + sc.parameters.gain * (xd - kin.x), atol=1e-12)


def test_no_avoidance_drops_obstacle_rows(problems):
    _, sc, robot, _ = problems[0]
    cp = sc.with_overrides(avoidance=False).control_problem(robot)
    P = cp.build(np.zeros(4), 0.0).problem
    assert P.G is None and P.h is None


# ---------------------------------------------------------------- (11c) joint-limit bounds


def _bounds(q, alpha=8.0):
    """(11c) of the compiled assembly for joints with limits ±3 rad, ±1 rad/s."""
    n = q.size
    joints = np.column_stack([np.arange(n), np.ones(n), -3.0 * np.ones(n), 3.0 * np.ones(n), np.ones(n)])
    lb, ub = np.empty(n), np.empty(n)
    velocity_bounds(q, joints, alpha, lb, ub)
    return lb, ub


def test_bounds_inside_limits_equal_paper_formula():
    rng = np.random.default_rng(5)
    for _ in range(200):
        q = rng.uniform(-3, 3, size=4)
        lb, ub = _bounds(q)
        np.testing.assert_allclose(lb, np.maximum(8.0 * (-3.0 - q), -1.0))
        np.testing.assert_allclose(ub, np.minimum(1.0, 8.0 * (3.0 - q)))
        assert np.all(lb <= 0) and np.all(ub >= 0)


def test_bounds_outside_limits_are_ordered_and_move_back():
    rng = np.random.default_rng(6)
    for _ in range(200):
        over = rng.uniform(3.0 + 1e-6, 6.0, size=4)
        sign = rng.choice([-1.0, 1.0], size=4)
        q = sign * over  # every joint beyond +3 or below −3
        lb, ub = _bounds(q)
        assert np.all(lb <= ub)
        assert np.all(lb >= -1.0) and np.all(ub <= 1.0)
        above = q > 3
        assert np.all(ub[above] < 0), "beyond θ⁺ every admissible velocity must decrease θ"
        assert np.all(lb[~above] > 0), "below θ⁻ every admissible velocity must increase θ"
    # Far outside: full speed back.
    lb, ub = _bounds(np.array([3.5, -3.5, 0.0, 2.99]))
    np.testing.assert_allclose(lb[:2], [-1.0, 1.0])
    np.testing.assert_allclose(ub[:2], [-1.0, 1.0])
    assert lb[3] < 0 < ub[3]


def test_tick_qp_bounds_outside_limits(problems):
    _, sc, robot, cp = problems[0]
    q = np.array([3.3, -1.0, -0.8, 0.0])
    P = cp.build(q, 0.0).problem
    assert np.all(P.lb <= P.ub)
    assert P.ub[0] < 0


# ---------------------------------------------------------------- class-K functions


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_class_k_kinds(kind):
    g = ClassK.of_kind(kind, 200.0, 5.0)
    x = np.concatenate([[0.0], np.geomspace(1e-6, 2.0, 300)])
    v = g(x)
    assert v[0] == 0.0
    assert np.all(np.diff(v) > 0)
    expected = {
        "linear": 200.0 * x,
        "quadratic": 200.0 * x**2,
        "tanh": 200.0 * np.tanh(5.0 * x),
        "sigmoid": 200.0 / (1.0 + np.exp(-x)) - 100.0,
    }[kind]
    np.testing.assert_allclose(v, expected, rtol=1e-12, atol=1e-12)
    D = np.array([-0.05, 0.0, 0.05])
    s = [signed_rate(x, g(np.array([abs(x)]))[0], 0.0) for x in D]
    np.testing.assert_allclose(s, [-g(0.05)[()], 0.0, g(0.05)[()]])
    # The discrete-time cap: sgn(D) min(g(|D|), |D|/Δt).
    dt = 1e-3
    capped = [signed_rate(x, g(np.array([abs(x)]))[0], dt) for x in D]
    np.testing.assert_allclose(capped, np.sign(D) * np.minimum(g(np.abs(D)), np.abs(D) / dt))


def test_class_k_bad_kind_or_parameter():
    with pytest.raises(InvalidClassK, match="cubic"):
        ClassK.of_kind("cubic", 1.0)
    with pytest.raises(InvalidClassK):
        ClassK.of_kind("linear", -1.0)
    with pytest.raises(InvalidClassK):
        ClassK.of_kind("tanh", 1.0, 0.0)


def test_class_k_from_callable():
    g = ClassK.from_callable(lambda x: 3.0 * x + x**3)
    assert g.kind == "custom"
    np.testing.assert_allclose(g(np.array([0.0, 1.0])), [0.0, 4.0])
    with pytest.raises(InvalidClassK, match="g\\(0\\)"):
        ClassK.from_callable(lambda x: x + 1.0)
    with pytest.raises(InvalidClassK, match="increasing"):
        ClassK.from_callable(lambda x: -x)
    with pytest.raises(InvalidClassK, match="increasing"):
        ClassK.from_callable(np.sin)  # increases on [0, π/2] only
    with pytest.raises(InvalidClassK):
        ClassK.from_callable(lambda x: 1 / 0)
    with pytest.raises(InvalidClassK):
        ClassK.from_callable(lambda x: 1.0)  # wrong shape


# ---------------------------------------------------------------- obstacle rows (8)


def _distances(robot, obstacles, q, t):
    """|A_i − O_j| in (9)'s row order (i-major)."""
    pts = robot.kinematics(q).points.copy()
    o = np.concatenate([ob.reference_points(t) for ob in obstacles])
    return np.linalg.norm(pts[:, None, :] - o[None, :, :], axis=2).reshape(-1)


def test_obstacle_rows_match_finite_differences(problems):
    rng = np.random.default_rng(8)
    h = 1e-6
    checked = 0
    for name, sc, robot, cp in problems:
        d = sc.parameters.safety_distance
        for _ in range(5):
            q = random_q(rng, robot, margin=0.01)
            t = float(rng.uniform(0, 20))
            qdot = rng.uniform(-1, 1, size=4)
            tick = cp.build(q, t)
            P = tick.problem
            assert P.G.shape == (cp.n_rows, 4)
            live = np.flatnonzero(tick.pairs[:, 0] == 0)  # the slots holding an obstacle pair
            checked += live.size
            keys = tick.pairs[live, 1] * cp.obstacle_count + tick.pairs[live, 2]
            dist = _distances(robot, sc.obstacles, q, t)[keys]
            # G θ̇ = −d|O A|/dt along θ̇ (obstacle frozen).
            ddist = (
                _distances(robot, sc.obstacles, q + h * qdot, t)[keys]
                - _distances(robot, sc.obstacles, q - h * qdot, t)[keys]
            ) / (2 * h)
            np.testing.assert_allclose(P.G[live] @ qdot, -ddist, atol=1e-7, err_msg=name)
            # h = sgn(D) g(|D|) + ∂|O A|/∂t (the obstacle's own motion, q frozen).
            dtime = (
                _distances(robot, sc.obstacles, q, t + h)[keys]
                - _distances(robot, sc.obstacles, q, t - h)[keys]
            ) / (2 * h)
            # (unavoidable rows are relaxed to half the fastest separation the box allows)
            want = np.sign(dist - d) * sc.parameters.class_k(np.abs(dist - d)) + dtime
            want = np.array([relaxed(P.G[s], w, P.lb, P.ub) for s, w in zip(live, want, strict=True)])
            np.testing.assert_allclose(P.h[live], want, atol=1e-7, rtol=1e-9, err_msg=name)
            np.testing.assert_allclose(tick.clearance[live], dist, atol=1e-12)
    assert checked > 20  # rows exist only for pairs within the activation distance: some did
