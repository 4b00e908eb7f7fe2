"""`rnnctl sweep`'s engine: methods × scenes as Dask tasks, rows appended as they finish.

Each scene (robot, seed) is one task (:func:`make_scene`) and each (method, scene) run one
task depending on it (:func:`run_method`), on a ``dask.distributed`` cluster: by default an
in-process :class:`~distributed.LocalCluster` (``workers`` processes, one thread each), or
the cluster at ``scheduler``. Workers get ``NUMBA_NUM_THREADS=1`` (and one BLAS thread)
in their environment before numba loads (:data:`WORKER_ENV` for the local cluster; the
``SingleThreaded`` worker plugin on any cluster), so N workers use N cores. The driver
writes finished rows as chunk files (:class:`~rnnctl.sweep.table.ResultsTable`) every
``chunk`` rows and on Ctrl-C; a rerun skips the keys already written.

No task raises: a scene that cannot be generated is an :class:`Unplaceable` value, which
becomes one ``unplaceable`` row (method :data:`SCENE_ROW`) for the scene, and a method that
fails is an ``error`` row. Rows do not depend on the machine's load: every run takes the
``offline`` budget mode of :mod:`rnnctl.budget` (iteration caps; the ticks whose wall time
went past the real-time budget are counted in ``over_budget_ticks``). If the cluster has
had no worker for ``worker_timeout`` seconds, the sweep stops with a :class:`SweepError`
(the rows finished until then are kept).
"""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rnnctl.budget import BUDGET_ENV, budget_mode_set
from rnnctl.exceptions import RnnctlError
from rnnctl.sweep.scenes import SceneGenerationError, cached_robot, cut, generate_scene
from rnnctl.sweep.table import ResultsTable, key_of

#: Environment of every worker process: one numba thread, one BLAS/OpenMP thread, and the
#: offline budget mode (:mod:`rnnctl.budget`) for anything a worker builds.
WORKER_ENV = {
    "NUMBA_NUM_THREADS": "1",
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    BUDGET_ENV: "offline",
}
#: The ``method`` of a scene's own row (``status`` ``unplaceable``: no scene for that seed).
SCENE_ROW = "(scene)"
#: Seconds without any worker after which a sweep gives up (:func:`run_sweep`).
WORKER_TIMEOUT = 60.0


class SweepError(RnnctlError):
    """A sweep that cannot run as asked (bad counts, unknown robot, no cluster)."""


@dataclass(frozen=True)
class Unplaceable:
    """The result of a scene task whose seed gave no valid scene (why, in ``message``)."""

    robot: str
    seed: int
    message: str


@dataclass(frozen=True)
class Task:
    """One run: a method on the scene (robot, seed) of a given duration [s]."""

    method: str
    robot: str
    seed: int
    duration: float

    @property
    def key(self) -> tuple:
        return (self.method, self.robot, self.seed, self.duration)


def make_scene(robot: str, seed: int, duration: float):
    """The scene of (robot, seed), cut to ``duration`` [s] (the scene does not depend on it).

    Raises:
        SceneGenerationError: No valid scene for this seed, or ``duration`` beyond the horizon.
    """
    return cut(generate_scene(robot, seed), duration)


def scene_task(robot: str, seed: int, duration: float):
    """:func:`make_scene` as a task that never raises: the scene, or :class:`Unplaceable`."""
    try:
        return make_scene(robot, seed, duration)
    except SceneGenerationError as exc:
        return Unplaceable(robot, seed, str(exc))


def _base_row(task: Task) -> dict:
    import numba

    return {
        "method": task.method,
        "robot": task.robot,
        "seed": task.seed,
        "duration": task.duration,
        "scene": f"{task.robot}-{task.seed:06d}",
        "numba_threads": int(numba.config.NUMBA_NUM_THREADS),  # the pool size (not launched)
        "worker": f"{os.uname().nodename}:{os.getpid()}",
    }


def error_row(task: Task, exc: BaseException, status: str = "error") -> dict:
    """The row of a run that raised ``exc`` (its type and message)."""
    return {
        **_base_row(task),
        "status": status,
        "error_type": type(exc).__name__,
        "error_message": str(exc)[:500],
        "finite": None,
    }


