"""Closed-loop outcome of a run: clearance, tracking error, limits, timing (``metrics.json``)."""

from __future__ import annotations

import numpy as np

from rnnctl.robot.robot import Robot
from rnnctl.scenario import Scenario
from rnnctl.solvers import Solver

#: Tolerance of the safety bar, in [m]: clearance ≥ d − SAFETY_TOLERANCE at every tick.
SAFETY_TOLERANCE = 1e-3


def compute_metrics(scenario: Scenario, robot: Robot, solver: Solver, log, wall_time: float) -> dict:
    """The metrics of a run (keys of ``metrics.json``; lengths in [m], times in [s])."""
    t = log.t
    d = scenario.parameters.safety_distance
    err = np.linalg.norm(log.x - log.xd, axis=1)
    steady = t >= scenario.steady_after - 1e-12
    if log.clearance.size:
        per_tick = log.clearance.min(axis=1)
        k = int(np.argmin(per_tick))
        min_clear, min_time = float(per_tick[k]), float(t[k])
        late = t >= 0.5 - 1e-12
        min_late = float(per_tick[late].min()) if late.any() else float("nan")
        bad = np.flatnonzero(per_tick < d - SAFETY_TOLERANCE)
        recovered = (
            float(t[bad[-1] + 1]) if bad.size and bad[-1] + 1 < len(t) else (0.0 if not bad.size else None)
        )
    else:
        min_clear, min_time, min_late, recovered = float("inf"), 0.0, float("inf"), 0.0
    joint_violation = np.maximum(np.maximum(log.q - robot.q_max, robot.q_min - log.q), 0.0).max()
    vel_violation = np.maximum(np.abs(log.qdot) - robot.v_max, 0.0).max()
    tick_us = log.tick_time * 1e6
    return {
        "scenario": scenario.name,
        "solver": solver.name,
        "robot": robot.name,
        "avoidance": bool(scenario.parameters.avoidance),
        "duration_s": float(scenario.duration),
        "control_dt_s": float(scenario.control_dt),
        "ticks": int(len(t)),
        "safety_distance_m": float(d),
        "min_clearance_m": min_clear,
        "min_clearance_time_s": min_time,
        "min_clearance_after_0_5s_m": min_late,
        "safe_from_s": recovered,
        "tracking_error_final_m": float(err[-1]),
        "tracking_error_steady_max_m": float(err[steady].max()) if steady.any() else float("nan"),
        "steady_after_s": float(scenario.steady_after),
        "infeasible_ticks": int(log.infeasible.sum()),
        "max_joint_limit_violation_rad": float(joint_violation),
        "max_velocity_limit_violation_rad_s": float(vel_violation),
        "wall_time_s": float(wall_time),
        "tick_time_median_us": float(np.median(tick_us)),
        "tick_time_p99_us": float(np.percentile(tick_us, 99)),
        "solver_settings": solver.describe(),
    }
