"""Limits of a run: the control period, the RNN's substeps and ticks × substeps up front,
and how QP solvers' time budgets act.

**RNN work.** A run that cannot finish in reasonable time is refused before it starts,
with the estimate and the limit in the message, instead of running for ever
(``substeps = 1e9`` with ``tolerance = 0``). The memory of the trajectory log is bounded
by the simulator (:meth:`rnnctl.sim.Trajectory.allocate`); with the default substeps that
bound is the tighter one, so the per-run cap here applies to files that raise ``substeps``.

**Per-tick time budgets of the QP solvers** (:class:`rnnctl.solvers.QPSolver`) act in one
of two modes:

- ``realtime`` (the default of the API: a :class:`~rnnctl.controller.Controller` in a
  user's own loop): a tick that runs past its CPU-time budget has failed, and the arm is
  told to stop. What a tick returns then depends on how fast the machine was.
- ``offline`` (``rnnctl simulate``, ``rnnctl sweep``, ``rnnctl bench``, ``make demo``, the
  test suite): the same budget is turned into fixed iteration caps (ProxQP's outer
  iterations from the budget and a fixed cost per iteration,
  :data:`~rnnctl.solvers.proxqp_.OFFLINE_OUTER_COST`;
  OSQP, DAQP and the qpsolvers backends keep their own caps) and the clock never fails a
  solve, so a rerun gives the same trajectory, bit for bit, however loaded the machine is.
  Ticks whose wall time exceeded the budget are counted where rows are written
  (``over_budget_ticks`` of the sweep), not acted on.

The mode comes from :func:`set_budget_mode`, else the environment variable
``RNNCTL_BUDGET`` (``realtime`` or ``offline``; inherited by worker processes), else
``realtime``; a solver reads it once, when it is built.
"""

from __future__ import annotations

import contextlib
import math
import numbers
import os
from collections.abc import Iterator

from rnnctl.exceptions import InvalidInput, RunTooLarge

#: Accepted control periods Δt [s]; the discrete-time safety of the rows is shown for 1e-4 … 1e-2.
CONTROL_DT_RANGE = (1e-5, 1.0)
#: The control period where none is given [s] (a scenario file, a Controller, an RNN): 1 kHz.
DEFAULT_CONTROL_DT = 1e-3

#: The two modes of the QP solvers' per-tick budgets (see the module docstring).
BUDGET_MODES = ("realtime", "offline")
#: The environment variable naming the mode (read when no mode was set in the process).
BUDGET_ENV = "RNNCTL_BUDGET"
_mode: str | None = None


def budget_mode() -> str:
    """The mode solvers built now take: ``"realtime"`` or ``"offline"``.

    Raises:
        InvalidInput: ``RNNCTL_BUDGET`` holds something else.
    """
    if _mode is not None:
        return _mode
    value = os.environ.get(BUDGET_ENV, "").strip() or "realtime"
    if value not in BUDGET_MODES:
        raise InvalidInput(f"{BUDGET_ENV} must be one of {', '.join(BUDGET_MODES)}, got {value!r}")
    return value


def set_budget_mode(mode: str | None) -> None:
    """Set the mode of solvers built from now on in this process (None: back to the environment's).

    Raises:
        InvalidInput: ``mode`` is not one of :data:`BUDGET_MODES`.
    """
    global _mode
    if mode is not None and mode not in BUDGET_MODES:
        raise InvalidInput(f"budget mode must be one of {', '.join(BUDGET_MODES)}, got {mode!r}")
    _mode = mode


@contextlib.contextmanager
def budget_mode_set(mode: str) -> Iterator[None]:
    """Solvers built inside the block take ``mode``; the previous setting is restored after."""
    global _mode
    previous = _mode
    set_budget_mode(mode)
    try:
        yield
    finally:
        _mode = previous


#: Most RNN substeps (implicit steps or Euler substeps) in one control tick.
MAX_SUBSTEPS = 10_000
#: Most RNN substeps in one run, ticks × substeps: its worst-case work, about 0.7 µs per
#: substep on the planar arm (measured), so 1e8 is about 1–3 minutes of solver time.
MAX_RUN_SUBSTEPS = 100_000_000
#: :func:`tick_count` of a run longer than this many ticks (or of an overflowing ratio).
MANY_TICKS = 10**18


def check_control_dt(value) -> float:
    """The control period Δt [s] as a float, or :class:`InvalidInput` outside :data:`CONTROL_DT_RANGE`.

    The one rule for Δt wherever it enters: a scenario file (the reader names the file and
    the key), :class:`~rnnctl.controller.Controller` and the RNN's own period.
    """
    lo, hi = CONTROL_DT_RANGE
    ok = isinstance(value, numbers.Real) and not isinstance(value, bool) and type(value).__name__ != "bool_"
    try:
        ok = ok and math.isfinite(value) and lo <= value <= hi
    except OverflowError:  # an integer too large for a float
        ok = False
    if not ok:
        raise InvalidInput(f"control_dt must be a number of seconds in [{lo:g}, {hi:g}], got {value!r}")
    return float(value)


def tick_count(duration: float, control_dt: float) -> int:
    """Ticks of a run, as the simulator counts them: t = 0, Δt, …, duration (at most MANY_TICKS)."""
    ratio = duration / control_dt
    return int(round(ratio)) + 1 if ratio < MANY_TICKS else MANY_TICKS


def check_work(ticks: int, substeps: int, source: str) -> None:
    """Refuse a run whose RNN worst-case work ticks × substeps exceeds :data:`MAX_RUN_SUBSTEPS`."""
    work = ticks * substeps
    if work > MAX_RUN_SUBSTEPS:
        raise RunTooLarge(
            source,
            f"{ticks} ticks × {substeps} RNN substeps = {work:.3g} substeps, above the limit of "
            f"{MAX_RUN_SUBSTEPS:.0e} per run; shorten the duration or lower [controller] substeps",
            "duration",
            float(work),
            float(MAX_RUN_SUBSTEPS),
        )
