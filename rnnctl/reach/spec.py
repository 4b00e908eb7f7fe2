"""The ``[reach]`` table of a scenario: reaching a goal as a task with an outcome.

::

    [target]
    kind = "point"                 # the goal position (and rpy / orientation for a pose task)
    point = [0.5, 0.1, 0.4]
    rpy = [3.14159, 0.0, 0.0]
    [reach]
    position_tolerance = 0.01      # [m]
    orientation_tolerance = 0.05   # [rad] (pose tasks)
    time_limit = 10.0              # [s]; the run ends at success or here
    guide = "ompl"                 # none | ompl (the default where ompl is installed)
    stall_window = 1.0             # [s] optional: the stall detector's window ...
    stall_progress = 0.005         # [m] ... and the progress it must see in it
    planning_time = 1.0            # [s] optional: the planner's budget per plan
    max_plans = 8                  # optional: plans a run may make (the first and the replans)

A scenario with ``[reach]`` runs until the goal is within the tolerances (``success``), the
robot's collision geometry touches an obstacle (``collision``, coal), the stall detector
fires with nothing left to try (``stuck``) or ``time_limit`` passes (``timeout``); its
``duration`` is ``time_limit`` (a different explicit ``duration`` is an error).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rnnctl.exceptions import InvalidInput, ScenarioError
from rnnctl.qp.problem import Posture
from rnnctl.qp.targets import FixedPoint, Target
from rnnctl.reader import TableReader

#: ``guide`` values.
GUIDES = ("none", "ompl")
#: Gain [1/s] of the posture term that pulls the arm along a planned joint path.
GUIDE_POSTURE_GAIN = 4.0


def default_guide() -> str:
    """``ompl`` where the ompl package imports, else ``none``."""
    from rnnctl.planning.ompl_ import ompl_available

    return "ompl" if ompl_available() else "none"


@dataclass(frozen=True)
class ReachSpec:
    """What counts as reaching, and how a run may get there.

    Attributes:
        position_tolerance: Largest |p_goal − p| of a success [m].
        orientation_tolerance: Largest |log(R_goal Rᵀ)| of a success [rad] (pose tasks).
        time_limit: The run ends here [s].
        guide: ``none`` (the reactive controller alone) or ``ompl`` (a planned joint path).
        stall_window: Window of the stall detector [s].
        stall_progress: Decrease of the goal error the window must show [m] (orientation
            errors count as position_tolerance / orientation_tolerance metres per radian).
        planning_time: Budget of each plan (RRTConnect; IK and simplification come on top) [s].
        max_plans: Plans a run may make: the first one and its replans.
    """

    position_tolerance: float = 0.01
    orientation_tolerance: float = 0.05
    time_limit: float = 10.0
    guide: str = "none"
    stall_window: float = 1.0
    stall_progress: float = 0.005
    planning_time: float = 1.0
    max_plans: int = 8

    def __post_init__(self) -> None:
        if self.guide not in GUIDES:
            raise InvalidInput(f"guide must be one of {', '.join(GUIDES)}, got {self.guide!r}")

    @property
    def guided(self) -> bool:
        return self.guide != "none"

    def posture(self, scenario_posture: Posture | None, n: int, q0_angles: np.ndarray) -> Posture | None:
        """The problem's posture: a guided reach needs one with a configuration (the guide moves it
        along the plan); the scenario's weights are kept."""
        if not self.guided:
            return scenario_posture
        weights = 1.0 if scenario_posture is None else scenario_posture.weights
        return Posture(weights, tuple(float(v) for v in q0_angles[:n]), GUIDE_POSTURE_GAIN)


def read_reach(r: TableReader, target: Target, duration: float) -> tuple[ReachSpec | None, float]:
    """``[reach]`` of a scenario (None if absent) and the run's duration [s].

    Args:
        r: The scenario's top-level reader (``[reach]`` and ``duration`` are read from it).
        target: The scenario's target: a reach needs a ``point`` (the goal).
        duration: The scenario's ``duration`` as read (its default if absent).

    Raises:
        ScenarioError: A bad key, a target that is not a point, or a ``duration`` that is
            not ``time_limit``.
    """
    if not r.has("reach"):
        return None, duration
    t = r.sub("reach")
    spec = ReachSpec(
        position_tolerance=t.number("position_tolerance", 0.01, "m", positive=True),
        orientation_tolerance=t.number("orientation_tolerance", 0.05, "rad", positive=True),
        time_limit=t.number("time_limit", 10.0, "s", positive=True),
        guide=t.string("guide", None, GUIDES) or default_guide(),
        stall_window=t.number("stall_window", 1.0, "s", positive=True),
        stall_progress=t.number("stall_progress", 0.005, "m", nonnegative=True),
        planning_time=t.number("planning_time", 1.0, "s", positive=True),
        max_plans=t.integer("max_plans", 8),
    )
    t.finish()
    if not isinstance(target, FixedPoint):
        raise ScenarioError(r.source, '[reach] needs the goal as [target] kind = "point"', "target.kind")
    if r.has("duration") and abs(r.raw("duration") - spec.time_limit) > 1e-12:
        raise ScenarioError(
            r.source,
            f"a reach runs for time_limit ({spec.time_limit:g} s); drop duration ({r.raw('duration')!r}) "
            "or make it equal",
            "duration",
        )
    return spec, spec.time_limit
