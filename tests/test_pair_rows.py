"""The pair rows of (8)–(9): Jacobians on both sides, broadphase and budget, unavoidable rows.

Independent checks: finite differences of distances computed from Pinocchio's own frame
placements (not the compiled kinematics), the reference QP of tests/reference.py, and
closed loops graded by the clearance they keep.
"""

from __future__ import annotations

import functools

import numpy as np
import pinocchio as pin
import pytest

from rnnctl import Controller, load_robot
from rnnctl.obstacles import Box, PointSet, Sphere
from rnnctl.qp import ControlParameters, ControlProblem, FixedPoint, PoseTask
from rnnctl.qp.bodies import SelfCollision
from rnnctl.qp.obstacle_rows import KIND, OBSTACLE_PAIR, PAIR_A, PAIR_B, SELF_PAIR, UNAVOIDABLE
from rnnctl.scenario import parse_scenario

EPS = 1e-6


@functools.cache
def panda():
    return load_robot("panda")


def _frame_positions(robot, q):
    """Every critical point's centre from Pinocchio's frame placements (shape (a, 3))."""
    model, data = robot.model, robot.model.createData()
    pin.framesForwardKinematics(model, data, q)
    return np.array([data.oMf[f].translation for f in robot.point_frame_ids])


def _assembled(robot, obstacles, q, self_collision=None, **kw):
    problem = ControlProblem(
        robot, obstacles, FixedPoint(np.zeros(3)), ControlParameters(**kw), self_collision=self_collision
    )
    asm = Controller(problem, "daqp").assembly
    robot.compute(q)
    asm.fill(q, 0.0)
    return problem, asm


def test_self_pair_row_is_the_gradient_of_the_distance_on_both_sides():
    """−G of a self row is ∂|A_i − A_k|/∂θ (both spheres move), to finite-difference accuracy."""
    robot = panda()
    rng = np.random.default_rng(3)
    checked, far_side = 0, 0.0
    for _ in range(20):
        q = rng.uniform(robot.q_min, robot.q_max)
        _, asm = _assembled(robot, [], q, activation_distance=10.0)
        rows = asm.rows
        for sl in np.flatnonzero(rows[:, KIND] == SELF_PAIR)[:5]:
            i, k = int(rows[sl, PAIR_A]), int(rows[sl, PAIR_B])
            assert robot.point_links[i] != robot.point_links[k]
            grad = np.zeros(robot.n)
            for j in range(robot.n):
                dq = np.zeros(robot.n)
                dq[j] = EPS
                p_plus = _frame_positions(robot, robot.integrate(q, dq, 1.0))
                p_minus = _frame_positions(robot, robot.integrate(q, -dq, 1.0))
                grad[j] = (
                    np.linalg.norm(p_plus[i] - p_plus[k]) - np.linalg.norm(p_minus[i] - p_minus[k])
                ) / (2 * EPS)
            np.testing.assert_allclose(-asm.G[sl], grad, atol=1e-6)
            n = asm.rows[sl, 3:6]
            far_side = max(far_side, np.abs(n @ asm.jac[1 + k, :3]).max())  # B's own motion
            checked += 1
    assert checked >= 20
    assert far_side > 0.1  # both spheres moved: a row without J_B would have failed


def test_obstacle_pair_row_is_the_gradient_of_the_distance():
    robot = panda()
    q = robot.home
    p = _frame_positions(robot, q)
    sphere = Sphere(p[10] + [0.15, 0.05, 0.0], 0.05)
    _, asm = _assembled(
        robot, [sphere], q, SelfCollision(enabled=False), activation_distance=10.0, row_budget=1000
    )
    rows = asm.rows
    obst = np.flatnonzero(rows[:, KIND] == OBSTACLE_PAIR)
    assert obst.size == robot.a  # every sphere's row: the budget holds them all
    for sl in obst:
        i = int(rows[sl, PAIR_A])
        grad = np.zeros(robot.n)
        for j in range(robot.n):
            dq = np.zeros(robot.n)
            dq[j] = EPS
            d_plus = np.linalg.norm(_frame_positions(robot, robot.integrate(q, dq, 1.0))[i] - sphere.center)
            d_minus = np.linalg.norm(_frame_positions(robot, robot.integrate(q, -dq, 1.0))[i] - sphere.center)
            grad[j] = (d_plus - d_minus) / (2 * EPS)
        np.testing.assert_allclose(-asm.G[sl], grad, atol=1e-6)


