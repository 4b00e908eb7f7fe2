r"""Collision-free joint paths with OMPL: RRTConnect, then OMPL's path simplifier.

The state space is the joint angles θ (``RealVectorStateSpace``): bounded joints within
their limits, continuous joints within [−2π, 2π] (their goal angles are taken nearest the
start's, so no path winds the long way round). A state is valid when
:meth:`~rnnctl.planning.validity.StateChecker.valid` says so; a motion is checked at states
at most :data:`RESOLUTION` apart (OMPL's ``DiscreteMotionValidator``, its resolution given
as that distance over the space's extent). The goal is one or several configurations
(``GoalStates``: IK solutions of the goal pose); RRTConnect grows trees from the start and
the goals until they connect, and ``PathSimplifier`` shortcuts and smooths the path
(``SimpleSetup.simplifySolution``), checking every new motion the same way.

Needs the ``ompl`` package (PyPI, 2.0.1: ``from ompl import base, geometric``).
"""

from __future__ import annotations

import time
from typing import NamedTuple

import numpy as np

from rnnctl.exceptions import RnnctlError
from rnnctl.planning.validity import StateChecker

#: Largest joint-space distance [rad] between two states checked along a motion.
RESOLUTION = 0.01
#: Range of continuous joints in the state space [rad].
CONTINUOUS_RANGE = 2 * np.pi


class PlannerUnavailable(RnnctlError):
    """OMPL cannot be imported (``pip install ompl``)."""


class JointPath(NamedTuple):
    """A planned path: joint angles per waypoint, and what it cost.

    Attributes:
        waypoints: (K + 1, n) joint angles [rad], the first the start, the last a goal; None
            when no path was found.
        planning_time: Wall time of planning and simplification [s].
        checks: States checked.
        goals: Goal configurations the planner was given.
        planner: The OMPL planner's name.
    """

    waypoints: np.ndarray | None
    planning_time: float
    checks: int
    goals: int = 0
    planner: str = "RRTConnect"

    @property
    def found(self) -> bool:
        return self.waypoints is not None


def ompl_available() -> bool:
    """Whether ``from ompl import base, geometric`` works here."""
    try:
        from ompl import base, geometric  # noqa: F401
    except ImportError:
        return False
    return True


def _modules():
    try:
        from ompl import base, geometric, util
    except ImportError as exc:
        raise PlannerUnavailable(f"the OMPL guide needs the ompl package (pip install ompl): {exc}") from exc
    util.setLogLevel(util.LOG_WARN)
    return base, geometric


def nearest_representative(theta: np.ndarray, reference: np.ndarray, bounded: np.ndarray) -> np.ndarray:
    """``theta`` with each continuous joint's angle moved by 2πk nearest ``reference``."""
    out = np.array(theta, dtype=float)
    free = ~bounded
    out[free] = reference[free] + np.angle(np.exp(1j * (out[free] - reference[free])))
    return out


def plan_path(
    checker: StateChecker,
    start: np.ndarray,
    goals: list[np.ndarray],
    time_limit: float = 1.0,
    simplify_time: float = 0.5,
    resolution: float = RESOLUTION,
) -> JointPath:
    """A valid joint path from ``start`` to one of ``goals`` (joint angles (n,) each) [rad].

    Args:
        checker: State validity (obstacles where the plan should avoid them).
        start: Joint angles of the start; continuous joints in (−π, π].
        goals: Joint angles of goal configurations (IK solutions).
        time_limit: RRTConnect's budget [s].
        simplify_time: The simplifier's budget [s].
        resolution: Joint-space distance between checked states of a motion [rad].

    Returns:
        The path (``waypoints`` None if none was found, or if the start is not valid).

    Raises:
        PlannerUnavailable: ompl is not installed.
    """
    ob, og = _modules()
    robot = checker.robot
    n = robot.n
    begin = time.perf_counter()
    checks0 = checker.checks
    lo = np.where(robot.bounded, robot.q_min, -CONTINUOUS_RANGE)
    hi = np.where(robot.bounded, robot.q_max, CONTINUOUS_RANGE)
    start = np.clip(np.asarray(start, dtype=float), lo, hi)
    goals = [np.clip(nearest_representative(g, start, robot.bounded), lo, hi) for g in goals]
    space = ob.RealVectorStateSpace(n)
    bounds = ob.RealVectorBounds(n)
    for i in range(n):
        bounds.setLow(i, float(lo[i]))
        bounds.setHigh(i, float(hi[i]))
    space.setBounds(bounds)
    setup = og.SimpleSetup(space)
    configuration = checker.configuration
    index = range(n)

    def valid(state) -> bool:
        return checker.valid(configuration(np.array([state[i] for i in index])))

    setup.setStateValidityChecker(valid)
    info = setup.getSpaceInformation()
    info.setStateValidityCheckingResolution(min(1.0, resolution / space.getMaximumExtent()))

    def state_of(theta):
        s = space.allocState()
        for i in range(n):
            s[i] = float(theta[i])
        return s

    setup.setStartState(state_of(start))
    goal = ob.GoalStates(info)
    for g in goals:
        goal.addState(state_of(g))
    setup.setGoal(goal)
    setup.setPlanner(og.RRTConnect(info))
    waypoints = None
    if goals and checker.valid(configuration(start)):
        status = setup.solve(float(time_limit))
        if setup.haveExactSolutionPath() and bool(status):
            setup.simplifySolution(float(simplify_time))
            path = setup.getSolutionPath()
            waypoints = np.array(
                [[path.getState(k)[i] for i in range(n)] for k in range(path.getStateCount())]
            )
    return JointPath(waypoints, time.perf_counter() - begin, checker.checks - checks0, len(goals))