def unplaceable_row(robot: str, seed: int, duration: float, message: str) -> dict:
    """The one row of a scene that could not be generated (method :data:`SCENE_ROW`)."""
    task = Task(SCENE_ROW, robot, seed, duration)
    return {**_base_row(task), "status": "unplaceable", "error_type": "SceneGenerationError",
            "error_message": message[:500], "finite": None}  # fmt: skip


#: Metrics copied into a row (every one a field of :class:`~rnnctl.sim.metrics.Metrics`).
ROW_METRICS = (
    "safety_distance_m",
    "min_clearance_m",
    "min_clearance_time_s",
    "tracking_error_steady_max_m",
    "tracking_error_final_m",
    "steady_after_s",
    "infeasible_ticks",
    "stopped_ticks",
    "clipped_ticks",
    "max_joint_limit_violation_rad",
    "max_velocity_limit_violation_rad_s",
    "ticks",
    "control_dt_s",
    "tick_time_median_us",
    "tick_time_p99_us",
    "wall_time_s",
)
#: Metrics of the whole-body core (per-tick unavoidable rows, self clearance), copied when the
#: metrics have them (null otherwise): the ``unavoidable`` subset and the self-collision column.
CORE_METRICS = ("unavoidable_ticks", "min_self_clearance_m")


def run_method(task: Task, scenario) -> dict:
    """Run ``task.method`` on ``scenario`` and return its row (a task; never raises).

    The run takes the offline budget mode (:mod:`rnnctl.budget`): the row is a function of
    (method, scene) alone. ``scenario`` may be an :class:`Unplaceable` (then the row says so).
    """
    if isinstance(scenario, Unplaceable):
        return unplaceable_row(task.robot, task.seed, task.duration, scenario.message)
    with budget_mode_set("offline"):
        return _run_method(task, scenario)


def simulate_row(task: Task, scenario, method: str, facts: dict, geometry: bool | None = None):
    """``method``'s controller on ``scenario`` through the simulator, as a row task does it
    (the sweep's and the reaching benchmark's; never raises).

    Returns:
        (result, row): the row holds the base keys, ``facts``, ``status`` and ``finite``; the
        result is None when the run failed, and the row says why (``skipped``: the method
        cannot express the scene; ``error``: the exception's type and message).
    """
    from rnnctl.methods import PinkUnsupported, make_controller
    from rnnctl.sim.simulator import simulate

    try:
        robot = cached_robot(scenario.robot)
        controller = make_controller(method, scenario.control_problem(robot), scenario.control_dt)
        result = simulate(scenario, controller=controller, geometry=geometry)
    except PinkUnsupported as exc:
        return None, {**error_row(task, exc, "skipped"), **facts}
    except Exception as exc:  # a failing run is a row, whatever it raised
        return None, {**error_row(task, exc), **facts}
    log = result.trajectory
    finite = all(np.all(np.isfinite(a)) for a in (log.q, log.qdot, log.clearance))
    return result, {**_base_row(task), **facts, "status": "ok", "finite": bool(finite)}


def _run_method(task: Task, scenario) -> dict:
    facts = {
        "dynamic": any(np.any(o.primitives()[:, 4:7] != 0) for o in scenario.obstacles),
        "obstacles": ",".join(type(o).__name__ for o in scenario.obstacles),
    }
    # The critical points are what the methods are compared on; the coal clearance of the
    # meshes is not in Table 1, and measuring it every tick cost half of an rnn run.
    result, row = simulate_row(task, scenario, task.method, facts, geometry=False)
    if result is None:
        return row
    m, log, controller = result.metrics, result.trajectory, result.controller
    for k in ROW_METRICS:
        row[k] = m[k]
    for k in CORE_METRICS:
        row[k] = getattr(m, k, None)
    budget = getattr(controller.solver, "time_limit", None)  # the QP solvers' real-time budget
    row["over_budget_ticks"] = None if budget is None else int(np.sum(log.tick_time > budget))
    return row


