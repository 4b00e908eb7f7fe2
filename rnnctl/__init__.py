"""rnnctl: recurrent-neural-network QP control of redundant manipulators.

The controller of Xu, Zhou & Li (2019): robots and obstacles as critical points (§2.1),
the velocity-level QP (11) with class-K obstacle rows (8)–(9), solved every tick by the
recurrent neural network (15) — or by OSQP, ProxSuite and other QP solvers on the same
problem.
"""

from rnnctl.batched import BatchedController
from rnnctl.controller import Controller, TickInfo
from rnnctl.exceptions import (
    EmptyPointCloud,
    InvalidClassK,
    InvalidFrame,
    InvalidInput,
    InvalidObstacle,
    NumericalError,
    ObstacleFileError,
    OutputError,
    PairsFileError,
    RnnctlError,
    RobotModelError,
    RunFolderError,
    RunTooLarge,
    ScenarioError,
    SolverError,
    StampError,
    ToolNotFound,
    UnknownLink,
    UnknownScenario,
)
from rnnctl.live import Clock, warm_up
from rnnctl.obstacles import (
    Box,
    Capsule,
    ConvexMesh,
    Cylinder,
    Plane,
    PointCloud,
    PointSet,
    Sphere,
    noise_margin,
)
from rnnctl.qp import (
    CallableTarget,
    Circle,
    ClassK,
    ControlParameters,
    ControlProblem,
    FixedPoint,
    Path,
    PoseTask,
    PositionTask,
    Posture,
    SelfCollision,
)
from rnnctl.robot import CollisionPairs, CriticalPoint, Robot, SelfClearance, default_pairs, load_robot
from rnnctl.scenario import Scenario, load_scenario
from rnnctl.sim import simulate
from rnnctl.solvers import RNN, RNNSettings, SolverSpec, make_solver

__version__ = "0.1.0"

__all__ = [
    "BatchedController",
    "Box",
    "CallableTarget",
    "Capsule",
    "Circle",
    "ClassK",
    "Clock",
    "CollisionPairs",
    "Controller",
    "ControlParameters",
    "ControlProblem",
    "ConvexMesh",
    "CriticalPoint",
    "Cylinder",
    "default_pairs",
    "EmptyPointCloud",
    "FixedPoint",
    "InvalidClassK",
    "InvalidFrame",
    "InvalidInput",
    "InvalidObstacle",
    "load_robot",
    "load_scenario",
    "make_solver",
    "noise_margin",
    "NumericalError",
    "ObstacleFileError",
    "OutputError",
    "PairsFileError",
    "Path",
    "PointCloud",
    "Plane",
    "PointSet",
    "PoseTask",
    "PositionTask",
    "Posture",
    "SelfCollision",
    "RNN",
    "RnnctlError",
    "RNNSettings",
    "Robot",
    "RobotModelError",
    "RunFolderError",
    "RunTooLarge",
    "Scenario",
    "ScenarioError",
    "SelfClearance",
    "simulate",
    "SolverError",
    "StampError",
    "SolverSpec",
    "Sphere",
    "TickInfo",
    "ToolNotFound",
    "UnknownLink",
    "UnknownScenario",
    "warm_up",
]
