r"""The planned joint path as the target of the reactive controller.

A :class:`Guide` plans (goal configurations by IK, a path by OMPL,
:mod:`rnnctl.planning.ompl_`), time-parametrises the path (:class:`TimedPath`) and gives it
to the controller in two parts of QP (11), so that the obstacle rows (11d) stay what they
are and keep reacting to the obstacles as they move:

- **the task (11b)** tracks the task frame's pose (or position) along the path,
  x_d(t) = f(θ_p(τ)), ẋ_d = J(θ_p) θ̇_p(τ) (linear and angular rows), τ = t − t_plan, through
  a :class:`~rnnctl.qp.targets.CallableTarget`;
- **the posture term** ½(θ̇ − θ̇_p)ᵀW(θ̇ − θ̇_p), θ̇_p = k_p(θ_r − θ), is aimed at the path:
  θ_r = θ_p(τ) + θ̇_p(τ)/k_p, so that θ̇_p = θ̇_p(τ) + k_p(θ_p(τ) − θ) — the path's joint
  velocity plus a pull back onto it. A 7-joint arm on a 6-D pose task has one redundant
  direction, which the task leaves free: the posture keeps the arm on the planned
  configurations there (the elbow where the plan has it), not only its tool on the
  planned poses.

Why not the joint path as the task itself: (11b) is the task frame's motion, and the
reach's success is the tool's pose; tracking the pose along the plan keeps the tool's error
exact feedback-controlled, and the posture adds what a joint target would add, in the null
space, with no change to the assembly of (11).

When the path ends, the target becomes the goal again (posture at the path's last
configuration). A plan that finds no path is tried again :data:`REPLAN_GAP` later with no
slack beyond d and a longer budget (×2, ×3, ×4), the arm reaching straight for the goal
meanwhile. The guide replans (:meth:`Guide.plan`) from where the arm is when the world
changes under the path (an obstacle moved and the rest of the path is no longer valid),
when the arm falls behind the path by more than :data:`LAG` (something the plan did not
know blocks it), and when the reach asks (its stall detector fired).
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from rnnctl.planning.ik import Goal, random_seeds, solve_ik
from rnnctl.planning.ompl_ import JointPath, nearest_representative, plan_path
from rnnctl.planning.timing import SPEED, TimedPath
from rnnctl.planning.validity import StateChecker, spheres_clear
from rnnctl.qp.targets import CallableTarget, Target

#: Lag [rad] (largest joint) behind the path that triggers a replan.
LAG = 0.3
#: Period of the check of the world under the path [s], and the obstacle motion that counts [m].
WORLD_CHECK, WORLD_MOTION = 0.05, 0.005
#: Shortest time between two replans [s].
REPLAN_GAP = 0.25
#: IK seeds (the current configuration, earlier goal configurations, then random) and budget [s].
IK_SEEDS, IK_TIME = 40, 0.5
#: Joint step [rad] of the check of the rest of a path after the world changed.
RECHECK_STEP = 0.05
#: Budget of OMPL's path simplifier per plan [s].
SIMPLIFY = 0.25


class Guide:
    """Plans for a controller's problem and feeds it the path (see the module docstring).

    Args:
        controller: The :class:`~rnnctl.controller.Controller`; its problem must have a posture
            with a configuration (:meth:`rnnctl.reach.spec.ReachSpec.posture`).
        goal: The goal pose or position.
        goal_target: The target to track when no path is followed (the goal itself).
        planning_time: RRTConnect's budget per plan [s].
        max_plans: Plans the guide may make.
        slack: Clearance beyond d asked of the plan [m].
        speed: Fraction of the velocity limits along the path.
        srdf: SRDF for the self-collision pairs.
        seed: Seed of the IK's random seeds.
    """

    def __init__(
        self,
        controller,
        goal: Goal,
        goal_target: Target,
        planning_time: float = 1.0,
        max_plans: int = 8,
        slack: float = 0.01,
        speed: float = SPEED,
        srdf: str | None = None,
        seed: int = 0,
    ):
        self.controller, self.problem = controller, controller.problem
        self.robot = robot = self.problem.robot
        self.goal, self.goal_target = goal, goal_target
        self.planning_time, self.max_plans, self.speed = float(planning_time), int(max_plans), float(speed)
        d = self.problem.parameters.safety_distance
        self.checker = StateChecker(robot, self.problem.obstacles, d, slack, srdf)
        self.gain = float(self.problem.posture.gain)
        self.posture_ref = controller.assembly.cost[1]  # θ_r, read by the compiled assembly each tick
        self.rng = np.random.default_rng(seed)
        self._fk = robot.model.createData()
        self.path: TimedPath | None = None
        self.t0 = 0.0
        self.plans: list[JointPath] = []
        self.events: list[tuple[float, str]] = []  # (time, why) of every plan
        self.goal_configurations: list[np.ndarray] = []
        self._last_check, self._snapshot = -np.inf, None
        self._last_plan = -np.inf
        self.failures = 0  # consecutive plans that found no path

    # -- what the reach reads ---------------------------------------------------------------
    @property
    def following(self) -> bool:
        """Whether the controller is tracking a planned path now."""
        return self.path is not None

    @property
    def planning_time_total(self) -> float:
        """Wall time of every plan so far [s]."""
        return float(sum(p.planning_time for p in self.plans))

    def can_plan(self, t: float) -> bool:
        return len(self.plans) < self.max_plans and t - self._last_plan >= REPLAN_GAP

    # -- planning ---------------------------------------------------------------------------
    def plan(self, q: np.ndarray, t: float, why: str = "start") -> bool:
        """Plan from configuration ``q`` (nq,) at time ``t`` [s] and follow the path if found."""
        begin = time.perf_counter()
        robot, checker = self.robot, self.checker
        checker.set_obstacles(self.problem.prims, t)  # the obstacles where they are now
        self._snapshot = self.problem.reference_points(t).copy()
        seeds = [q, *self.goal_configurations, *random_seeds(robot, self.rng, IK_SEEDS)]
        found: list[np.ndarray] = []
        for s in seeds:
            found += solve_ik(checker, self.goal, [s], wanted=1)
            if len(found) >= 4 or time.perf_counter() - begin > IK_TIME:
                break
        self.goal_configurations = (found + self.goal_configurations)[:6]
        theta = robot.joint_angles(q)
        goals = [robot.joint_angles(g) for g in found]
        slack, failures = checker.slack, self.failures
        # After a failed plan: the controller's own margin (no slack) and a longer budget.
        checker.slack = slack if not failures else 0.0
        margin = checker.margin(q)
        if margin < checker.slack:  # the controller holds the arm nearer: plan from where it is
            checker.slack = max(margin - 1e-3, -0.5 * checker.safety_distance)
        try:
            result = plan_path(checker, theta, goals, self.planning_time * min(1 + failures, 4), SIMPLIFY)
        finally:
            checker.slack = slack
        self.failures = 0 if result.found else failures + 1
        if result.found:
            self._follow(TimedPath(result.waypoints, robot.v_max, self.speed), t)
        else:
            self._stop_following()
            if found:  # no path, but a goal configuration: aim the posture there meanwhile
                self.posture_ref[:] = np.where(robot.bounded, goals[0], self.posture_ref)
        self.plans.append(result._replace(planning_time=time.perf_counter() - begin))
        self.events.append((float(t), why))
        self._last_plan = t
        return result.found

    def _follow(self, path: TimedPath, t: float) -> None:
        self.path, self.t0 = path, float(t)
        self._poses = self._sample(path)
        pose = self.goal.rotation is not None
        self.problem.set_target(CallableTarget(self._path_target(pose), 3, with_orientation=pose))
        self._aim(t)

    def _stop_following(self) -> None:
        end = None if self.path is None else self.path.end
        self.path = None
        self.problem.set_target(self.goal_target)
        if end is not None:
            self.posture_ref[:] = np.where(self.robot.bounded, end, self.posture_ref)

    def _sample(self, path: TimedPath):
        """The task frame's pose and velocity along the path at every control tick: p (S, 3),
        R (S, 3, 3), v (S, 6) = J(θ_p) θ̇_p (linear, angular)."""
        model, data, frame, robot = self.robot.model, self._fk, self.robot.task_frame_id, self.robot
        dt = self.controller.control_dt
        count = int(np.ceil(path.duration / dt)) + 1
        p, R, v = np.zeros((count, 3)), np.zeros((count, 3, 3)), np.zeros((count, 6))
        for k in range(count):
            theta, rate = path.at(k * dt)
            q = robot.configuration(theta)
            J = pin.computeFrameJacobian(model, data, q, frame, pin.LOCAL_WORLD_ALIGNED)  # runs the FK
            M = pin.updateFramePlacement(model, data, frame)
            p[k], R[k], v[k] = M.translation, M.rotation, J @ rate
        return p, R, v

    def _path_target(self, pose: bool) -> Callable:
        p, R, v = self._poses
        last, dt, t0 = p.shape[0] - 1, self.controller.control_dt, self.t0

        def target(t: float):
            k = min(max(int(round((t - t0) / dt)), 0), last)
            if pose:
                return p[k], v[k, :3], R[k], v[k, 3:]
            return p[k], v[k, :3]

        return target

    def _aim(self, t: float) -> None:
        """θ_r = θ_p(τ) + θ̇_p(τ)/k_p on the bounded joints (continuous joints have no posture term)."""
        theta, rate = self.path.at(t - self.t0)
        self.posture_ref[:] = np.where(self.robot.bounded, theta + rate / self.gain, self.posture_ref)

    # -- every tick ---------------------------------------------------------------------------
    def before_tick(self, q: np.ndarray, t: float) -> None:
        """Aim the posture; end the path when done; replan when the world or the arm left it,
        or try again when the last plan found no path."""
        if self.path is None:
            if self.failures and self.can_plan(t):
                self.plan(q, t, "retry")
            return
        tau = t - self.t0
        if tau > self.path.duration:
            self._stop_following()
            return
        self._aim(t)
        if not self.can_plan(t):
            return
        theta = self.robot.joint_angles(q)
        plan_theta = nearest_representative(self.path.at(tau)[0], theta, self.robot.bounded)
        if np.max(np.abs(theta - plan_theta)) > LAG:
            self.plan(q, t, "lag")
            return
        if t - self._last_check >= WORLD_CHECK:
            self._last_check = t
            now = self.problem.reference_points(t)
            if (
                self._snapshot is not None
                and now.size
                and np.max(np.abs(now - self._snapshot)) > WORLD_MOTION
            ):
                self._snapshot = now.copy()
                if not self._rest_clear(tau, t):
                    self.plan(q, t, "world")

    def _rest_clear(self, tau: float, t: float) -> bool:
        """Whether the rest of the path (from τ) keeps the spheres clear of the obstacles at t."""
        c = self.checker
        c.set_obstacles(self.problem.prims, t)
        path = self.path
        k = path._segment(tau)
        states = [path.at(tau)[0], *path.waypoints[k + 1 :]]
        for a, b in zip(states[:-1], states[1:], strict=False):
            steps = max(1, int(np.ceil(np.max(np.abs(b - a)) / RECHECK_STEP)))
            for s in np.linspace(0.0, 1.0, steps + 1):
                c.forward(self.robot.configuration(a + s * (b - a)))
                if not spheres_clear(c.pos[1:], c.radii, c.prims, c.bounds, c.t, c.safety_distance, 0.0):
                    return False
        return True