def plan(
    robots: dict[str, int], methods: Iterable[str], duration: float, subsets: dict[str, int]
) -> list[Task]:
    """Every task of a sweep: each method on seeds 0 … count−1 of each robot (a method in
    ``subsets`` on its first ``subsets[method]`` seeds only).

    Tasks are ordered seed by seed across the robots, and a subset method's runs are spread
    evenly over that order (its seed s comes with seed ⌊s·count/N⌋), so that a sweep stopped
    early is a smaller sweep of the same proportions.
    """
    methods = list(methods)
    top = max(robots.values(), default=0)
    out = []
    for slot in range(top):
        for robot, count in robots.items():
            if slot >= count:
                continue
            for method in methods:
                n = min(subsets.get(method, count), count)
                if method not in subsets or n == count:
                    out.append(Task(method, robot, slot, float(duration)))
                else:
                    out += [
                        Task(method, robot, s, float(duration)) for s in range(n) if s * count // n == slot
                    ]
    return out


def _lock(folder: Path):
    """An exclusive lock on ``folder/.lock`` for this process (released when it exits, even
    on SIGKILL), so that two sweeps never append to one table at once."""
    import fcntl

    folder.mkdir(parents=True, exist_ok=True)
    f = open(folder / ".lock", "w")  # noqa: SIM115 - held for the whole sweep
    try:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError as exc:
        f.close()
        raise SweepError(f"another sweep is writing to {folder}/ (its .lock is held)") from exc
    return f


def check_robots(robots: Iterable[str]) -> None:
    """Raise :class:`SweepError` for a robot name that does not load."""
    for robot in robots:
        try:
            cached_robot(robot)
        except RnnctlError as exc:
            raise SweepError(f"robot {robot!r}: {exc}") from exc


def _single_threaded_plugin():
    """Dask worker plugin: one numba and BLAS thread in every worker of any cluster."""
    from dask.distributed import WorkerPlugin

    class SingleThreaded(WorkerPlugin):
        name = "rnnctl-single-threaded"

        def setup(self, worker=None) -> None:
            # numba reads NUMBA_NUM_THREADS again at each compilation: this takes effect as
            # long as no parallel region has launched the thread pool (the sweep runs none).
            os.environ.update(WORKER_ENV)

    return SingleThreaded()


def _client(workers: int, scheduler: str | None):
    from dask.distributed import Client, LocalCluster

    if scheduler:
        try:
            client = Client(scheduler, timeout=10)
        except (OSError, TimeoutError, ValueError, TypeError) as exc:
            raise SweepError(f"--scheduler {scheduler!r}: no Dask scheduler reached there: {exc}") from exc
        return client, None
    # Spawned workers re-import the driver's main module (hence numba) before the nanny's
    # env applies: the environment they are spawned with must already say one thread. Only
    # while the cluster starts (the nannies keep the environment they were spawned with):
    # numba in the driver reads NUMBA_NUM_THREADS again at each compilation and refuses a
    # value other than its running pool's.
    saved = {k: os.environ.get(k) for k in WORKER_ENV}
    os.environ.update(WORKER_ENV)
    try:
        cluster = LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            env=dict(WORKER_ENV),
            host="127.0.0.1",  # scheduler, workers and dashboard on the loopback only
            dashboard_address="127.0.0.1:0",
            silence_logs=logging.ERROR,
        )
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    return Client(cluster), cluster


def _scene_of(key: tuple) -> tuple:
    """(robot, seed, duration) of a row key or task key."""
    return key[1], key[2], key[3]


def remaining(tasks: Iterable[Task], done: set[tuple]) -> list[Task]:
    """The tasks whose key is not in ``done`` and whose scene has no ``unplaceable`` row there."""
    lost = {_scene_of(k) for k in done if k[0] == SCENE_ROW}  # seeds that gave no scene
    return [t for t in tasks if t.key not in done and _scene_of(t.key) not in lost]


