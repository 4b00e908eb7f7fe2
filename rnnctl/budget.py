"""Up-front limits of a run: the control period, RNN substeps per tick and ticks × substeps.

A run that cannot finish in reasonable time is refused before it starts, with the
estimate and the limit in the message, instead of running for ever (``substeps = 1e9``
with ``tolerance = 0``). The memory of the trajectory log is bounded by the simulator
(:meth:`rnnctl.sim.Trajectory.allocate`); with the default substeps that bound is the
tighter one, so the per-run cap here applies to files that raise ``substeps``.
"""

from __future__ import annotations

import math
import numbers

from rnnctl.exceptions import InvalidInput, RunTooLarge

#: Accepted control periods Δt [s]; the discrete-time safety of the rows is shown for 1e-4 … 1e-2.
CONTROL_DT_RANGE = (1e-5, 1.0)
#: The control period where none is given [s] (a scenario file, a Controller, an RNN): 1 kHz.
DEFAULT_CONTROL_DT = 1e-3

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
