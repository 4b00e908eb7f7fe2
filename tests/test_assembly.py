"""The compiled assembly of QP (11) against its readable reference form, on every scenario.

Also: the zero-copy kinematics against Pinocchio's getFrameJacobian, the fused RNN tick
against RNN.step on the same QP, the batched controller against single arms.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest
import qpsolvers
from reference import assert_rows_match, frames, pair_rows, qp11

from rnnctl.batched import BatchedController
from rnnctl.controller import Controller
from rnnctl.exceptions import InvalidInput
from rnnctl.scenario import load_scenario, shipped_scenarios
from rnnctl.solvers import RNN

SCENARIOS = sorted(shipped_scenarios())


def _states(sc, robot, count, seed):
    rng = np.random.default_rng(seed)
    lo, hi = np.maximum(robot.q_min, -3.0), np.minimum(robot.q_max, 3.0)
    return [(rng.uniform(lo, hi), float(rng.uniform(0.0, sc.duration))) for _ in range(count)]


#: Periods the assembly is compared at: 0 (no cap) and 50 ms, where the cap binds somewhere
#: for every shipped class-K function (wherever g(|D|) > |D|/0.05 s); at the scenarios' 1 ms
#: the paper's g = 200|D| stays below |D|/Δt and the cap binds only for steeper g.
PERIODS = (0.0, 0.05)


@pytest.mark.parametrize("name", SCENARIOS)
def test_compiled_assembly_equals_reference_with_the_discrete_time_cap(name):
    sc = load_scenario(name)
    robot = sc.load_robot()
    problem = sc.control_problem(robot)
    capped = 0
    for theta, t in [(sc.q0, 0.0), *_states(sc, robot, 25, 1)]:
        q = robot.configuration(theta)  # joint angles -> q (nq != nv for continuous joints: kinova)
        for dt in PERIODS:
            tick = problem.build(q, t, control_dt=dt)
            got, ref = tick.problem, qp11(problem, q, t, control_dt=dt)
            for key in ("P", "q", "A", "b", "lb", "ub"):
                a, b = getattr(got, key), getattr(ref, key)
                np.testing.assert_allclose(
                    a, b, rtol=0, atol=1e-12 * max(1.0, np.abs(b).max()), err_msg=f"{key} at dt={dt}"
                )
            assert_rows_match(problem, tick, q, t, control_dt=dt)
            if dt:
                rows, free = pair_rows(problem, q, t, control_dt=dt), pair_rows(problem, q, t)
                capped += int(np.any(rows.h != free.h))
    assert capped or not (problem.obstacle_rows or problem.self_rows), "the cap never bound"


@pytest.mark.parametrize("name", ["single-obstacle", "iiwa-cylinder", "panda-sphere"])
def test_kinematics_equal_get_frame_jacobian(name):
    sc = load_scenario(name)
    robot = sc.load_robot()
    for q, _ in _states(sc, robot, 20, 2):
        kin = robot.kinematics(q)
        pos, jac, rot = frames(robot, q)
        axes = list(robot.task_axes)
        np.testing.assert_allclose(kin.points, pos[1:, axes], atol=1e-12)
        np.testing.assert_allclose(kin.point_jacobians, jac[1:, :3][:, axes], atol=1e-12)
        np.testing.assert_allclose(kin.frame_jacobian, jac[0], atol=1e-12)
        np.testing.assert_allclose(kin.frame_rotation, rot, atol=1e-12)
    assert robot.views.zero_copy, "Pinocchio's data must be read without a binding call per frame"


def test_views_fall_back_to_copies_when_layout_differs(monkeypatch):
    from rnnctl.robot import kinematics

    monkeypatch.setattr(kinematics, "_matches", lambda view, data: False)
    sc = load_scenario("iiwa-cylinder")
    robot = sc.load_robot()
    assert not robot.views.zero_copy
    q = sc.q0 + 0.1
    pos, jac, _ = frames(robot, q)
    np.testing.assert_allclose(robot.kinematics(q).point_jacobians, jac[1:, :3], atol=1e-12)


@pytest.mark.parametrize("name", ["single-obstacle", "multi-obstacle", "iiwa-cylinder"])
def test_fused_tick_is_the_rnn_step_on_the_assembled_qp(name):
    """Controller('rnn') runs assembly + network in one compiled call; RNN.step on the
    same QP (through qpsolvers' Problem) must give the same command and state."""
    sc = load_scenario(name)
    problem = sc.control_problem()
    fused = Controller(problem, "rnn", sc.control_dt)
    plain = RNN(sc.rnn, sc.control_dt)
    q = sc.q0.copy()
    for k in range(300):
        t = k * sc.control_dt
        a = fused.step(q, t)
        b = np.clip(plain.step(fused.last_qp.problem).x, fused.assembly.lb, fused.assembly.ub)
        np.testing.assert_allclose(a, b, atol=1e-12, rtol=0)
        q = q + sc.control_dt * a
    np.testing.assert_allclose(fused.solver.lam, plain.lam, atol=1e-9, rtol=1e-12)


def test_batched_arms_equal_single_arms():
    sc = load_scenario("single-obstacle")
    problem = sc.control_problem()
    gains = np.array([4.0, 6.0, 8.0])
    batch = BatchedController(problem, 3, sc.rnn, sc.control_dt, gain=gains, safety_distance=[0.05, 0.1, 0.1])
    q = np.tile(sc.q0, (3, 1))
    singles = []
    for g, d in zip(gains, [0.05, 0.1, 0.1], strict=True):
        par = replace(sc, parameters=replace(sc.parameters, gain=g, safety_distance=d)).control_problem()
        singles.append((Controller(par, "rnn", sc.control_dt), sc.q0.copy()))
    for k in range(300):
        t = k * sc.control_dt
        qd = batch.step(q, t).copy()
        for p, (ctl, qs) in enumerate(singles):
            np.testing.assert_allclose(qd[p], ctl.step(qs, t), atol=1e-12)
            singles[p] = (ctl, qs + sc.control_dt * qd[p])
        q = q + sc.control_dt * qd
    with pytest.raises(InvalidInput):
        batch.step(np.zeros((2, 4)), 0.0)
    with pytest.raises(InvalidInput):
        BatchedController(problem, 0)


def test_qp_views_are_what_the_solvers_get():
    sc = load_scenario("single-obstacle")
    ctl = Controller(sc.control_problem(), "daqp", sc.control_dt)
    ctl.step(sc.q0, 0.0)
    qp = ctl.assembly.qp()
    assert isinstance(qp, qpsolvers.Problem)
    assert np.shares_memory(qp.A, ctl.assembly.fb) and np.shares_memory(qp.h, ctl.assembly.fb)
    assert pin.__version__
