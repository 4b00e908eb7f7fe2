"""Obstacle-avoidance methods of Table 1 (Xu, Zhou & Li 2019), each behind a Controller.

Every method runs in an :class:`~rnnctl.controller.Controller`: the same compiled
assembly (critical points, obstacle geometry, task rows (11b), box (11c)), the same final
clip into the box and "stop" fallback, the same simulator and metrics. Only the joint
velocity each tick differs:

========== ================================================================================
name       method (module)
========== ================================================================================
rnn        the paper's QP (11) solved by the default RNN (:mod:`rnnctl.solvers.rnn`)
rnn-paper  the paper's network (15) as written (explicit Euler, no leak)
daqp       QP (11) solved exactly (:mod:`rnnctl.methods.exact`)
zhang-wang escape-velocity rows k·D, no obstacle velocity (:mod:`rnnctl.methods.zhang_wang`)
apf        artificial potential field (:mod:`rnnctl.methods.potential_field`)
null-space null-space projection of the distance gradient (:mod:`rnnctl.methods.null_space`)
damper     velocity damper of NEO / mink in QP (11) (:mod:`rnnctl.methods.damper`)
neo        NEO in full: task slack (weight 1/e), manipulability, joint and obstacle dampers
           (:mod:`rnnctl.methods.neo`)
pink       pink's ``solve_ik`` with spherical barriers (:mod:`rnnctl.methods.pink_`; optional)
========== ================================================================================
"""

from __future__ import annotations

from collections.abc import Callable

from rnnctl.controller import Controller
from rnnctl.exceptions import RnnctlError
from rnnctl.methods.damper import VelocityDamper
from rnnctl.methods.exact import ExactQP
from rnnctl.methods.neo import NEO, NEOController, NEOParameters
from rnnctl.methods.null_space import NullSpace
from rnnctl.methods.pink_ import PinkController, PinkPeer, PinkUnsupported
from rnnctl.methods.potential_field import PotentialField
from rnnctl.methods.zhang_wang import ZhangWang
from rnnctl.qp.problem import ControlProblem
from rnnctl.solvers import SolverSpec


class UnknownMethod(RnnctlError):
    """A method name that is not one of :data:`METHODS`."""

    def __init__(self, name: str):
        self.name = name
        super().__init__(f"unknown method {name!r}; expected one of {', '.join(METHODS)}")


def _solver(factory, timed: bool = True) -> Callable[[ControlProblem, float], Controller]:
    """The builder of a method's controller; ``timed`` methods (QP solvers) get the period
    too, which sizes their per-tick budget."""
    if timed:
        return lambda problem, dt: Controller(problem, factory(control_dt=dt), dt)
    return lambda problem, dt: Controller(problem, factory(), dt)


#: Method name → builder of its controller, ``builder(problem, control_dt)``.
METHODS: dict[str, Callable[[ControlProblem, float], Controller]] = {
    "rnn": lambda problem, dt: Controller(problem, SolverSpec("rnn"), dt),
    "rnn-paper": lambda problem, dt: Controller(problem, SolverSpec("rnn-paper"), dt),
    "daqp": _solver(ExactQP),
    "zhang-wang": _solver(ZhangWang),
    "apf": _solver(PotentialField, timed=False),
    "null-space": _solver(NullSpace, timed=False),
    "damper": _solver(VelocityDamper),
    "neo": lambda problem, dt: NEOController(problem, NEO(), dt),
    "pink": lambda problem, dt: PinkController(problem, PinkPeer(), dt),
}


def make_controller(method: str, problem: ControlProblem, control_dt: float) -> Controller:
    """The controller of ``method`` on ``problem`` at period ``control_dt`` [s].

    Raises:
        UnknownMethod: ``method`` is not in :data:`METHODS`.
        PinkUnsupported: ``pink`` on a scene it cannot express, or pink not installed.
    """
    if method not in METHODS:
        raise UnknownMethod(method)
    return METHODS[method](problem, control_dt)


__all__ = [
    "METHODS",
    "ExactQP",
    "NEO",
    "NEOController",
    "NEOParameters",
    "NullSpace",
    "PinkController",
    "PinkPeer",
    "PinkUnsupported",
    "PotentialField",
    "UnknownMethod",
    "VelocityDamper",
    "ZhangWang",
    "make_controller",
]
