"""The scenario model: a closed-loop experiment, and the checks that it fits its robot.

A :class:`Scenario` is what a scenario file holds (:mod:`rnnctl.scenario.reader` reads it,
:mod:`rnnctl.scenario.writer` writes it) or what a program builds (the sweep's scenes).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from rnnctl import budget
from rnnctl.budget import DEFAULT_CONTROL_DT, check_control_dt
from rnnctl.exceptions import RnnctlError, ScenarioError
from rnnctl.obstacles.obstacle import Obstacle
from rnnctl.qp.bodies import SelfCollision
from rnnctl.qp.problem import ControlParameters, ControlProblem, Posture
from rnnctl.qp.targets import Target
from rnnctl.reach.spec import ReachSpec
from rnnctl.reader import is_finite
from rnnctl.robot.loading import load_robot
from rnnctl.robot.robot import Robot
from rnnctl.solvers.rnn import RNNSettings
from rnnctl.solvers.spec import SolverSpec


@dataclass(frozen=True, kw_only=True)
class Scenario:
    """A closed-loop experiment, as read from a scenario file (keywords only).

    The defaults here are the scenario file's: its reader takes them from these fields.

    Attributes:
        name: Scenario name.
        robot: Robot name or path of a robot specification.
        duration: Simulated time in [s].
        control_dt: Control period in [s].
        q0: Initial joint angles in [rad].
        parameters: QP (11) parameters.
        rnn: RNN settings.
        target: Desired path.
        obstacles: Obstacles.
        steady_after: Time after which tracking counts as steady, in [s].
        source: File the scenario came from.
        description: One line about the scenario.
        rnn_overrides: The ``[controller]`` RNN keys the file sets.
        task: ``"position"`` (the robot's task axes) or ``"pose"`` (6-D; the target has an
            orientation).
        posture: Optional posture objective (``[posture]``).
        self_collision: The self-collision rows (``[self_collision]``: ``enabled``,
            ``margin``).
        reach: Optional reach (``[reach]``: goal tolerances, time limit, guide; :mod:`rnnctl.reach`).
    """

    name: str
    robot: str = "planar4"
    duration: float = 20.0
    control_dt: float = DEFAULT_CONTROL_DT
    q0: np.ndarray
    parameters: ControlParameters = field(default_factory=ControlParameters)
    rnn: RNNSettings = field(default_factory=RNNSettings)
    target: Target
    obstacles: tuple[Obstacle, ...] = field(default_factory=tuple)
    steady_after: float = 10.0
    source: str = ""
    description: str = ""
    rnn_overrides: dict = field(default_factory=dict)
    task: str = "position"
    posture: Posture | None = None
    self_collision: SelfCollision = field(default_factory=SelfCollision)
    reach: ReachSpec | None = None

    def __post_init__(self) -> None:
        """Refuse a run shorter than one control period (it would be a single tick)."""
        if not self.duration >= self.control_dt:
            raise ScenarioError(
                self.source,
                f"duration {self.duration:g} s is shorter than control_dt {self.control_dt:g} s "
                "(the run would be a single tick)",
                "duration",
            )

    def ticks(self, control_dt: float | None = None) -> int:
        """Number of ticks of a run: duration / Δt + 1 (t = 0 … duration)."""
        return budget.tick_count(self.duration, control_dt or self.control_dt)

    def solver_spec(self, solver=None, settings: str = "high") -> SolverSpec:
        """The solver to run: ``solver`` (a name or a spec) with this scenario's RNN settings.

        With ``solver=None`` the scenario's own: ``rnn-paper`` if its ``[controller]``
        ``variant`` is ``paper``, else ``rnn``.
        """
        if isinstance(solver, SolverSpec):
            return solver
        default = "rnn-paper" if self.rnn.variant == "paper" else "rnn"
        return SolverSpec(solver or default, settings, dict(self.rnn_overrides))

    def with_overrides(
        self,
        duration: float | None = None,
        avoidance: bool | None = None,
        control_dt: float | None = None,
        self_collision: bool | None = None,
    ) -> Scenario:
        """A copy with a different duration, control period, and/or no obstacle rows or no
        self-collision rows."""
        s = self
        if duration is not None:
            if not (is_finite(duration) and duration > 0):
                raise ScenarioError(
                    self.source, f"duration must be a positive number [s], got {duration!r}", "duration"
                )
            s = replace(s, duration=float(duration))
        if control_dt is not None:
            try:
                s = replace(s, control_dt=check_control_dt(control_dt))
            except RnnctlError as exc:
                raise ScenarioError(self.source, str(exc), "control_dt") from exc
        if s.control_dt > s.duration:
            raise ScenarioError(
                self.source, f"control_dt {s.control_dt} s exceeds the duration {s.duration} s", "duration"
            )
        if avoidance is not None:
            s = replace(s, parameters=replace(s.parameters, avoidance=avoidance))
        if self_collision is not None:
            s = replace(s, self_collision=replace(s.self_collision, enabled=bool(self_collision)))
        return s

    def load_robot(self) -> Robot:
        """The scenario's robot, with q0, the target and the obstacles checked against it.

        Raises:
            ScenarioError: The robot cannot be loaded (key ``robot``), or q0, the target or
                an obstacle does not fit it (keys ``q0``, ``target``, ``obstacles[i]``).
        """
        base = Path(self.source).parent if self.source and Path(self.source).is_file() else None
        name = self.robot
        if base is not None and (base / name).is_file():
            name = str(base / name)
        try:
            robot = load_robot(name)
        except (RnnctlError, OSError, UnicodeDecodeError) as exc:
            raise ScenarioError(self.source, str(exc), "robot") from exc
        self._check_fits(robot)
        return robot

    def _check_fits(self, robot: Robot) -> None:
        if self.q0.shape not in ((robot.n,), (robot.nq,)):
            raise ScenarioError(
                self.source, f"expected {robot.n} joint angles for {robot.name}, got {self.q0.tolist()}", "q0"
            )
        if self.task == "pose" and robot.task_axes != (0, 1, 2):
            raise ScenarioError(
                self.source,
                f"a pose task needs a 3-D robot; {robot.name} has task axes {list(robot.task_axes)}",
                "task.kind",
            )
        if self.target.dim != robot.m:
            raise ScenarioError(
                self.source,
                f"the target has {self.target.dim} coordinates but {robot.name}'s task space has {robot.m}",
                "target",
            )
        for i, ob in enumerate(self.obstacles):
            if ob.dim != robot.m:
                raise ScenarioError(
                    self.source,
                    f"the obstacle has {ob.dim} coordinates but {robot.name}'s task space has {robot.m}",
                    f"obstacles[{i}]",
                )
        if self.posture is not None:
            for key in ("weights", "configuration"):
                value = getattr(self.posture, key)
                size = np.size(value) if value is not None else 0
                if size > 1 and size != robot.n:
                    raise ScenarioError(
                        self.source,
                        f"expected 1 or {robot.n} numbers for {robot.name} ({robot.n} joint velocities), "
                        f"got {np.asarray(value).tolist()}"
                        if key == "weights"
                        else f"expected {robot.n} joint angles for {robot.name}, "
                        f"got {np.asarray(value).tolist()}",
                        f"posture.{key}",
                    )

    def control_problem(self, robot: Robot | None = None) -> ControlProblem:
        """The QP (11) builder of this scenario.

        Raises:
            ScenarioError: As :meth:`load_robot`, or the QP cannot be built.
            RunTooLarge: The file raises ``substeps`` and ticks × substeps exceeds
                :data:`rnnctl.budget.MAX_RUN_SUBSTEPS` (with the default substeps, the
                simulator's trajectory-log budget is the tighter bound).
        """
        if robot is None:
            robot = self.load_robot()
        else:
            self._check_fits(robot)
        posture = self.posture
        if self.reach is not None:  # a guided reach steers the posture along its path
            posture = self.reach.posture(posture, robot.n, robot.joint_angles(robot.configuration(self.q0)))
        try:
            problem = ControlProblem(
                robot,
                self.obstacles,
                self.target,
                self.parameters,
                task=self.task,
                posture=posture,
                self_collision=self.self_collision,
            )
        except RnnctlError as exc:
            raise ScenarioError(self.source, str(exc)) from exc
        if "substeps" in self.rnn_overrides:
            budget.check_work(self.ticks(), self.rnn_overrides["substeps"], self.source)
        return problem
