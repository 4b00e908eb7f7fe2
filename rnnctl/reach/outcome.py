"""How a reach ends: success, collision, stuck or timeout, and the stall detector.

:class:`ReachClassifier` is fed one tick at a time (time, goal errors, the collision
geometry's clearance where it was measured) and says when and how the run ends, in this
order of precedence at a tick:

1. ``collision``: the robot's collision geometry touches an obstacle (coal distance < 0);
2. ``success``: |p_g − p| ≤ position_tolerance and, for a pose goal,
   |log(R_g Rᵀ)| ≤ orientation_tolerance;
3. ``timeout``: t ≥ time_limit;
4. ``stuck``: the stall detector fired and the caller has nothing left to try.

The stall detector (:class:`StallDetector`) watches the goal error
e = |p_g − p| + (position_tolerance / orientation_tolerance)·|log(R_g Rᵀ)| [m] (one
tolerance-normalised number for a pose): it fires at t when e has decreased by less than
``stall_progress`` since t − ``stall_window``. It is re-armed (:meth:`StallDetector.reset`)
when the guide starts a new path and is not fed while a path is being followed (the goal
error may then grow on purpose: the path goes round an obstacle).
"""

from __future__ import annotations

from collections import deque

from rnnctl.reach.spec import ReachSpec

#: Outcomes, in the order of the report's columns.
OUTCOMES = ("success", "collision", "stuck", "timeout")


class StallDetector:
    """Fires when a scalar error has not decreased by ``progress`` over ``window`` [s].

    Args:
        window: The window [s].
        progress: The decrease it must see (same unit as the error).
    """

    def __init__(self, window: float, progress: float):
        self.window, self.progress = float(window), float(progress)
        self._samples: deque[tuple[float, float]] = deque()

    def reset(self) -> None:
        """Forget the history (the window starts again at the next sample)."""
        self._samples.clear()

    def stalled(self, t: float, error: float) -> bool:
        """Add the sample (t [s], error) and say whether the error stalled over the last window."""
        s = self._samples
        s.append((float(t), float(error)))
        while len(s) > 1 and s[1][0] <= t - self.window + 1e-12:
            s.popleft()
        t_old, e_old = s[0]
        return t - t_old >= self.window - 1e-12 and e_old - error < self.progress


class ReachClassifier:
    """The outcome of a reach, tick by tick (see the module docstring).

    Args:
        spec: Tolerances, time limit and stall detector settings.
        pose: Whether the goal has an orientation.
    """

    def __init__(self, spec: ReachSpec, pose: bool):
        self.spec, self.pose = spec, pose
        self.detector = StallDetector(spec.stall_window, spec.stall_progress)
        self.outcome: str | None = None
        self.time: float | None = None
        self.min_geometry = float("inf")

    def error(self, position_error: float, orientation_error: float) -> float:
        """The tolerance-normalised goal error e [m]."""
        if not self.pose:
            return float(position_error)
        s = self.spec
        return float(position_error) + s.position_tolerance / s.orientation_tolerance * float(
            orientation_error
        )

    def within(self, position_error: float, orientation_error: float) -> bool:
        """Whether the goal is reached within the tolerances."""
        s = self.spec
        return position_error <= s.position_tolerance and (
            not self.pose or orientation_error <= s.orientation_tolerance
        )

    def update(
        self,
        t: float,
        position_error: float,
        orientation_error: float = 0.0,
        geometry_clearance: float = float("nan"),
        following: bool = False,
    ) -> str | None:
        """One tick: the outcome if the run ends here (``stuck`` is only a *stall*; see
        :meth:`stall`), else None.

        Args:
            t: Time [s].
            position_error, orientation_error: |p_g − p| [m], |log(R_g Rᵀ)| [rad].
            geometry_clearance: coal distance of the collision geometry [m] (NaN: not measured).
            following: A planned path is being followed (the stall detector is not fed).
        """
        if self.outcome is not None:
            return self.outcome
        if geometry_clearance == geometry_clearance:  # measured
            self.min_geometry = min(self.min_geometry, float(geometry_clearance))
            if geometry_clearance < 0.0:
                return self._end("collision", t)
        if self.within(position_error, orientation_error):
            return self._end("success", t)
        if t >= self.spec.time_limit - 1e-9:
            return self._end("timeout", t)
        self.stalled = (
            False if following else self.detector.stalled(t, self.error(position_error, orientation_error))
        )
        return None

    stalled: bool = False
    """Whether the last :meth:`update` saw the stall detector fire."""

    def stuck(self, t: float) -> str:
        """End the run as ``stuck`` at ``t`` (the caller had nothing left to try after a stall)."""
        return self._end("stuck", t)

    def _end(self, outcome: str, t: float) -> str:
        self.outcome, self.time = outcome, float(t)
        return outcome
