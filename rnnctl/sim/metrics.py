"""Closed-loop outcome of a run (``metrics.json``): clearance, tracking, limits, timing.

:class:`Metrics` is built from the problem that actually ran (its safety distance, the
robot's limits, the solver's name and settings), not from a scenario file. It reads like
the dict of earlier versions (``metrics["min_clearance_m"]``) and writes the same keys.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

#: Tolerance of the safety bar, in [m]: clearance ≥ d − SAFETY_TOLERANCE at every tick.
SAFETY_TOLERANCE = 1e-3
#: Start of the window of ``min_clearance_after_0_5s_m`` [s].
LATE = 0.5


@dataclass(frozen=True)
class Metrics:
    """The metrics of a run; lengths in [m], angles in [rad], times in [s].

    Attributes:
        scenario, solver, robot: Names (``solver`` is the solver that ran).
        avoidance: Whether the obstacle rows were in the QP.
        duration_s, control_dt_s, ticks: Simulated time, period, number of ticks.
        safety_distance_m: d of the problem that ran.
        min_clearance_m: min over ticks and pairs of |A_i − O_j| − r_i (None: no obstacle).
        min_clearance_time_s: When it happened.
        min_clearance_after_0_5s_m: The same from t = 0.5 s on.
        safe_from_s: First time after which clearance stays ≥ d − 1 mm (None: never).
        geometry_clearance_min_m: min distance between the robot's collision geometry and
            the obstacles (coal), every tick (None: not measured).
        self_collision: Whether self-collision rows were in the QP.
        self_margin_m: The distance they keep between the robot's own links.
        min_self_clearance_m: min over ticks and self pairs of |A_i A_k| − r_i − r_k (None:
            no self pairs).
        min_self_clearance_pair: The two links of that pair (None: no self pairs).
        unavoidable_ticks: Ticks with a row (11d) no θ̇ in the box met (flagged, relaxed).
        dropped_ticks: Ticks where the row budget left a pair within the activation
            distance without a row.
        tracking_error_final_m, tracking_error_steady_max_m: |x − x_d| at the end, and its
            max over t ≥ ``steady_after_s`` (None if the run is shorter).
        orientation_error_steady_max_rad: The same for the orientation of a pose task.
        infeasible_ticks: Ticks where (11) could not be met as posed.
        stopped_ticks: Ticks where the solver gave nothing usable and the arm was stopped.
        clipped_ticks: Ticks where the solver's raw output left the box (11c) by > 1e-9.
        max_joint_limit_violation_rad, max_velocity_limit_violation_rad_s: Of the command.
        wall_time_s: The control loop only. compile_time_s: The warm-up tick before it
            (numba compilation or cache loading).
        tick_time_median_us, tick_time_p99_us: Per tick (kinematics + QP + solver).
        solver_settings: The settings that ran.
        reach_outcome: A reach's outcome (``success``, ``collision``, ``stuck``, ``timeout``;
            None: not a reach), :mod:`rnnctl.reach`.
        time_to_reach_s: When it succeeded (None otherwise). planning_time_s: Wall time of
            its guide's plans (None: no guide). reach: Its details (guide, plans, errors).
    """

    scenario: str
    solver: str
    robot: str
    avoidance: bool
    duration_s: float
    control_dt_s: float
    ticks: int
    safety_distance_m: float
    min_clearance_m: float | None
    min_clearance_time_s: float | None
    min_clearance_after_0_5s_m: float | None
    safe_from_s: float | None
    geometry_clearance_min_m: float | None
    self_collision: bool
    self_margin_m: float
    min_self_clearance_m: float | None
    min_self_clearance_pair: list[str] | None
    unavoidable_ticks: int
    dropped_ticks: int
    tracking_error_final_m: float
    tracking_error_steady_max_m: float | None
    orientation_error_steady_max_rad: float | None
    steady_after_s: float
    infeasible_ticks: int
    stopped_ticks: int
    clipped_ticks: int
    max_joint_limit_violation_rad: float
    max_velocity_limit_violation_rad_s: float
    wall_time_s: float
    compile_time_s: float
    tick_time_median_us: float
    tick_time_p99_us: float
    solver_settings: dict = field(default_factory=dict)
    reach_outcome: str | None = None
    time_to_reach_s: float | None = None
    planning_time_s: float | None = None
    reach: dict | None = None

    def __getitem__(self, key: str):
        """``metrics["key"]``: the field of that name (as the dict of earlier versions)."""
        if key not in self.__dataclass_fields__:
            raise KeyError(key)
        return getattr(self, key)

    def get(self, key: str, default=None):
        return getattr(self, key, default)

    def to_dict(self) -> dict:
        """The keys and values of ``metrics.json`` (None for undefined values)."""
        return {k: _clean(v) for k, v in asdict(self).items()}

    def violations(self) -> list[str]:
        """The safety bars this run failed (clearance < d − 1 mm, limits exceeded by > 1e-9)."""
        out = []
        d = self.safety_distance_m
        if (
            self.avoidance
            and self.min_clearance_m is not None
            and self.min_clearance_m < d - SAFETY_TOLERANCE
        ):
            out.append(f"clearance {self.min_clearance_m:.4f} m < d - 1 mm = {d - SAFETY_TOLERANCE:.4f} m")
        s = self.self_margin_m
        if (
            self.self_collision
            and self.min_self_clearance_m is not None
            and self.min_self_clearance_m < s - SAFETY_TOLERANCE
        ):
            out.append(
                f"self clearance {self.min_self_clearance_m:.4f} m "
                f"({' / '.join(self.min_self_clearance_pair or [])})"
                f" < margin - 1 mm = {s - SAFETY_TOLERANCE:.4f} m"
            )
        if self.max_joint_limit_violation_rad > 1e-9:
            out.append(f"joint limit exceeded by {self.max_joint_limit_violation_rad:.2e} rad")
        if self.max_velocity_limit_violation_rad_s > 1e-9:
            out.append(f"velocity limit exceeded by {self.max_velocity_limit_violation_rad_s:.2e} rad/s")
        return out


def _clean(value):
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _opt(x) -> float | None:
    return float(x) if x is not None and np.isfinite(x) else None


def compute_metrics(
    name: str, controller, log, steady_after: float, wall_time: float, compile_time: float
) -> Metrics:
    """The metrics of a finished run of ``controller`` (its problem, robot and solver)."""
    problem, robot = controller.problem, controller.robot
    t, dt = log.t, controller.control_dt
    d = problem.parameters.safety_distance
    err = np.linalg.norm(log.x - log.xd, axis=1)
    steady = t >= steady_after - 1e-12
    min_clear = min_time = min_late = recovered = None
    if problem.obstacle_count and log.clearance.size:
        per_tick = log.clearance
        k = int(np.argmin(per_tick))
        min_clear, min_time = _opt(per_tick[k]), float(t[k])
        late = t >= LATE - 1e-12
        min_late = _opt(per_tick[late].min()) if late.any() else None
        bad = np.flatnonzero(per_tick < d - SAFETY_TOLERANCE)
        recovered = 0.0 if not bad.size else (float(t[bad[-1] + 1]) if bad[-1] + 1 < len(t) else None)
    geo = None
    if log.geometry_clearance.size and np.isfinite(log.geometry_clearance).any():
        geo = float(np.nanmin(log.geometry_clearance))
    self_min = self_pair = None
    if problem.bodies.self_pairs.shape[0] and log.self_clearance.size:
        k = int(np.argmin(log.self_clearance))
        self_min = _opt(log.self_clearance[k])
        i, j = (int(x) for x in log.closest_self_pair[k])
        if self_min is not None and i >= 0 and j >= 0:
            self_pair = [robot.point_links[i], robot.point_links[j]]
    theta = robot.joint_angles(log.q)
    joint_violation = np.maximum(np.maximum(theta - robot.q_max, robot.q_min - theta), 0.0)
    joint_violation = float(np.max(joint_violation[:, robot.bounded])) if robot.bounded.any() else 0.0
    vel_violation = float(np.maximum(np.abs(log.qdot) - robot.v_max, 0.0).max())
    rot = log.orientation_error
    tick_us = log.tick_time * 1e6
    solver = controller.solver
    return Metrics(
        scenario=name,
        solver=solver.name,
        robot=robot.name,
        avoidance=bool(problem.parameters.avoidance),
        duration_s=float(t[-1]),
        control_dt_s=float(dt),
        ticks=int(len(t)),
        safety_distance_m=float(d),
        min_clearance_m=min_clear,
        min_clearance_time_s=min_time,
        min_clearance_after_0_5s_m=min_late,
        safe_from_s=recovered,
        geometry_clearance_min_m=geo,
        self_collision=bool(problem.self_rows),
        self_margin_m=float(problem.self_collision.margin),
        min_self_clearance_m=self_min,
        min_self_clearance_pair=self_pair,
        unavoidable_ticks=int(np.count_nonzero(log.unavoidable)),
        dropped_ticks=int(np.count_nonzero(log.dropped)),
        tracking_error_final_m=float(err[-1]),
        tracking_error_steady_max_m=float(err[steady].max()) if steady.any() else None,
        orientation_error_steady_max_rad=float(rot[steady].max()) if rot.size and steady.any() else None,
        steady_after_s=float(steady_after),
        infeasible_ticks=int(log.infeasible.sum()),
        stopped_ticks=int(log.stopped.sum()),
        clipped_ticks=int(log.clipped.sum()),
        max_joint_limit_violation_rad=joint_violation,
        max_velocity_limit_violation_rad_s=vel_violation,
        wall_time_s=float(wall_time),
        compile_time_s=float(compile_time),
        tick_time_median_us=float(np.median(tick_us)),
        tick_time_p99_us=float(np.percentile(tick_us, 99)),
        solver_settings=solver.describe(),
    )
