"""Frozen iiwa QPs (11): the RNN's solve mode agrees with OSQP and ProxSuite; one closed loop."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import qpsolvers

from rnnctl.scenario import load_scenario
from rnnctl.sim import simulate
from rnnctl.solvers import RNN, OSQPSolver, ProxQPSolver
from rnnctl.solvers.kkt import kkt_residuals

N_PROBLEMS = 50


@pytest.fixture(scope="module")
def closed_loop():
    """iiwa-cylinder shortened to 12 s (steady from 6 s, after one half turn), with the RNN."""
    scenario = replace(load_scenario("iiwa-cylinder").with_overrides(duration=12.0), steady_after=6.0)
    return simulate(scenario, "rnn")


@pytest.fixture(scope="module")
def problems(closed_loop):
    """At least 50 feasible frozen QPs at random collision-free iiwa states (seeded).

    A uniformly random configuration is about 1 m from x_d(t), so (11b) asks for several
    m/s and (11) is infeasible; the states are drawn instead around the closed loop, with
    every joint perturbed by up to 0.1 rad; every other state is drawn where the loop
    holds a critical point at the safety distance, perturbed by up to 2 mrad, so that
    obstacle rows are active at the solution.
    """
    scenario = closed_loop.scenario
    robot = closed_loop.robot
    builder = scenario.control_problem(robot)
    traj = closed_loop.trajectory
    boundary = np.flatnonzero(traj.clearance < scenario.parameters.safety_distance + 1e-3)
    rng = np.random.default_rng(2019)
    out, tried = [], 0
    while len(out) < N_PROBLEMS and tried < 2000:
        tried += 1
        near = tried % 2 == 0
        k = rng.choice(boundary) if near else rng.integers(len(traj.t))
        spread = 2e-3 if near else 0.1
        q = np.clip(traj.q[k] + rng.uniform(-spread, spread, robot.n), robot.q_min, robot.q_max)
        t = float(traj.t[k])
        tick = builder.build(q, t)
        if tick.clearance.min() <= 0.0:  # collision: not a state the controller is in
            continue
        x = qpsolvers.solve_problem(tick.problem, "daqp")
        if not x.found or x.x is None or x.primal_residual() > 1e-8:
            continue  # infeasible QP (11): skipped
        active = tick.problem.G is not None and bool(np.any(tick.problem.G @ x.x >= tick.problem.h - 1e-8))
        out.append((tick.problem, active))
    assert len(out) == N_PROBLEMS, f"only {len(out)} feasible problems in {tried} draws"
    assert sum(active for _, active in out) >= 5  # some with an obstacle row active
    return [p for p, _ in out]


def test_rnn_solve_matches_osqp_and_proxqp(problems):
    osqp, prox = OSQPSolver("high"), ProxQPSolver("high")
    for i, problem in enumerate(problems):
        sol = RNN().solve(problem, tolerance=1e-10)
        assert sol.found, f"problem {i}: RNN did not converge"
        assert kkt_residuals(problem, sol.x).worst <= 1e-6, i  # multipliers from x alone
        for ref in (osqp.solve_hard(problem), prox.solve_hard(problem)):
            assert ref.found
            np.testing.assert_allclose(sol.x, ref.x, atol=1e-5, err_msg=f"problem {i}")


def test_iiwa_cylinder_closed_loop_rnn(closed_loop):
    m = closed_loop.metrics
    d = closed_loop.scenario.parameters.safety_distance
    assert m["min_clearance_m"] >= d - 1e-3
    assert m["tracking_error_steady_max_m"] <= 1e-3
    assert m["max_joint_limit_violation_rad"] == 0.0
    assert m["max_velocity_limit_violation_rad_s"] <= 1e-9
    assert m["infeasible_ticks"] == 0


def test_plot_3d_writes_figures(closed_loop, tmp_path):
    from rnnctl.viz.figures3d import plot_3d

    paths = plot_3d(closed_loop, tmp_path)
    assert [p.name for p in paths] == ["path3d.png", "snapshots3d.png"]
    assert all(p.stat().st_size > 10_000 for p in paths)
