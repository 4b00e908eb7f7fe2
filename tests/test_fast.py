"""The fast tick gives the reference controller's θ̇; the batched mode gives the single-arm one."""

from __future__ import annotations

import numpy as np
import pytest

from rnnctl.controller import Controller
from rnnctl.exceptions import InvalidInput
from rnnctl.fast import BatchedFastController, FastController, simulate_fast
from rnnctl.scenario import load_scenario
from rnnctl.solvers import make_solver
from rnnctl.solvers.rnn import RNNSettings

# Linear and quadratic class-K use the same floating-point operations as rnnctl.qp, so the
# commands agree to round-off. tanh and sigmoid go through numba's libm instead of numpy's
# SIMD exp/tanh (1 ulp apart in B); on infeasible ticks the multipliers reach 1/μ1 = 1e6,
# which scales that ulp up to ~1e-7 in θ̇.
CASES = [
    ("single-obstacle", 1e-12),
    ("envelope", 1e-12),
    ("moving-obstacle", 1e-12),
    ("class-k-quadratic", 1e-12),
    ("class-k-tanh5", 1e-6),
    ("multi-obstacle", 1e-6),
]


def _compare(name: str, ticks: int, settings: RNNSettings | None = None) -> float:
    s = load_scenario(name)
    problem = s.control_problem()
    st = settings or s.rnn
    ref = Controller(problem, make_solver("rnn", s.control_dt, st), s.control_dt)
    fast = FastController(problem, st, s.control_dt)
    q, worst = s.q0.astype(float).copy(), 0.0
    for k in range(ticks):
        t = k * s.control_dt
        a = ref.step(q, t)
        b = fast.step(q, t)
        worst = max(worst, float(np.abs(a - b).max()))
        q = q + s.control_dt * a
    return worst


@pytest.mark.parametrize("name,tol", CASES)
def test_fast_equals_reference_controller(name, tol):
    assert _compare(name, 600) <= tol


def test_fast_equals_reference_fixed_steps():
    assert _compare("single-obstacle", 400, RNNSettings(tolerance=0.0, substeps=2)) <= 1e-12


def test_fast_without_avoidance_matches():
    s = load_scenario("single-obstacle").with_overrides(avoidance=False)
    problem = s.control_problem()
    ref = Controller(problem, make_solver("rnn", s.control_dt, s.rnn), s.control_dt)
    fast = FastController(problem, s.rnn, s.control_dt)
    q = s.q0.copy()
    for k in range(200):
        a = ref.step(q, k * s.control_dt)
        assert np.abs(a - fast.step(q, k * s.control_dt)).max() <= 1e-12
        np.testing.assert_allclose(fast.clearance, ref.last_qp.clearance, atol=1e-14)
        q = q + s.control_dt * a


def test_batched_equals_unbatched():
    s = load_scenario("multi-obstacle")
    problem = s.control_problem()
    N, dt = 5, s.control_dt
    rng = np.random.default_rng(0)
    gains = np.linspace(4.0, 12.0, N)
    dsafe = np.linspace(0.05, 0.15, N)
    kgain = np.linspace(100.0, 300.0, N)
    batch = BatchedFastController(
        problem, N, s.rnn, dt, gain=gains, safety_distance=dsafe, class_k_gain=kgain
    )
    singles = []
    for i in range(N):
        from dataclasses import replace

        from rnnctl.qp.class_k import ClassK
        from rnnctl.qp.problem import ControlProblem

        params = replace(
            problem.parameters,
            gain=float(gains[i]),
            safety_distance=float(dsafe[i]),
            class_k=ClassK.of_kind("sigmoid", float(kgain[i])),
        )
        singles.append(
            FastController(
                ControlProblem(problem.robot, problem.obstacles, problem.target, params), s.rnn, dt
            )
        )
    q = s.q0 + 0.05 * rng.standard_normal((N, s.q0.size))
    for k in range(300):
        qd = batch.step(q, k * dt).copy()
        for i in range(N):
            assert np.array_equal(qd[i], singles[i].step(q[i].copy(), k * dt))
        q = q + dt * qd


def test_fast_rejects_paper_variant_and_bad_shapes():
    s = load_scenario("single-obstacle")
    with pytest.raises(InvalidInput):
        FastController(s.control_problem(), RNNSettings.paper())
    batch = BatchedFastController(s.control_problem(), 2)
    with pytest.raises(InvalidInput):
        batch.step(np.zeros((3, 4)), 0.0)


def test_simulate_fast_is_safe():
    run = simulate_fast(load_scenario("single-obstacle"), duration=1.0)
    assert run.q.shape == (1001, 4)
    assert np.all(np.isfinite(run.qdot))
    assert run.min_clearance.min() >= 0.1 - 1e-3
