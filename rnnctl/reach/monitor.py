"""A reach inside the simulator: the outcome tick by tick, the guide, the true clearance.

:func:`rnnctl.sim.simulator.simulate` runs a scenario with ``[reach]`` under a
:class:`ReachMonitor`: before each tick the guide (if any) aims the controller along its
path or replans; after it the tick's kinematics (the controller's own assembly: task frame
position and orientation at q) and the collision geometry's clearance go to the
:class:`~rnnctl.reach.outcome.ReachClassifier`, and the run ends at its verdict.

The true clearance (:class:`ReachMeter`) is coal's distance between the robot's collision
geometry and the obstacles, computed at every tick for the obstacles that could be within
:data:`NEAR` of it: a ball around each geometry object (coal's bounding box) gives a lower
bound on each obstacle's distance (the exact distance from the ball's centre to the cuboid,
minus the radius), and only obstacles whose bound is below NEAR go to
:class:`~rnnctl.robot.distance.CollisionClearance`. A tick where no obstacle is that near is
NaN in ``trajectory.npz``'s ``geometry_clearance`` (its clearance is ≥ NEAR > 0: no collision).
"""

from __future__ import annotations

import numpy as np

from rnnctl.planning.ik import Goal, pose_error
from rnnctl.qp.tasks import POSE
from rnnctl.reach.outcome import ReachClassifier

#: Distance [m] within which an obstacle's clearance to the geometry is computed by coal.
NEAR = 0.02


class ReachMeter:
    """coal distance of the collision geometry to the obstacles that may be near it.

    Args:
        problem: The control problem (its robot has collision geometry; 3-D obstacles).
    """

    def __init__(self, problem):
        from rnnctl.planning.validity import geometry_balls
        from rnnctl.robot.distance import CollisionClearance

        self.problem = problem
        robot = problem.robot
        self.clearance = CollisionClearance(robot)
        self.geometries = [(g, ob) for ob in problem.obstacles for g in ob.coal_geometries()]
        self.balls = geometry_balls(robot.collision_model)
        self.views = robot.views
        self._bounds = np.zeros(problem.prims.shape[0])
        self.ticks = self.measured = 0

    def distance(self, q: np.ndarray, t: float) -> float:
        """The clearance [m] at ``q`` and ``t`` (the robot's Pinocchio data already at ``q``), or NaN
        when every obstacle is proven ≥ :data:`NEAR` away."""
        from rnnctl.planning.validity import obstacle_bounds

        self.ticks += 1
        prims = self.problem.prims
        if not self.geometries or prims.shape[0] != len(self.geometries):
            return np.nan
        self.views.refresh()
        obstacle_bounds(self.views.oMi, *self.balls, prims, t, self._bounds)
        near = np.flatnonzero(self._bounds < NEAR)
        if not near.size:
            return np.nan
        self.measured += 1
        centers = self.problem.reference_points(t)
        shapes = [
            (self.geometries[j][0], self.geometries[j][1].coal_placement(prims[j], centers[j]))
            for j in near.tolist()
        ]
        return self.clearance.distance(q, shapes).distance


class ReachMonitor:
    """The reach of a scenario with ``[reach]``, run by the simulator (see the module docstring).

    Args:
        scenario: The scenario (its ``reach`` spec, its goal as ``[target]`` kind ``point``).
        controller: The controller that runs it.
        srdf: The robot's SRDF (self-collision pairs of the planner); found from the
            scenario's robot name if None.
        seed: Seed of the guide's random IK seeds.
    """

    def __init__(self, scenario, controller, srdf: str | None = None, seed: int = 0):
        self.spec = spec = scenario.reach
        self.controller = controller
        problem = controller.problem
        target = problem.target
        pose = problem.task.code == POSE
        self.goal = Goal(np.asarray(target.point, dtype=float), target.orientation if pose else None)
        self.classifier = ReachClassifier(spec, pose)
        has_geometry = problem.robot.collision_model is not None and problem.space_dim == 3
        self.meter = ReachMeter(problem) if has_geometry and problem.obstacles else None
        self.guide = None
        if spec.guided:
            from rnnctl.planning.guide import Guide
            from rnnctl.planning.validity import robot_srdf

            self.guide = Guide(
                controller,
                self.goal,
                target,
                spec.planning_time,
                spec.max_plans,
                srdf=srdf if srdf is not None else robot_srdf(scenario.robot),
                seed=seed,
            )
        self._following = False
        self.position_error = self.orientation_error = np.nan
        self.last_t = 0.0

    def before(self, t: float, q: np.ndarray) -> None:
        """Before the tick at ``t``: the first plan, then the guide's per-tick work."""
        g = self.guide
        if g is None:
            return
        if not g.plans:
            g.plan(q, t, "start")
        else:
            g.before_tick(q, t)

    def after(self, k: int, t: float, q: np.ndarray, log) -> bool:
        """After tick ``k`` at ``t`` (the kinematics of ``q`` in the assembly): whether the run ends."""
        asm = self.controller.assembly
        self.last_t = t
        self.position_error, self.orientation_error = pose_error(self.goal, asm.pos[0], asm.rot)
        geometry = float(log.geometry_clearance[k]) if log.geometry_clearance.size else np.nan
        g, c = self.guide, self.classifier
        following = g is not None and g.following
        if self._following and not following:
            c.detector.reset()  # the path ended: the window starts again
        self._following = following
        if c.update(t, self.position_error, self.orientation_error, geometry, following) is not None:
            return True
        if not c.stalled:
            return False
        if g is None or len(g.plans) >= g.max_plans:
            c.stuck(t)
            return True
        if g.can_plan(t):
            g.plan(q, t, "stall")
            c.detector.reset()
        return False

    def metrics(self) -> dict:
        """The reach's entries of ``metrics.json``."""
        c, g = self.classifier, self.guide
        if c.outcome is None:  # the run was cut shorter than time_limit (--duration)
            c._end("timeout", self.last_t)
        details = {
            "guide": self.spec.guide,
            "position_error_m": self.position_error,
            "orientation_error_rad": self.orientation_error if self.goal.rotation is not None else None,
            "position_tolerance_m": self.spec.position_tolerance,
            "orientation_tolerance_rad": self.spec.orientation_tolerance,
            "time_limit_s": self.spec.time_limit,
            "ended_at_s": c.time,
            "geometry_measured_ticks": None if self.meter is None else self.meter.measured,
        }
        if g is not None:
            details.update(
                plans=len(g.plans),
                plans_found=sum(p.found for p in g.plans),
                plan_events=[f"{t:.3f}:{why}" for t, why in g.events],
                planning_times_s=[p.planning_time for p in g.plans],
                state_checks=sum(p.checks for p in g.plans),
            )
        return {
            "reach_outcome": c.outcome,
            "time_to_reach_s": c.time if c.outcome == "success" else None,
            "planning_time_s": None if g is None else g.planning_time_total,
            "reach": details,
        }
