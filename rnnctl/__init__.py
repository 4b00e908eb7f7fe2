"""rnnctl: recurrent-neural-network QP control of redundant manipulators.

The controller of Xu, Zhou & Li (2019): robots and obstacles as critical points (§2.1),
the velocity-level QP (11) with class-K obstacle rows (8)–(9), solved every tick by the
recurrent neural network (15) — or by OSQP, ProxSuite and other QP solvers on the same
problem.
"""

from rnnctl.controller import Controller
from rnnctl.exceptions import (
    InvalidClassK,
    InvalidFrame,
    InvalidInput,
    RnnctlError,
    RobotModelError,
    ScenarioError,
    SolverError,
    UnknownScenario,
)
from rnnctl.obstacles.point_set import PointSet
from rnnctl.qp import Circle, ClassK, ControlParameters, ControlProblem, FixedPoint
from rnnctl.robot import CriticalPoint, Robot, load_robot
from rnnctl.scenario import Scenario, load_scenario
from rnnctl.sim import simulate
from rnnctl.solvers import RNN, RNNSettings, make_solver

__version__ = "0.1.0"

__all__ = [
    "Circle",
    "ClassK",
    "ControlParameters",
    "ControlProblem",
    "Controller",
    "CriticalPoint",
    "FixedPoint",
    "InvalidClassK",
    "InvalidFrame",
    "InvalidInput",
    "PointSet",
    "RNN",
    "RNNSettings",
    "RnnctlError",
    "Robot",
    "RobotModelError",
    "Scenario",
    "ScenarioError",
    "SolverError",
    "UnknownScenario",
    "load_robot",
    "load_scenario",
    "make_solver",
    "simulate",
]
