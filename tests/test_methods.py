"""The Table-1 methods (rnnctl.methods): formulas, agreement with the QP baselines, errors."""

from __future__ import annotations

import numpy as np
import pytest

from rnnctl import InvalidInput, load_scenario, simulate
from rnnctl.controller import Controller
from rnnctl.methods import (
    METHODS,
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


@pytest.mark.parametrize("method", [m for m in METHODS if m != "pink"])
def test_every_method_runs_inside_the_box(method):
    sc = _scene("moving-obstacle", 0.5)
    result = simulate(sc, controller=make_controller(method, sc.control_problem(), DT))
    m = result.metrics
    assert m.solver == method
    assert np.all(np.isfinite(result.trajectory.qdot))
    assert m.max_velocity_limit_violation_rad_s <= 1e-9
    assert m.stopped_ticks == 0


def test_exact_qp_is_the_qpsolvers_daqp_solution():
    sc = _scene("moving-obstacle", 1.0)
    ours = simulate(sc, controller=Controller(sc.control_problem(), ExactQP(), DT)).trajectory
    ref = simulate(sc, controller=Controller(sc.control_problem(), "daqp", DT)).trajectory
    np.testing.assert_allclose(ours.qdot, ref.qdot, atol=1e-9)
    np.testing.assert_array_equal(ours.infeasible, ref.infeasible)
    assert ours.infeasible.any()  # the softened fallback ran too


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
