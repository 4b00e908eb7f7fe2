"""Reaching in clutter as a task (issue 18): a goal pose, tolerances, a time limit, an outcome.

- :mod:`rnnctl.reach.spec`: the ``[reach]`` table (:class:`~rnnctl.reach.spec.ReachSpec`);
- :mod:`rnnctl.reach.outcome`: success / collision / stuck / timeout and the stall detector;
- :mod:`rnnctl.reach.monitor`: the reach inside the simulator (guide, true clearance);
- :mod:`rnnctl.reach.scenes`: seeded scenes of cuboids (shelves, counter, two cells, tunnel)
  and start / goal problems in them;
- :mod:`rnnctl.reach.bench`: ``rnnctl reach``, the reaching benchmark on the sweep's Dask
  runner, and :mod:`rnnctl.reach.report` its tables.

Only :mod:`~rnnctl.reach.spec` is imported here (the scenario reader needs it); the rest
loads on use.
"""

from rnnctl.reach.spec import GUIDES, ReachSpec

__all__ = ["GUIDES", "ReachSpec"]
