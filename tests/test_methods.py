"""The Table-1 methods (rnnctl.methods): formulas, agreement with the QP baselines, errors."""

from __future__ import annotations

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


def test_pink_peer_tracks_and_skips_what_it_cannot_express():
    pytest.importorskip("pink")
    from rnnctl.methods import PinkUnsupported

    sc = _scene("panda-sphere", 0.3)
    result = simulate(sc, controller=make_controller("pink", sc.control_problem(), DT))
    assert result.metrics.stopped_ticks == 0
    assert result.metrics.min_clearance_m > 0
    with pytest.raises(PinkUnsupported, match="Cylinder"):
        make_controller("pink", _scene("iiwa-cylinder").control_problem(), DT)
