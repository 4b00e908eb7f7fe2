"""The Table-1 methods (rnnctl.methods): formulas, agreement with the QP baselines, errors."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import qpsolvers

from rnnctl import InvalidInput, load_scenario, simulate
from rnnctl.controller import Controller
from rnnctl.methods import (
    ExactQP,
    NullSpace,
    PotentialField,
    UnknownMethod,
    VelocityDamper,
    ZhangWang,
    make_controller,
)
from rnnctl.qp.obstacle_rows import INACTIVE, KIND, MARGIN, NORMAL, UNAVOIDABLE, VELOCITY

DT = 0.002


def _scene(name: str, duration: float = 1.0):
    return load_scenario(name).with_overrides(duration=duration)


def _assembled(name: str, t: float = 0.3):
    sc = _scene(name)
    c = Controller(sc.control_problem(), ExactQP(), DT)
    q = c.robot.configuration(sc.q0)
    c.step(q, t)
    return c.assembly


#: Each method on single-obstacle (2 s at Δt = 2 ms; (11) is infeasible for the first 0.8 s,
#: d = 0.1 m): (min clearance [m] or None for "≥ d − 1 mm", final tracking error bound [m] as
#: (low, high)). Measured; the methods with the paper's rows (11d) keep d and track to 5e-6 m
#: once (11) is feasible again; the potential field and the null-space term act only near
#: the obstacle and come as close as no avoidance does (0.0736 m); the paper's network as
#: written (explicit Euler) lags: 0.0736 m, and 0.46 mm off the path at 2 s (3.5 cm before the
#: pair rows relaxed its unavoidable rows as every solver's).
METHOD_FIGURES = {
    "rnn": (None, (0.0, 1e-4)),
    "daqp": (None, (0.0, 1e-4)),
    "zhang-wang": (None, (0.0, 1e-4)),
    "damper": (None, (0.0, 1e-4)),
    "rnn-paper": (0.0736, (1e-4, 2e-3)),
    "apf": (0.0736, (5e-3, 2e-2)),
    "null-space": (0.0736, (0.0, 1e-4)),
}


@pytest.mark.parametrize("method", sorted(METHOD_FIGURES))
def test_each_method_keeps_its_clearance_and_tracks(method):
    sc = _scene("single-obstacle", 2.0)
    result = simulate(sc, controller=make_controller(method, sc.control_problem(), DT))
    m = result.metrics
    assert m.solver == method and m.stopped_ticks == 0
    low, (lo, hi) = METHOD_FIGURES[method]
    d = sc.parameters.safety_distance
    if low is None:
        assert m.min_clearance_m >= d - 1e-3, m.min_clearance_m
    else:
        assert m.min_clearance_m == pytest.approx(low, abs=2e-4)
    assert lo <= m.tracking_error_final_m <= hi, m.tracking_error_final_m


def test_exact_qp_is_quadprogs_solution_of_every_tick():
    """ExactQP (DAQP on the assembly's own arrays) against a different exact solver, quadprog's
    dual active set, on QP (11) of every 5th tick of a closed loop: the same θ̇ where (11) is
    feasible, the same verdict where it is not (then ExactQP softens it and says so)."""
    sc = _scene("single-obstacle", 1.5)  # (11) infeasible for the first 0.8 s, then feasible
    c = Controller(sc.control_problem(), ExactQP(control_dt=DT), DT)
    q = c.robot.configuration(sc.q0)
    feasible = infeasible = 0
    for k in range(round(sc.duration / DT) + 1):
        qdot = c.step(q, k * DT)
        if k % 5 == 0:
            other = qpsolvers.solve_problem(c.last_qp.problem, "quadprog")
            if c.info.infeasible:
                infeasible += 1
                assert not other.found, f"tick {k}: quadprog solves the QP ExactQP calls infeasible"
            else:
                feasible += 1
                assert other.found, f"tick {k}: quadprog finds no solution"
                np.testing.assert_allclose(qdot, other.x, rtol=0, atol=1e-7, err_msg=f"tick {k}")
        q = c.robot.integrate(q, qdot, DT)
    assert feasible > 10 and infeasible > 10  # both are graded


def test_zhang_wang_rows_drop_only_the_obstacle_velocity():
    for name, moving in (("single-obstacle", False), ("moving-obstacle", True)):
        asm = _assembled(name)
        h = asm.h.copy()
        ZhangWang().obstacle_bounds(asm)
        live = asm.rows[:, KIND] >= 0
        assert live.any() and np.all(asm.h[~live] == INACTIVE)
        live &= asm.rows[:, UNAVOIDABLE] == 0  # (8) as assembled, not relaxed
        rows, h = asm.rows[live], h[live]
        nv = np.einsum("ij,ij->i", rows[:, NORMAL : NORMAL + 3], rows[:, VELOCITY : VELOCITY + 3])
        np.testing.assert_allclose(asm.h[live], 200.0 * rows[:, MARGIN], rtol=1e-12)
        np.testing.assert_allclose(asm.h[live], h + nv, atol=1e-12)  # (8) with g = 200|D|, minus −nᵀȮ
        assert np.abs(nv).max() > 1e-3 if moving else np.abs(nv).max() == 0.0


def test_damper_rows_are_neo_within_the_influence_distance():
    asm = _assembled("multi-obstacle")
    VelocityDamper(gain=1.0, influence_width=0.25).obstacle_bounds(asm)
    D = asm.rows[:, MARGIN]
    nv = np.einsum("ij,ij->i", asm.rows[:, NORMAL : NORMAL + 3], asm.rows[:, VELOCITY : VELOCITY + 3])
    inside = D < 0.25
    assert inside.any() and (~inside).any()
    np.testing.assert_allclose(asm.h[inside], D[inside] / 0.25 - nv[inside], rtol=1e-12)
    assert np.all(asm.h[~inside] == INACTIVE)


def test_potential_field_is_the_pseudo_inverse_task_plus_jacobian_transpose_repulsion():
    asm = _assembled("multi-obstacle")
    apf = PotentialField()
    Jp = np.linalg.solve(asm.A @ asm.A.T + 1e-4 * np.eye(2), asm.A).T  # λ = 1e-2
    D = asm.rows[:, MARGIN]
    near = D < apf.influence
    v = apf.speed / (1.0 + np.exp((2.0 * D / apf.influence - 1.0) * apf.shape))
    expected = Jp @ asm.b - (v * near) @ asm.G  # −G row = (J_aiᵀ n_ij)ᵀ
    assert near.any()
    np.testing.assert_allclose(apf.command(asm), expected, rtol=1e-10, atol=1e-12)
    rates = -asm.G @ (apf.command(asm) - Jp @ asm.b)  # ḋ the repulsion adds at each pair
    assert (v * near) @ rates > 0  # a gradient step on the repulsive potential


def test_null_space_term_leaves_the_task_and_increases_the_nearest_distance():
    asm = _assembled("multi-obstacle")
    ns = NullSpace()
    Jp = np.linalg.solve(asm.A @ asm.A.T + 1e-4 * np.eye(2), asm.A).T
    D = asm.rows[:, MARGIN]
    k = int(np.argmin(D))
    k0 = ns.gain * (1.0 - max(D[k], 0.0) / ns.influence) ** 2
    grad = -asm.G[k]
    extra = k0 * (grad - Jp @ (asm.A @ grad))
    np.testing.assert_allclose(ns.command(asm), Jp @ asm.b + extra, rtol=1e-10, atol=1e-12)
    assert grad @ extra > 0  # the nearest pair moves apart
    assert np.abs(asm.A @ extra).max() < 1e-3 * np.abs(extra).max()  # (almost) in the null space of J


def test_bad_method_and_parameters_raise():
    sc = _scene("single-obstacle")
    with pytest.raises(UnknownMethod, match="unknown method 'nope'"):
        make_controller("nope", sc.control_problem(), DT)
    for bad in (
        lambda: PotentialField(speed=-1),
        lambda: NullSpace(gain=0),
        lambda: ZhangWang(gain=np.nan),
        lambda: VelocityDamper(influence_width=0.0),
    ):
        with pytest.raises(InvalidInput):
            bad()


def test_pink_peer_tracks_and_keeps_clearance_on_spheres_and_cylinders():
    pytest.importorskip("pink")
    for name in ("panda-sphere", "iiwa-cylinder"):  # pink 4.4's own barriers cannot hold a cylinder
        sc = _scene(name, 0.3)
        result = simulate(sc, controller=make_controller("pink", sc.control_problem(), DT))
        assert result.metrics.stopped_ticks == 0
        assert result.metrics.min_clearance_m > sc.parameters.safety_distance - 1e-3


def test_pink_barrier_rows_are_pinks_own_collision_barrier_on_coal_shapes():
    """The barrier pink gets from rnnctl's rows equals pink's ``SelfCollisionBarrier`` on a
    collision model of the points' spheres and the obstacle's coal cylinder (coal's distances
    and pink's witness-point Jacobians: an independent computation)."""
    pink = pytest.importorskip("pink")
    import coal
    import pinocchio as pin

    from rnnctl.methods.pink_ import clearance_barrier, moving_points

    sc = _scene("iiwa-cylinder")
    sc = replace(
        sc, parameters=replace(sc.parameters, activation_distance=10.0)
    )  # rows for all pairs, as pink's
    c = Controller(sc.control_problem(), ExactQP(), DT)
    q = c.robot.configuration(sc.q0)
    c.step(q, 0.0)
    robot, problem = c.robot, c.problem
    geometry = pin.GeometryModel()
    for cp in moving_points(robot):
        frame = robot.model.frames[robot.model.getFrameId(f"rnnctl_cp_{cp.name}")]
        geometry.addGeometryObject(
            pin.GeometryObject(cp.name, frame.parentJoint, frame.placement, coal.Sphere(cp.radius))
        )
    (shape,) = problem.obstacles[0].coal_geometries()
    where = problem.obstacles[0].coal_placement(problem.prims[0], problem.reference_points(0.0)[0])
    ob = geometry.addGeometryObject(pin.GeometryObject("cylinder", 0, where, shape))
    for i in range(ob):
        geometry.addCollisionPair(pin.CollisionPair(i, ob))
    d = sc.parameters.safety_distance
    theirs = pink.barriers.SelfCollisionBarrier(4, d_min=d, safe_displacement_gain=0.0)
    config = pink.Configuration(robot.model, robot.model.createData(), q, collision_model=geometry)
    ours = clearance_barrier(4, 1.0)
    ours.select(c.assembly)
    h = theirs.compute_barrier(config)
    order = np.argsort(h)
    np.testing.assert_allclose(h[order], ours.compute_barrier(config), atol=1e-7)
    jacobian = theirs.compute_jacobian(config)[order]
    np.testing.assert_allclose(jacobian, ours.compute_jacobian(config), atol=1e-6)


def test_neo_slack_makes_an_infeasible_tick_feasible():
    """multi-obstacle starts where QP (11) has no solution (the exact QP softens); NEO's QP,
    with the task slack, is solved as posed: its equality and bounds hold (residuals computed
    here from the arrays), the slack takes what the task gives up, and no softening ran."""
    from rnnctl.methods import NEO, NEOController

    sc = _scene("multi-obstacle", 0.1)
    exact = Controller(sc.control_problem(), ExactQP(), DT)
    q = exact.robot.configuration(sc.q0)
    exact.step(q, 0.0)
    assert exact.info.infeasible
    neo = NEOController(sc.control_problem(), NEO(), DT)
    qdot = neo.step(q, 0.0)
    assert not neo.info.infeasible and not neo.info.stopped
    asm, sol = neo.assembly, neo.last_solution
    slack = sol.extras["slack"]
    np.testing.assert_allclose(asm.A @ qdot + slack, asm.b, atol=1e-8)
    assert np.abs(slack).max() > 1e-3  # the task gave way
    assert np.all(np.abs(qdot) <= exact.robot.v_max + 1e-12)
    assert np.all(asm.G @ qdot <= asm.h + 1e-8)  # NEO's damper rows (asm.h holds them now)


def test_neo_manipulability_term_raises_manipulability_on_a_free_run():
    from rnnctl.methods import NEO, NEOController, NEOParameters
    from rnnctl.methods.neo import Manipulability

    sc = load_scenario("iiwa-cylinder").with_overrides(duration=1.0, avoidance=False)
    robot = sc.load_robot()
    meter = Manipulability(robot, [0, 1, 2])
    q = robot.configuration(sc.q0)
    m0, grad = meter.gradient(q)
    steps = np.eye(robot.n) * 1e-6
    value = meter.value
    fd = [(value(robot.integrate(q, s, 1.0)) - value(robot.integrate(q, -s, 1.0))) / 2e-6 for s in steps]
    np.testing.assert_allclose(grad, fd, atol=1e-7)  # Pinocchio's ∂J/∂θ against finite differences
    final = {}
    for gain in (0.0, 1.0):
        c = NEOController(sc.control_problem(robot), NEO(NEOParameters(manipulability_gain=gain)), DT)
        log = simulate(sc, controller=c, geometry=False).trajectory
        final[gain] = np.mean([meter.value(qk) for qk in log.q[-50:]])
        assert log.stopped.sum() == 0
    assert final[1.0] > 1.05 * final[0.0], final