def test_broadphase_builds_rows_only_within_the_activation_distance():
    """Rows exist for exactly the pairs with D < activation; the rest of the slots are inactive."""
    robot = panda()
    q = robot.home
    p = _frame_positions(robot, q)
    sphere = Sphere(p[5] + [0.0, 0.0, 0.2], 0.03)
    d, act = 0.05, 0.08
    _, asm = _assembled(
        robot,
        [sphere],
        q,
        SelfCollision(enabled=False),
        safety_distance=d,
        activation_distance=act,
        row_budget=1000,
    )
    D = np.linalg.norm(p - sphere.center, axis=1) - sphere.radius - robot.radii - d
    want = {int(i) for i in np.flatnonzero(D < act)}
    obst = asm.rows[:, KIND] == OBSTACLE_PAIR
    got = {int(i) for i in asm.rows[obst, PAIR_A]}
    assert want and got == want
    inactive = asm.rows[:, KIND] < 0
    assert np.all(asm.G[inactive] == 0) and np.all(asm.h[inactive] >= 1e9)


def test_row_budget_keeps_the_nearest_pairs_and_counts_the_rest():
    robot = panda()
    q = robot.home
    p = _frame_positions(robot, q)
    cloud = PointSet(p[[3, 8, 12, 20]] + [0.0, 0.0, 0.12])
    off = SelfCollision(enabled=False)
    _, asm = _assembled(robot, [cloud], q, off, safety_distance=0.02, activation_distance=1.0, row_budget=5)
    D = np.linalg.norm(p[:, None] - cloud.points0[None], axis=2) - robot.radii[:, None] - 0.02
    order = np.sort(D.ravel())
    kept = asm.rows[:, 2]
    assert asm.G.shape[0] == 5
    np.testing.assert_allclose(np.sort(kept), order[:5], rtol=0, atol=1e-12)
    assert asm.params[23] == int(np.count_nonzero(D < 1.0)) - 5  # P_DROPPED


def test_distant_boxes_leave_the_qp_as_without_them():
    """40 boxes 2 m away build no row: every QP solver moves the arm as with no obstacle."""
    robot = panda()
    x = robot.kinematics(robot.home).frame_position
    R = robot.kinematics(robot.home).frame_rotation
    boxes = [Box([2 + 0.3 * i, 2, 0.5], [0.1] * 3) for i in range(40)]
    for solver in ("daqp", "osqp", "proxqp"):
        commands = []
        for obstacles in (boxes, []):
            problem = ControlProblem(
                robot, obstacles, FixedPoint(x + [0.3, 0, 0], orientation=R),
                ControlParameters(safety_distance=0.01), task=PoseTask(),
            )  # fmt: skip
            c = Controller(problem, solver)
            q = robot.home.copy()
            for k in range(3):
                qd = c.step(q, k * 1e-3)
                assert not c.info.stopped, solver
                q = robot.integrate(q, qd, 1e-3)
            commands.append(qd)
        assert np.linalg.norm(commands[1]) > 1.0
        np.testing.assert_allclose(commands[0], commands[1], atol=1e-6, err_msg=solver)


@functools.cache
def _base_run(solver: str):
    """A panda with a body on its fixed base, holding its tool still; one sphere drives into
    the base column (low, below every moving link), another comes at the forearm.

    Returns (unavoidable rows per tick, the moving spheres' clearance per tick, the
    moving spheres ever in an unavoidable row, d, stopped ticks, the tool's drift [m]).
    """
    base = {"name": "base", "frame": "panda_link0", "offset": [0.0, 0.0, 0.06], "radius": 0.08}
    robot = load_robot("panda", extra_points=[base])
    fixed = robot.point_links.index("panda_link0")
    q = robot.home.copy()
    kin = robot.kinematics(q)
    d = 0.02
    low = Sphere([0.6, 0.0, 0.04], 0.03, velocity=[-0.3, 0.0, 0.0])
    elbow = kin.points[np.array(robot.point_links) == "panda_link4"].mean(axis=0)  # the elbow's spheres
    side = Sphere(elbow + [0.0, 0.45, 0.0], 0.04, velocity=[0.0, -0.15, 0.0])
    problem = ControlProblem(robot, [low, side], FixedPoint(kin.x), ControlParameters(safety_distance=d))
    c = Controller(problem, solver)
    unavoidable, clear, flagged, stopped = [], [], set(), 0
    asm = c.assembly
    for k in range(3000):
        qd = c.step(q, k * 1e-3)
        unavoidable.append(c.info.unavoidable)
        stopped += c.info.stopped
        hit = asm.rows[:, UNAVOIDABLE] > 0
        flagged |= {int(i) for i in asm.rows[hit, PAIR_A]}
        cl = c.clearance.copy()
        cl[fixed] = np.inf
        clear.append(cl)
        q = robot.integrate(q, qd, 1e-3)
    drift = float(np.linalg.norm(robot.kinematics(q).x - kin.x))
    flagged.discard(fixed)
    return np.array(unavoidable), np.array(clear), flagged, d, stopped, drift


