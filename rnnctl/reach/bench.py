"""``rnnctl reach``'s engine: reach methods × seeded problems on the sweep's Dask runner.

The runner, the plan of tasks, the Parquet chunk table and its resumption are the Table-1
sweep's (:func:`rnnctl.sweep.runner.run_sweep`, :class:`~rnnctl.sweep.table.ResultsTable`):
one task per problem (:func:`make_problem`: :func:`rnnctl.reach.scenes.generate_problem`)
and one per (method, problem) depending on it (:func:`run_reach`), rows keyed by (method,
robot, seed, time limit) in :data:`SCHEMA`; a rerun skips the keys already written.

A reach method is a controller of :mod:`rnnctl.methods` with or without the OMPL guide
(:data:`REACH_METHODS`). Every run is :func:`rnnctl.sim.simulator.simulate` under a
:class:`~rnnctl.reach.monitor.ReachMonitor`, as ``rnnctl simulate`` runs a scenario with
``[reach]``.
"""

from __future__ import annotations

from dataclasses import replace

import pyarrow as pa

from rnnctl.reach.scenes import KINDS, generate_problem, spec_for, with_guide
from rnnctl.sweep.runner import Task, error_row, simulate_row
from rnnctl.sweep.table import ResultsTable

#: Reach method → (controller method of :data:`rnnctl.methods.METHODS`, guide).
REACH_METHODS: dict[str, tuple[str, str]] = {
    "rnn": ("rnn", "none"),
    "rnn+guide": ("rnn", "ompl"),
    "daqp": ("daqp", "none"),
    "neo": ("neo", "none"),
    "pink": ("pink", "none"),
    "apf": ("apf", "none"),
}
#: The robots of the committed run.
DEFAULT_ROBOTS = "panda=200,iiwa14-generated=200,pr2-right-arm=200"

#: Columns of a reach row (undefined values are null).
SCHEMA = pa.schema(
    [
        ("method", pa.string()),
        ("robot", pa.string()),
        ("seed", pa.int64()),
        ("duration", pa.float64()),  # the time limit [s]
        ("scene", pa.string()),
        ("kind", pa.string()),
        ("cuboids", pa.int64()),
        ("status", pa.string()),  # ok | error | skipped
        ("error_type", pa.string()),
        ("error_message", pa.string()),
        ("finite", pa.bool_()),
        ("outcome", pa.string()),  # success | collision | stuck | timeout
        ("time_to_reach_s", pa.float64()),
        ("ended_at_s", pa.float64()),
        ("planning_time_s", pa.float64()),
        ("plans", pa.int64()),
        ("plans_found", pa.int64()),
        ("position_error_m", pa.float64()),
        ("orientation_error_rad", pa.float64()),
        ("safety_distance_m", pa.float64()),
        ("min_clearance_m", pa.float64()),  # critical points' spheres
        ("geometry_clearance_min_m", pa.float64()),  # coal, where measured
        ("infeasible_ticks", pa.int64()),
        ("stopped_ticks", pa.int64()),
        ("max_joint_limit_violation_rad", pa.float64()),
        ("max_velocity_limit_violation_rad_s", pa.float64()),
        ("ticks", pa.int64()),
        ("control_dt_s", pa.float64()),
        ("tick_time_median_us", pa.float64()),
        ("tick_time_p99_us", pa.float64()),
        ("wall_time_s", pa.float64()),
        ("numba_threads", pa.int64()),
        ("worker", pa.string()),
    ]
)


def reach_table(folder) -> ResultsTable:
    """The results table of a reaching benchmark in ``folder``."""
    return ResultsTable(folder, SCHEMA)


def make_problem(robot: str, seed: int, duration: float):
    """The problem of (robot, seed) with time limit ``duration`` [s] (a task)."""
    spec = spec_for(robot)
    return generate_problem(robot, seed, replace(spec, reach=replace(spec.reach, time_limit=duration)))


def _facts(scenario) -> dict:
    kind = next((k for k in KINDS if f"-{k}-" in scenario.name), None)
    return {"scene": scenario.name, "kind": kind, "cuboids": len(scenario.obstacles)}


def run_reach(task: Task, scenario) -> dict:
    """Run reach method ``task.method`` on the problem and return its row (a task; never raises)."""
    from rnnctl.methods import METHODS, PinkUnsupported

    facts = _facts(scenario)
    try:
        controller_method, guide = REACH_METHODS[task.method]
        if controller_method not in METHODS:
            raise PinkUnsupported(f"method {controller_method!r} is not in this build's rnnctl.methods")
        problem = with_guide(scenario, guide)
    except PinkUnsupported as exc:
        return {**error_row(task, exc, "skipped"), **facts}
    except Exception as exc:  # a failing run is a row, whatever it raised
        return {**error_row(task, exc), **facts}
    result, row = simulate_row(task, problem, controller_method, facts)
    if result is None:
        return row
    m = result.metrics
    reach = m.reach or {}
    row.update(
        outcome=m.reach_outcome,
        time_to_reach_s=m.time_to_reach_s,
        ended_at_s=reach.get("ended_at_s"),
        planning_time_s=m.planning_time_s,
        plans=reach.get("plans"),
        plans_found=reach.get("plans_found"),
        position_error_m=reach.get("position_error_m"),
        orientation_error_rad=reach.get("orientation_error_rad"),
    )
    for k in (
        "safety_distance_m",
        "min_clearance_m",
        "geometry_clearance_min_m",
        "infeasible_ticks",
        "stopped_ticks",
        "max_joint_limit_violation_rad",
        "max_velocity_limit_violation_rad_s",
        "ticks",
        "control_dt_s",
        "tick_time_median_us",
        "tick_time_p99_us",
        "wall_time_s",
    ):
        row[k] = m[k]
    row["scene"] = facts["scene"]  # the problem's name (kind and seed), not the sweep's robot-seed
    return row


def plan_tasks(robots: dict[str, int], methods, time_limit: float) -> list[Task]:
    """Every (method, robot, seed) of a benchmark, seed by seed across robots (a run stopped early
    is a smaller benchmark of the same proportions)."""
    from rnnctl.sweep.runner import plan

    return plan(robots, methods, time_limit, {})


def run_benchmark(tasks: list[Task], out, workers: int = 2, scheduler=None, chunk: int = 20, progress=None):
    """Run the tasks not yet in ``out``'s table (the sweep's :func:`~rnnctl.sweep.runner.run_sweep`)."""
    from rnnctl.sweep.runner import run_sweep

    return run_sweep(
        tasks,
        out,
        workers,
        scheduler,
        chunk,
        progress,
        scene=make_problem,
        run=run_reach,
        table=reach_table(out),
    )
