"""Running a controller against the wall clock: the time base, and a warm-up.

A live loop has three clocks to agree on: the ``t`` it gives :meth:`Controller.step`
(which positions the target x_d(t) and the obstacles), the stamps of its measurements
(:meth:`ControlProblem.update_obstacles`), and the wall clock that paces it. rnnctl uses one
time base, the controller's: measurement stamps are in the same seconds as ``step``'s t.
:class:`Clock` is that time base on :func:`time.monotonic` (or any monotonic source): t = 0
when the clock starts, and sensor stamps taken on the source convert with
:meth:`Clock.stamp`::

    clock = Clock()                                   # t = 0 now, on time.monotonic()
    problem.update_obstacles([c], t=clock.stamp(msg_stamp))   # a stamp on time.monotonic()
    qdot = controller.step(q, clock.now())

:func:`warm_up` compiles (or loads from numba's cache) everything a tick and an update
run, so that the first real tick costs what every tick does.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from rnnctl.exceptions import InvalidInput


class Clock:
    """The controller's time base on a monotonic clock: t = source() − origin [s].

    Args:
        source: A monotonic clock in seconds (default :func:`time.monotonic`;
            ``time.perf_counter``, which loop-rate-limiters paces with, is the same
            CLOCK_MONOTONIC on Linux).
        origin: The source's reading that is t = 0 (default: its reading now): give the
            offset explicitly to share one time base between processes.
    """

    def __init__(self, source: Callable[[], float] = time.monotonic, origin: float | None = None):
        if not callable(source):
            raise InvalidInput(f"source must be a callable returning seconds, got {source!r}")
        self.source = source
        if origin is None:
            origin = float(source())
        if isinstance(origin, bool) or not isinstance(origin, (int, float)) or not math.isfinite(origin):
            raise InvalidInput(f"origin must be a finite number of seconds, got {origin!r}")
        self.origin = float(origin)

    def now(self) -> float:
        """The controller's time now [s]."""
        return self.source() - self.origin

    def stamp(self, source_time: float) -> float:
        """A stamp taken on the source clock (e.g. a sensor message's ``time.monotonic()``)
        in the controller's time base [s]."""
        return float(source_time) - self.origin


def warm_up(controller, q: np.ndarray, ticks: int = 30) -> float:
    """Compile (or load from numba's cache) what a tick and an update run, before the loop.

    Runs ``ticks`` steps of ``controller`` at ``q`` (t = 0, Δt, …; the problem's obstacles
    as they are), builds an index for each point cloud and stamps a scratch copy of the
    obstacle rows, then :meth:`Controller.reset` s the controller (its network state and its
    time). Call it before the first :meth:`~rnnctl.qp.ControlProblem.update_obstacles`: the
    problem itself is not changed.

    Returns:
        The wall time of the last warm-up step [s] (what the first real one will cost).
    """
    from rnnctl.obstacles.point_cloud import PointCloud
    from rnnctl.qp.measurements import hold_at_horizon, stamp_rows

    problem = controller.problem
    for ob in problem.obstacles:
        if isinstance(ob, PointCloud):
            ob.validate(ob.points)  # builds an index on the spare buffer: the cloud keeps its own
    prims, last = problem.prims.copy(), problem._last.copy()
    rows = np.ones(prims.shape[0], dtype=bool)
    stamp_rows(prims, last, rows, rows.copy(), ~rows, rows.copy(), ~rows, 1.0, 0.05, problem.space_dim)
    hold_at_horizon(prims, rows.copy(), rows.copy(), 2.0, 0.05, problem.space_dim)
    q = np.array(q, dtype=float)
    last_step = 0.0
    for k in range(max(int(ticks), 1)):
        start = time.perf_counter()
        controller.step(q, k * controller.control_dt)
        last_step = time.perf_counter() - start
    controller.reset()
    return last_step