@pytest.mark.parametrize("solver", ["rnn", "daqp", "osqp", "proxqp"])
def test_an_obstacle_driving_into_the_base_is_flagged_alike_and_the_rest_kept(solver):
    unavoidable, clear, flagged, d, stopped, drift = _base_run(solver)
    reference = _base_run("daqp")[0]
    assert unavoidable.sum() > 300  # the low sphere reaches the base: its row is unavoidable
    np.testing.assert_array_equal(unavoidable > 0, reference > 0)
    assert not flagged  # only the base's row was unavoidable
    assert clear.min() >= d - 1e-3  # the forearm kept d from the other sphere meanwhile
    assert clear.min() < d + 0.01  # and that sphere did come close
    assert stopped == 0 and drift < 1e-3  # the arm did not freeze: it held its tool


@pytest.mark.parametrize("solver", ["rnn", "daqp", "osqp", "proxqp"])
def test_every_solver_moves_the_arm_out_when_it_starts_in_contact(solver):
    robot = load_robot("iiwa14")
    q = robot.configuration(np.array([0.0, 0.5, 0.0, -1.0, 0.0, 0.8, 0.0]))
    k = robot.kinematics(q)
    point = PointSet([k.points[3]])  # exactly on a critical point
    d = 0.1
    problem = ControlProblem(robot, [point], FixedPoint(k.x), ControlParameters(safety_distance=d))
    c = Controller(problem, solver)
    for tick in range(1000):
        qd = c.step(q, tick * 1e-3)
        q = robot.integrate(q, qd, 1e-3)
    assert c.clearance.min() >= d - 1e-3, solver


def test_self_collision_setting_is_checked():
    with pytest.raises(Exception, match="margin"):
        SelfCollision(margin=float("nan"))
    with pytest.raises(Exception, match="margin"):
        SelfCollision(margin=-0.01)
    with pytest.raises(Exception, match="allowed"):
        SelfCollision(pairs=object())
    with pytest.raises(Exception, match="activation_distance"):
        ControlParameters(activation_distance=0.0)
    with pytest.raises(Exception, match="row_budget"):
        ControlParameters(row_budget=0)


def test_the_log_of_a_10_s_run_stays_small_whatever_the_pair_count(tmp_path):
    """A panda reaching among 31 cuboids (27 spheres × 31 + its self pairs: over 1,000 pairs)
    for 10 s at 1 kHz: the log holds the nearest pairs and per-body clearances, not one value
    per pair, and trajectory.npz stays under 10 MB."""
    from rnnctl.sim import simulate
    from rnnctl.sim.run_folder import TRAJECTORY_FILE, write_run_files

    rng = np.random.default_rng(0)
    data = {
        "robot": "panda",
        "duration": 10.0,
        "q0": panda().home[:7].tolist(),
        "controller": {"safety_distance": 0.02},
        "task": {"kind": "position"},
        "target": {"kind": "circle", "center": [0.3, 0.0, 0.5], "radius": 0.1, "angular_velocity": 0.6},
        "obstacles": [
            {"kind": "box", "center": c.tolist(), "half_extents": [0.05, 0.05, 0.05]}
            for c in rng.uniform([-0.8, -0.8, 0.0], [0.8, 0.8, 1.0], (80, 3))
            if np.linalg.norm(c[:2]) > 0.45
        ][:31],
    }
    sc = parse_scenario(data, "clutter.toml")
    result = simulate(sc, "rnn", geometry=False)
    n_points = len(result.controller.problem.robot.radii)
    assert len(sc.obstacles) == 31 and result.controller.problem.pair_keys > 31 * n_points
    write_run_files(result, tmp_path)
    assert (tmp_path / TRAJECTORY_FILE).stat().st_size < 10e6
