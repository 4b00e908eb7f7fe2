r"""The velocity-level QP (11) of a robot, a target and obstacles, with an online API.

:class:`ControlProblem` holds what defines (11): the robot, the task (position or pose),
the target path, the obstacles (packed into primitives), the parameters k, α, d, g and an
optional posture objective. It is what a user's loop updates between ticks:

- :meth:`ControlProblem.set_target` replaces the target;
- :meth:`ControlProblem.update_obstacles` moves obstacles to measured positions (and
  velocities, or estimates them from successive positions).

Obstacles whose rows are EXTERNAL (convex meshes, point clouds) get their geometry each
tick in :meth:`ControlProblem.prepare`, from the critical points where Pinocchio has put
them, into every :class:`~rnnctl.qp.assembly.Assembly` built on the problem.

The QP itself is assembled by :mod:`rnnctl.qp.assembly` (compiled, one implementation);
:meth:`ControlProblem.build` returns one tick's QP as a :class:`qpsolvers.Problem`.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from rnnctl.exceptions import InvalidInput, InvalidObstacle, StampError
from rnnctl.obstacles.obstacle import Obstacle
from rnnctl.obstacles.proximity import WIDTH
from rnnctl.qp.assembly import Assembly, TickQP
from rnnctl.qp.bodies import SelfCollision, body_tables
from rnnctl.qp.class_k import ClassK
from rnnctl.qp.measurements import _LiveState, hold_at_horizon, stamp_rows
from rnnctl.qp.targets import CALLABLE, Target
from rnnctl.qp.tasks import POSE, PoseTask, PositionTask, make_task
from rnnctl.robot.robot import Robot


def _number(value) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(
        value, (bool, np.bool_)
    )


@dataclass(frozen=True)
class ControlParameters:
    """Parameters of QP (11) (paper §4.1 defaults).

    Attributes:
        gain: k of (11b) in [1/s].
        joint_limit_gain: α of (11c) in [1/s].
        safety_distance: d of (4) in [m].
        class_k: g of (5).
        avoidance: Whether the obstacle rows (11d) are part of the QP (the self-collision
            rows are set apart, by :class:`~rnnctl.qp.bodies.SelfCollision`).
        discrete_time: Cap g at |D|/Δt of the controller's period (see
            :mod:`rnnctl.qp.class_k`); False gives the continuous-time rows as written.
        activation_distance: A pair gets a row (11d) only while its margin D is below this
            [m] (broadphase, :mod:`rnnctl.qp.obstacle_rows`); > 0. Choose it so that g of it
            exceeds the fastest approach (200 × 0.1 = 20 m/s for the paper's g).
        row_budget: At most this many rows (11d) (the nearest pairs), ≥ 1; the QP has
            min(row_budget, pairs) rows.
    """

    gain: float = 8.0
    joint_limit_gain: float = 8.0
    safety_distance: float = 0.1
    class_k: ClassK = field(default_factory=lambda: ClassK.of_kind("linear", 200.0))
    avoidance: bool = True
    discrete_time: bool = True
    activation_distance: float = 0.1
    row_budget: int = 48

    def __post_init__(self) -> None:
        for name in ("gain", "joint_limit_gain"):
            value = getattr(self, name)
            if not (_number(value) and np.isfinite(value) and 0 < value < 1e9):
                raise InvalidInput(f"{name} must be a positive number below 1e9 [1/s], got {value!r}")
        d = self.safety_distance
        if not (_number(d) and np.isfinite(d) and 0 <= d < 1e3):
            raise InvalidInput(f"safety_distance must be a number in [0, 1000) [m], got {d!r}")
        if not isinstance(self.class_k, ClassK):
            raise InvalidInput(f"class_k must be a ClassK, got {self.class_k!r}")
        act = self.activation_distance
        if not (_number(act) and np.isfinite(act) and 0 < act <= 100):
            raise InvalidInput(f"activation_distance must be a number in (0, 100] [m], got {act!r}")
        budget = self.row_budget
        ok = isinstance(budget, (int, np.integer)) and not isinstance(budget, (bool, np.bool_))
        if not (ok and 1 <= budget <= 100_000):
            raise InvalidInput(f"row_budget must be an integer in [1, 100000], got {budget!r}")


@dataclass(frozen=True)
class Posture:
    """Posture objective: the cost ½(θ̇ − θ̇_p)ᵀW(θ̇ − θ̇_p), θ̇_p = k_p (θ_rest − θ).

    Attributes:
        weights: Diagonal of W, shape (n,) or a scalar, positive.
        configuration: θ_rest per velocity coordinate [rad] (bounded joints; continuous
            joints get no posture term), shape (n,); None: W only (θ̇_p = 0).
        gain: k_p in [1/s].
    """

    weights: Sequence[float] | float = 1.0
    configuration: Sequence[float] | None = None
    gain: float = 1.0


class ControlProblem:
    """Builds QP (11) for a robot, a set of obstacles and a target path.

    Args:
        robot: The manipulator with its critical points.
        obstacles: Obstacles in the robot's task space (dimension ``robot.m``; 3 for a pose
            task).
        target: Desired path x_d(t) (with an orientation for a pose task).
        parameters: k, α, d, g.
        task: ``"position"`` (default: the robot's task axes), ``"pose"``, or a task object.
        posture: Optional posture objective (:class:`Posture`).
        self_collision: The self-collision rows (:class:`~rnnctl.qp.bodies.SelfCollision`;
            default: on, margin 0.01 m, where the robot has collision geometry).
        velocity_filter: Time constant τ [s] of the low-pass filter on obstacle velocities
            estimated from successive :meth:`update_obstacles` positions (0: raw
            differences).
    """

    def __init__(
        self,
        robot: Robot,
        obstacles: Sequence[Obstacle],
        target: Target,
        parameters: ControlParameters | None = None,
        task=None,
        posture: Posture | None = None,
        velocity_filter: float = 0.05,
        self_collision: SelfCollision | None = None,
    ):
        if not isinstance(robot, Robot):
            raise InvalidInput(f"robot must be an rnnctl Robot (see load_robot), got {type(robot).__name__}")
        self.robot = robot
        self.task: PositionTask | PoseTask = make_task(task)
        self.parameters = parameters or ControlParameters()
        if not isinstance(self.parameters, ControlParameters):
            raise InvalidInput(f"parameters must be ControlParameters, got {parameters!r}")
        if self.task.code == POSE and robot.task_axes != (0, 1, 2):
            raise InvalidInput(f"a pose task needs a 3-D robot; {robot.name} has task axes {robot.task_axes}")
        self.space_dim = 3 if self.task.code == POSE else robot.m
        self.obstacles = list(obstacles)
        for i, ob in enumerate(self.obstacles):
            if not isinstance(ob, Obstacle):
                raise InvalidInput(f"obstacle {i} must be an rnnctl Obstacle, got {type(ob).__name__}")
            if ob.dim != self.space_dim:
                raise InvalidInput(
                    f"obstacle {i} has dimension {ob.dim} but {robot.name}'s task space has {self.space_dim}"
                )
        self._counts = [ob.count for ob in self.obstacles]
        self.prims = (
            np.ascontiguousarray(np.concatenate([ob.primitives() for ob in self.obstacles]))
            if self.obstacles
            else np.zeros((0, WIDTH))
        )
        self.obstacle_count = self.prims.shape[0]
        starts = np.concatenate([[0], np.cumsum(self._counts)]).astype(int)
        self._slices = [slice(int(a), int(b)) for a, b in zip(starts[:-1], starts[1:], strict=True)]
        external = [(ob, sl) for ob, sl in zip(self.obstacles, self._slices, strict=True) if ob.external]
        if external and self.space_dim != 3:
            raise InvalidInput("meshes and point clouds need a 3-D task space")
        self._external = external
        index = [j for _, sl in external for j in range(sl.start, sl.stop)]
        #: Column of each primitive in :attr:`external_geometry` (−1: compiled, not EXTERNAL).
        self.external_columns = np.full(self.obstacle_count, -1, dtype=np.int64)
        self.external_columns[index] = np.arange(len(index))
        #: Geometry of the EXTERNAL primitives per critical point, (a, E, 10), filled by
        #: :meth:`prepare` each tick and read by every assembly built on this problem.
        self.external_geometry = np.zeros((robot.a, len(index), 10))
        self.external_geometry[:, :, 0] = np.inf
        if self_collision is None:
            self_collision = SelfCollision()
        if not isinstance(self_collision, SelfCollision):
            raise InvalidInput(f"self_collision must be a SelfCollision, got {self_collision!r}")
        if self_collision.enabled and self_collision.pairs is None and robot.collision_pairs() is None:
            self_collision = replace(self_collision, enabled=False)  # no geometry to take pairs from
        self.self_collision = self_collision
        #: Groups and self pairs of the robot's spheres (:func:`~rnnctl.qp.bodies.body_tables`).
        self.bodies = body_tables(robot, self_collision)
        #: Rows whose velocity update_obstacles estimates (not those of point clouds).
        self._estimable = np.ones(self.obstacle_count, dtype=bool)
        for ob, sl in zip(self.obstacles, self._slices, strict=True):
            if ob.keeps_positions:
                self._estimable[sl] = False
        self._pending = np.zeros(self.obstacle_count, dtype=bool)
        self._has_pending = False
        self._last = self.prims[:, 1:8].copy()  # positions, velocities and stamp of the last update
        self._updated = False  # no update_obstacles yet: the first one has no velocity estimate
        self._measured_velocity = True
        if not (_number(velocity_filter) and np.isfinite(velocity_filter) and velocity_filter >= 0):
            raise InvalidInput(f"velocity_filter must be a number >= 0 [s], got {velocity_filter!r}")
        self.velocity_filter = float(velocity_filter)
        self.set_target(target)
        self.cost = self._cost(posture)
        self.posture = posture

    # -- sizes ---------------------------------------------------------------------------
    @property
    def task_rows(self) -> int:
        """Rows m of (11b): the task-space dimension, or 6 for a pose task."""
        return self.task.rows(self.robot)

    @property
    def obstacle_rows(self) -> bool:
        """Whether (critical point, obstacle) pairs get rows (11d)."""
        return bool(self.parameters.avoidance and self.obstacle_count and self.robot.a)

    @property
    def self_rows(self) -> bool:
        """Whether self-collision pairs get rows (11d)."""
        return bool(self.self_collision.enabled and self.bodies.self_pairs.shape[0])

    @property
    def pair_keys(self) -> int:
        """Number of pairs that may get a row: a·B obstacle pairs, then the self pairs."""
        return self.robot.a * self.obstacle_count + self.bodies.self_pairs.shape[0]

    @property
    def external_count(self) -> int:
        """Number of EXTERNAL primitives (mesh and point-cloud slots)."""
        return self.external_geometry.shape[1]

    @property
    def n_rows(self) -> int:
        """Rows (11d) of the QP: the pair-row slots, min(row budget, pairs that may get a
        row); 0 when no pair kind gets rows."""
        pairs = self.robot.a * self.obstacle_count * self.obstacle_rows
        pairs += self.bodies.self_pairs.shape[0] * self.self_rows
        return min(self.parameters.row_budget, pairs)

    # -- online API ----------------------------------------------------------------------
    def set_target(self, target: Target) -> None:
        """Track ``target`` from the next tick on.

        Raises:
            InvalidInput: Not a Target, wrong dimension, or no orientation for a pose task.
        """
        if not isinstance(target, Target):
            raise InvalidInput(
                f"target must be an rnnctl Target (Circle, Path, ...), got {type(target).__name__}"
            )
        want = 3 if self.task.code == POSE else self.robot.m
        if target.dim != want:
            raise InvalidInput(
                f"target has dimension {target.dim} but {self.robot.name}'s task space has {want}"
            )
        if self.task.code == POSE and target.orientation is None:
            raise InvalidInput("a pose task needs a target with an orientation (orientation=R_d)")
        self.target = target
        self.target_packed = target.pack()
        #: Bumped by every set_target (compiled callers rebuild their argument lists).
        self.target_version = getattr(self, "target_version", -1) + 1
        self._callable = target if target.code == CALLABLE else None

    def update_obstacles(self, positions, velocities=None, t: float | None = None) -> None:
        """Move the obstacles to measured positions, stamped in the controller's time base.

        Args:
            positions: One entry per obstacle, each shaped like its reference points
                (a shape or a mesh: its centre (dim,); a point set: (b, dim), (dim,) for
                b = 1; a point cloud: any (N, 3), N >= 1); ``None`` leaves that obstacle
                as it is (its stamp too: a 30 Hz cloud beside a 1 kHz sphere). A single
                array is accepted for a single obstacle.
            velocities: Measured velocities in the same layout [m/s] (a point cloud's
                entry may be None: zero, or (3,) for all its points); None estimates them
                from successive positions (finite differences, low-pass filtered with
                time constant ``velocity_filter``; zero at the first update) for every
                obstacle but point clouds, whose points have no identity between updates
                (zero velocity).
            t: Time of the measurement [s], in the time base of the ``t`` given to
                ``Controller.step`` (see :class:`rnnctl.Clock` to run on
                ``time.monotonic()``); None stamps it with the next tick's time.

        Raises:
            InvalidObstacle: Wrong number of entries, wrong shapes (every array's shape is
                checked, not only its size: a transposed array is refused), or non-finite
                values.
            EmptyPointCloud: A point cloud's entry has no point.
            StampError: ``t`` is older than the previous update of an obstacle it moves, or
                more than :attr:`stamp_horizon` ahead of the next tick.

        Nothing is changed when it raises. A stamp ahead of the next tick is checked here
        against the latest tick (plus a period, or the wall time elapsed since it if longer:
        a loop may be preempted between them), and again, exactly, at the next tick (the
        first update may come before any tick): there ``Controller.step`` raises it.
        """
        if t is not None:
            if not (_number(t) and np.isfinite(t)):
                raise InvalidObstacle(f"t must be a finite number [s], got {t!r}")
            t = float(t)
        live = self._live_state()
        pos = self._entries(positions, "positions")
        vel = None if velocities is None else self._entries(velocities, "velocities")
        shaped, staged = [], []
        for i, ob in enumerate(self.obstacles):
            if pos[i] is None:
                if vel is not None and vel[i] is not None and not ob.keeps_positions:
                    raise InvalidObstacle(f"velocities[{i}] is given but positions[{i}] is None")
                continue
            v = None if vel is None else vel[i]
            if ob.keeps_positions:
                staged.append((i, ob, ob.validate(pos[i], v)))  # checked (and indexed) before any change
            else:
                shaped.append(
                    (
                        i,
                        self._shaped(pos[i], i, "positions"),
                        None if v is None else self._shaped(v, i, "velocities"),
                    )
                )
        if t is not None:
            self._check_stamp(t, [i for i, *_ in shaped] + [i for i, *_ in staged])
        m, prims = self.space_dim, self.prims
        for _, ob, args in staged:
            ob.assign(*args)
        rows = live.rows
        rows[:] = False
        for i, p, v in shaped:
            sl = self._slices[i]
            prims[sl, 1 : 1 + m] = p
            live.given[sl] = v is not None
            if v is not None:
                prims[sl, 4 : 4 + m] = v
            rows[sl] = True
        for i, ob, _ in staged:
            rows[self._slices[i]] = True
            live.moving[self._slices[i]] = ob.index[6] > 0.0
        live.measured |= rows
        if t is None:
            self._pending |= rows
            self._has_pending = bool(self._pending.any())
        else:
            self._stamp(t, rows)
            live.unchecked = live.unchecked or live.t_tick is None
        live.watch = True

    #: Default of :attr:`stamp_horizon` [s].
    STAMP_HORIZON = 0.05

    @property
    def stamp_horizon(self) -> float:
        """How far [s] a measurement stamp may lie ahead of the next tick, and how far a
        measured obstacle is extrapolated from its stamp (default :attr:`STAMP_HORIZON`).

        An obstacle moved by :meth:`update_obstacles` stamped s is, at tick t, where its
        velocity takes it by min(t − s, horizon): a measurement is not extrapolated beyond
        the horizon (a sensor that falls silent leaves its obstacle where it was predicted
        at s + horizon, at rest). A stamp more than the horizon ahead of the next tick is
        refused (:class:`~rnnctl.exceptions.StampError`), so no extrapolation back in time
        exceeds it either. Obstacles never updated keep their constant-velocity model.
        """
        return self._live_state().horizon

    @stamp_horizon.setter
    def stamp_horizon(self, value: float) -> None:
        if not (_number(value) and np.isfinite(value) and value > 0):
            raise InvalidInput(f"stamp_horizon must be a positive number [s], got {value!r}")
        self._live_state().horizon = float(value)

    def _live_state(self) -> _LiveState:
        live = self.__dict__.get("_live")
        if live is None:
            live = self._live = _LiveState(self.obstacle_count, self.STAMP_HORIZON)
        return live

    def _check_stamp(self, t: float, updated: list[int]) -> None:
        """Refuse a stamp older than a moved obstacle's previous one, or beyond the horizon."""
        live = self._live_state()
        for i in updated:
            row = self._slices[i].start
            if live.seen[row] and t < self._last[row, 6]:
                raise StampError(
                    f"update_obstacles(t={t!r}): older than obstacle {i}'s previous update "
                    f"(t = {float(self._last[row, 6])!r} s); stamps must not go back in time"
                )
        if live.t_tick is not None:  # the next tick is at least a period after the latest,
            # and no earlier than the wall time elapsed since (a loop preempted between them)
            period = live.t_tick - live.t_tick_prev if live.t_tick_prev is not None else 0.0
            elapsed = max(time.perf_counter() - live.wall_tick, 0.0)
            self._refuse_ahead(t, live.t_tick + max(period, elapsed), "next tick")

    def _refuse_ahead(self, t: float, tick: float, which: str) -> None:
        horizon = self._live_state().horizon
        if t > tick + horizon:
            raise StampError(
                f"update_obstacles(t={t!r}): {t - tick:.6g} s ahead of the {which} (t = {tick!r} s), "
                f"more than stamp_horizon = {horizon} s; stamps must be in the time base of "
                "Controller.step's t (rnnctl.Clock converts time.monotonic() stamps)"
            )

    def _stamp(self, t: float, rows: np.ndarray | None = None) -> None:
        """Stamp ``rows`` (default: the pending ones) with ``t``, estimating velocities."""
        live = self._live_state()
        if rows is None:  # pending updates, stamped at this tick (never before their previous stamp)
            rows = self._pending.copy()
            t = max(t, float(np.max(self._last[rows & live.seen, 6], initial=-np.inf)))
        moving = stamp_rows(self.prims, self._last, rows, self._estimable, live.given, live.seen, live.moving,
                            t, self.velocity_filter, self.space_dim)  # fmt: skip
        self._pending &= ~rows
        self._has_pending = bool(self._pending.any())
        live.seen |= rows
        if moving:
            live.due = min(live.due, t + live.horizon)

    def _entries(self, values, what: str) -> list:
        """``values`` as one entry per obstacle (an entry may be None)."""
        if len(self.obstacles) == 1 and not (isinstance(values, (list, tuple)) and len(values) == 1):
            values = [values]
        if not isinstance(values, (list, tuple)) or len(values) != len(self.obstacles):
            got = f"{len(values)} entries" if isinstance(values, (list, tuple)) else type(values).__name__
            raise InvalidObstacle(
                f"{what} must have one entry per obstacle ({len(self.obstacles)}), got {got}"
            )
        return list(values)

    def _shaped(self, v, i: int, what: str) -> np.ndarray:
        """Entry ``i`` as (count, dim) finite numbers: its shape must be (count, dim), or
        (dim,) for one point; a transposed or flattened array is refused."""
        count, m = self._counts[i], self.space_dim
        want = f"{what}[{i}] must be {count} point(s) of {m} finite numbers"
        shape = f"({m},) or (1, {m})" if count == 1 else f"({count}, {m})"
        try:
            arr = np.asarray(v, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InvalidObstacle(f"{want}, got {v!r}") from exc
        if arr.shape != (count, m) and not (count == 1 and arr.shape == (m,)):
            raise InvalidObstacle(f"{want}, shape {shape}, got shape {arr.shape}")
        if not np.isfinite(arr).all():
            raise InvalidObstacle(f"{want}, got {arr.tolist()!r}")
        return arr.reshape(count, m)

    def _watch(self, t: float) -> None:
        """At every tick after an update: record the tick, check stamps made before any tick
        against it, and hold measured obstacles at their horizon (see :attr:`stamp_horizon`)."""
        live = self._live
        if live.unchecked:
            live.unchecked = False
            rows = live.seen & ~self._pending
            if rows.any():
                ahead = int(np.argmax(np.where(rows, self._last[:, 6], -np.inf)))
                self._refuse_ahead(float(self._last[ahead, 6]), t, "first tick")
        live.t_tick_prev, live.t_tick, live.wall_tick = live.t_tick, t, time.perf_counter()
        if t > live.due:
            live.due = hold_at_horizon(
                self.prims, live.moving, self._estimable, t, live.horizon, self.space_dim
            )

    def reference_points(self, t: float) -> np.ndarray:
        """Where the obstacles are at ``t`` [s]: their centres or points, shape (b, dim)."""
        m, p = self.space_dim, self.prims
        return p[:, 1 : 1 + m] + p[:, 4 : 4 + m] * (t - p[:, 7:8])

    @property
    def has_external(self) -> bool:
        """Whether some obstacle's rows are filled in Python each tick (meshes, point clouds)."""
        return bool(self._external)

    @property
    def needs_prepare(self) -> bool:
        """Whether :meth:`prepare` has work this tick (a pending update, a target callable,
        or meshes and point clouds)."""
        return (
            self._has_pending or self._callable is not None or bool(self._external)
            or "_live" in self.__dict__ and self._live.watch
        )  # fmt: skip

    def prepare(self, t: float) -> None:
        """Per-tick work done in Python before the compiled assembly (stamps, callables, the
        geometry of EXTERNAL rows). Pinocchio must have run at the tick's q."""
        if self._has_pending:
            self._stamp(t)
        if "_live" in self.__dict__:
            self._watch(t)
        if self._callable is not None:
            self._callable.fill(self.target_packed, t)
        if self._external:
            self._fill_external(t)

    def _fill_external(self, t: float) -> None:
        """Meshes and clouds: their rows' geometry at the critical points where Pinocchio has
        them (:attr:`external_geometry`, which every assembly of this problem reads)."""
        from rnnctl.robot.kinematics import frame_positions

        robot, V = self.robot, self.robot.views
        if not hasattr(self, "_frames"):
            self._frames = np.zeros((robot.a + 1, 3))
        pos = self._frames
        frame_positions(V.oMi, robot.layout.ints, robot.layout.floats, pos)
        points, radii = pos[1:], robot.radii
        k = 0
        for ob, sl in self._external:
            count = sl.stop - sl.start
            ob.external_geometry(self.prims[sl], points, radii, t, self.external_geometry[:, k : k + count])
            k += count

    # -- cost ----------------------------------------------------------------------------
    def _cost(self, posture: Posture | None) -> np.ndarray:
        n = self.robot.n
        cost = np.zeros((2, n))
        cost[0] = 1.0
        if posture is None:
            return cost
        if not isinstance(posture, Posture):
            raise InvalidInput(f"posture must be a Posture, got {posture!r}")
        w = np.broadcast_to(np.asarray(posture.weights, dtype=float), (n,))
        if not np.all(np.isfinite(w) & (w > 0)):
            raise InvalidInput(f"posture weights must be {n} positive numbers, got {posture.weights!r}")
        cost[0] = w
        if posture.configuration is not None:
            rest = np.asarray(posture.configuration, dtype=float).reshape(-1)
            if rest.shape != (n,) or not np.all(np.isfinite(rest)):
                raise InvalidInput(f"posture configuration must be {n} joint angles [rad], got {rest!r}")
            if not (_number(posture.gain) and np.isfinite(posture.gain) and posture.gain > 0):
                raise InvalidInput(f"posture gain must be a positive number [1/s], got {posture.gain!r}")
            cost[1] = rest
        return cost

    # -- one tick as a qpsolvers problem -------------------------------------------------
    def build(self, q: np.ndarray, t: float, control_dt: float = 0.0) -> TickQP:
        """QP (11) at configuration ``q`` and time ``t`` [s], as copies.

        Args:
            control_dt: The controller's period for the discrete-time cap of g (0: none).
        """
        key = float(control_dt)
        cache = self.__dict__.setdefault("_assemblies", {})
        asm = cache.get(key) or cache.setdefault(key, Assembly(self, key))
        return asm.tick_qp(q, float(t))