def run_sweep(
    tasks: list[Task],
    out,
    workers: int = 2,
    scheduler: str | None = None,
    chunk: int = 50,
    progress: Callable[[int], None] | None = None,
    worker_timeout: float = WORKER_TIMEOUT,
    scene: Callable = scene_task,
    run: Callable = run_method,
    table: ResultsTable | None = None,
) -> dict:
    """Run the tasks not yet in ``out``'s table on a Dask cluster, appending their rows.

    A scene that cannot be generated gets one ``unplaceable`` row, and its methods' tasks
    count as done (a rerun skips them too). ``scene(robot, seed, duration)`` and
    ``run(task, scene)`` are the two tasks (the Table-1 sweep's by default; the reaching
    benchmark, :mod:`rnnctl.reach.bench`, passes its own with its own ``table``).

    Raises:
        SweepError: Another sweep holds ``out``; the scheduler cannot be reached; the cluster
            had no worker for ``worker_timeout`` seconds (the rows finished so far are kept).

    Returns:
        ``{"planned", "skipped", "ran", "wall_s"}``: tasks asked, already done, run now, and
        the wall time of the run [s].
    """
    from dask.distributed import wait

    check_robots({t.robot for t in tasks})
    table = ResultsTable(out) if table is None else table
    lock = _lock(Path(out))
    todo = remaining(tasks, table.finished())
    stats = {"planned": len(tasks), "skipped": len(tasks) - len(todo), "ran": 0, "wall_s": 0.0}
    if not todo:
        lock.close()
        return stats
    start = time.perf_counter()
    try:
        client, cluster = _client(workers, scheduler)
    except BaseException:
        lock.close()
        raise
    buffer: list[dict] = []
    window = max(32, 16 * max(workers, len(client.nthreads())))  # tasks in flight at once
    scenes: dict[tuple, object] = {}
    users: dict[tuple, int] = {}
    futures: dict[object, tuple] = {}
    unplaced: set[tuple] = set()  # scenes whose unplaceable row is written
    pending = iter(enumerate(todo))

    def submit_next() -> None:
        item = next(pending, None)
        if item is None:
            return
        i, task = item
        sid = (task.robot, task.seed, task.duration)
        if sid not in scenes:
            scenes[sid] = client.submit(scene, *sid, key=f"scene-{task.robot}-{task.seed}-{i}")
            users[sid] = 0
        users[sid] += 1
        fut = client.submit(run, task, scenes[sid], key=f"run-{task.method}-{task.robot}-{i}")
        futures[fut] = (task, sid)

    def take(fut) -> None:
        task, sid = futures.pop(fut)
        try:
            row = fut.result()
        except Exception as exc:  # a worker died under the task (KilledWorker), a lost connection
            row = {**error_row(task, exc), "numba_threads": None, "worker": "driver"}
        if row["status"] == "unplaceable":
            row = None if sid in unplaced else row
            unplaced.add(sid)
        else:
            assert key_of(row) == task.key
        if row is not None:
            buffer.append(row)
        users[sid] -= 1
        if not users[sid]:
            del scenes[sid], users[sid]  # release the scene's data on the cluster
        submit_next()

    idle_since = None
    try:
        client.register_plugin(_single_threaded_plugin())
        for _ in range(window):
            submit_next()
        while futures:
            try:
                finished, _ = wait(list(futures), timeout=1.0, return_when="FIRST_COMPLETED")
            except TimeoutError:
                finished = ()
            if not finished:
                if client.nthreads():
                    idle_since = None
                elif idle_since is None:
                    idle_since = time.monotonic()
                elif time.monotonic() - idle_since > worker_timeout:
                    where = scheduler or "the local cluster"
                    raise SweepError(
                        f"no Dask worker at {where} for {worker_timeout:g} s (they died, or none joined): "
                        f"stopped with {len(futures)} runs unfinished; the finished rows are kept, rerun "
                        "the same command to resume"
                    )
                continue
            for fut in finished:
                take(fut)
                if progress is not None:
                    progress(1)
            if len(buffer) >= chunk:
                table.append(buffer)
                stats["ran"] += len(buffer)
                buffer = []
    finally:
        table.append(buffer)  # on success, Ctrl-C or an error: keep what finished, first
        stats["ran"] += len(buffer)
        if futures:  # stopped early: nothing left for the scheduler to hold, the close is quick
            client.cancel([*futures, *scenes.values()], force=True)
        futures.clear()
        scenes.clear()
        client.close(timeout=10)
        if cluster is not None:
            cluster.close(timeout=10)
        lock.close()
    stats["wall_s"] = time.perf_counter() - start
    return stats
