"""Closed-loop runs of the planar scenarios (paper §4.2–4.6) with the RNN and QP solvers.

Each 20 s run is simulated once (module-level cache) and graded by several tests.
Measured cost per 20 s run (2 cores): rnn ≈ 4 s, osqp ≈ 7–13 s, proxqp ≈ 5–7 s.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
from helpers import PLANAR_SCENARIOS, scenario_dict, scenario_from_dict

from rnnctl.bench.closed_loop import STEADY_BARS  # the bars of issues 2/3, written once
from rnnctl.controller import Controller
from rnnctl.scenario import load_scenario
from rnnctl.sim import simulate

SAFETY_TOL = 1e-3  # [m]


@functools.cache
def run(name: str, solver: str, avoidance: bool = True):
    sc = load_scenario(name)
    if not avoidance:
        sc = sc.with_overrides(avoidance=False)
    return simulate(sc, solver)


FULL_RUNS = [(name, solver) for name in PLANAR_SCENARIOS for solver in ("rnn", "osqp", "proxqp")]


@pytest.mark.parametrize(("name", "solver"), FULL_RUNS)
def test_full_run(name, solver):
    res = run(name, solver)
    m, tr = res.metrics, res.trajectory
    d = m["safety_distance_m"]
    assert m["ticks"] == 20001 and tr.t.shape == (20001,)
    assert np.all(np.isfinite(tr.q)) and np.all(np.isfinite(tr.qdot))
    per_tick = tr.clearance
    np.testing.assert_allclose(per_tick.min(), m["min_clearance_m"])
    if name == "multi-obstacle":
        # The initial state is inside d (|A3 O1| = 0.0929 m): safe from 0.5 s on.
        assert per_tick[0] < d - SAFETY_TOL
        assert m["min_clearance_after_0_5s_m"] >= d - SAFETY_TOL, m
    else:
        worst = int(np.argmin(per_tick))
        assert per_tick[worst] >= d - SAFETY_TOL, (
            f"clearance {per_tick[worst]:.5f} m at t = {tr.t[worst]:.3f} s"
        )
    assert m["tracking_error_steady_max_m"] <= STEADY_BARS[name], m["tracking_error_steady_max_m"]
    if name == "single-obstacle":
        # The start asks more than ±θ̇⁺ allows for the first ~0.82 s (issue 10), then never.
        assert tr.infeasible[:700].all() and not tr.infeasible[1000:].any(), np.flatnonzero(tr.infeasible)
        assert m["infeasible_ticks"] == int(tr.infeasible.sum())
    assert m["max_joint_limit_violation_rad"] <= 1e-9
    assert m["max_velocity_limit_violation_rad_s"] <= 1e-9
    robot = res.robot
    assert np.all(tr.q <= robot.q_max + 1e-9) and np.all(tr.q >= robot.q_min - 1e-9)
    assert np.all(np.abs(tr.qdot) <= robot.v_max + 1e-9)


@pytest.mark.parametrize("name", ["single-obstacle", "multi-obstacle", "envelope", "moving-obstacle"])
def test_without_avoidance_the_obstacle_is_hit(name):
    """The obstacle rows matter: without (11d) the arm comes well inside d."""
    res = run(name, "rnn", avoidance=False)
    m = res.metrics
    assert m["avoidance"] is False
    assert m["min_clearance_m"] < m["safety_distance_m"] - 0.010, m["min_clearance_m"]
    # And with them it does not (same solver, same scenario).
    assert run(name, "rnn").metrics["min_clearance_after_0_5s_m"] >= m["safety_distance_m"] - SAFETY_TOL


def _closed_loop(sc, solver, ticks):
    robot = sc.load_robot()
    ctrl = Controller(sc.control_problem(robot), solver, sc.control_dt)
    q = sc.q0.astype(float).copy()
    qs, qdots, clear = [], [], []
    for k in range(ticks):
        qdot = ctrl.step(q, k * sc.control_dt)
        qs.append(q.copy())
        qdots.append(qdot.copy())
        clear.append(ctrl.last_qp.clearance.min())
        q = q + sc.control_dt * qdot
    return robot, np.array(qs), np.array(qdots), np.array(clear)


@pytest.mark.parametrize("solver", ["rnn", "osqp", "proxqp"])
def test_start_beyond_joint_limit_moves_back(solver):
    data = scenario_dict("single-obstacle")
    data["q0"] = [3.2, -1.0471976, -0.7853982, 0.0]  # joint 1 0.2 rad beyond +3 rad
    sc = scenario_from_dict(data)
    robot, qs, qdots, _ = _closed_loop(sc, solver, 400)
    assert np.all(np.isfinite(qdots))
    assert np.all(np.abs(qdots) <= robot.v_max + 1e-12)
    outside = qs[:, 0] > robot.q_max[0]
    assert outside[0]
    assert np.all(qdots[outside, 0] < 0), "joint 1 must move back while beyond its limit"
    back = int(np.argmin(outside))
    assert not outside[back] and back * sc.control_dt <= 0.3, "joint 1 back inside within 0.3 s"
    assert np.all(~outside[back:]), "and stays inside"


@pytest.mark.parametrize("solver", ["rnn", "osqp", "daqp"])
def test_start_inside_safety_distance_moves_out(solver):
    data = scenario_dict("single-obstacle")
    data["obstacles"] = [{"points": [[-0.05, 0.15]]}]  # 0.05 m from A1 = (0, 0.15) at q0; d = 0.1
    sc = scenario_from_dict(data)
    d = sc.parameters.safety_distance
    robot, _, qdots, clear = _closed_loop(sc, solver, 400)
    assert clear[0] == pytest.approx(0.05, abs=1e-6)
    assert np.all(np.isfinite(qdots))
    assert np.all(np.abs(qdots) <= robot.v_max + 1e-12)
    inside = np.flatnonzero(clear < d - SAFETY_TOL)
    assert inside.size and inside[-1] + 1 < clear.size, "must get out of the safety distance within 0.4 s"
    k = inside[-1] + 1
    assert np.all(np.diff(clear[: k + 1]) > 0), "clearance must increase at every tick while inside d"


def test_inside_safety_distance_rows_are_flagged_unavoidable_and_every_solver_agrees():
    """From 0.05 m inside d no θ̇ in the box meets the row (it asks 10 m/s of separation): the
    assembly flags it on the same ticks for every solver, relaxed to the fastest separation
    the box allows, and ProxQP — which could not solve the softened QP from
    inside d before — moves the arm out like the others, without a stopped tick."""
    data = scenario_dict("single-obstacle")
    data["obstacles"] = [{"points": [[-0.05, 0.15]]}]
    sc = scenario_from_dict(data).with_overrides(duration=0.5)
    runs = {s: simulate(sc, s) for s in ("rnn", "daqp", "proxqp")}
    flags = {s: r.trajectory.unavoidable > 0 for s, r in runs.items()}
    assert flags["daqp"][0] and flags["daqp"].sum() > 10
    for s, r in runs.items():
        np.testing.assert_array_equal(flags[s], flags["daqp"], err_msg=s)
        assert r.metrics.stopped_ticks == 0 and r.metrics.unavoidable_ticks == int(flags[s].sum())
        assert r.trajectory.clearance[-1] >= sc.parameters.safety_distance - SAFETY_TOL, s


def _box(res, qs):
    from rnnctl.qp.joint_limits import velocity_bounds

    robot = res.robot
    limits = [robot.q_index, robot.bounded, robot.q_min, robot.q_max, robot.v_max]
    joints = np.column_stack(limits).astype(float)
    lb, ub = np.empty(qs.shape), np.empty(qs.shape)
    for k, q in enumerate(qs):
        velocity_bounds(q, joints, res.scenario.parameters.joint_limit_gain, lb[k], ub[k])
    return lb, ub


#: The paper's network as written (rnn-paper: explicit Euler, 10 substeps, ε = 1e-3) over the
#: 20 s runs: (min clearance [m], min clearance after 0.5 s [m], steady error [m]), the
#: README's figures ("The paper's network exactly as written"). Its weak spots: it keeps
#: nowhere near d = 0.1 m (λ1 winds up while (11) is infeasible and the obstacle
#: multipliers lose), collides on envelope — where it then spends 12,015 ticks against a row
#: no θ̇ in the box can meet (relaxed, as for every solver) and tracks 0.26 m off — and
#: tracks 8–100,000× worse than the default.
PAPER_WEAK_SPOTS = {
    "single-obstacle": (0.0736, 0.0739, 2.9e-5),
    "multi-obstacle": (0.0256, 0.0952, 2.4e-3),
    "envelope": (0.0006, 0.0006, 0.26),
    "moving-obstacle": (0.0153, 0.0609, 2.1e-5),
}


@pytest.mark.parametrize("name", sorted(PAPER_WEAK_SPOTS))
def test_paper_variant_weak_spots_are_the_readme_figures(name):
    """rnn-paper reproduces the paper's network, shortfalls included: its clearances to 0.1 mm
    and its steady error to 10 % of the README's figures; the default RNN, on the same run,
    keeps d − 1 mm after 0.5 s and tracks 5× better (so the shortfalls are the network's)."""
    low, after, steady = PAPER_WEAK_SPOTS[name]
    m = run(name, "rnn-paper").metrics
    assert m["solver"] == "rnn-paper"
    assert m["min_clearance_m"] == pytest.approx(low, abs=1e-4)
    assert m["min_clearance_after_0_5s_m"] == pytest.approx(after, abs=1e-4)
    assert m["tracking_error_steady_max_m"] == pytest.approx(steady, rel=0.1)
    default = run(name, "rnn").metrics
    assert default["min_clearance_after_0_5s_m"] >= default["safety_distance_m"] - SAFETY_TOL
    assert default["tracking_error_steady_max_m"] <= 0.2 * m["tracking_error_steady_max_m"]


#: (control_dt [s], duration [s], scenarios): the first seconds, which hold the closest
#: approach (0.02–0.18 s at 1 ms; class-k-quadratic's, at 5.6 s, is 0.7 mm above d at 0.01 s).
#: Measured over whole 20 s runs at 0.01 s and 3 s runs at 1e-4 s, every planar scenario
#: stayed within 0.1 mm of d with rnn, osqp and proxqp.
DISCRETE_CASES = [
    (0.01, 2.0, PLANAR_SCENARIOS),
    (1e-4, 0.25, ("single-obstacle", "moving-obstacle")),
]


@pytest.mark.parametrize("solver", ["rnn", "osqp", "proxqp"])
@pytest.mark.parametrize(("dt", "duration", "names"), DISCRETE_CASES, ids=["dt=0.01", "dt=1e-4"])
def test_clearance_holds_at_any_control_period(solver, dt, duration, names):
    """Issue 7: with g capped at |D|/Δt the rows keep d − 1 mm at Δt = 0.01 s (where the
    paper's g = 200|D| would step past D = 0) and at 1e-4 s, every solver."""
    for name in names:
        sc = load_scenario(name).with_overrides(duration=duration, control_dt=dt)
        res = simulate(sc, solver)
        m, tr = res.metrics, res.trajectory
        d = m["safety_distance_m"]
        per_tick = tr.clearance
        after = tr.t >= (0.5 if name == "multi-obstacle" else 0.0)  # multi starts inside d
        assert per_tick[after].min() >= d - SAFETY_TOL, (name, per_tick[after].min())
        assert np.all(np.abs(tr.qdot) <= res.robot.v_max + 1e-9), name
