"""Solvers of QP (11): the RNN (15) and the QP-solver baselines, behind one interface."""

from __future__ import annotations

import qpsolvers

from rnnctl.exceptions import SolverError
from rnnctl.solvers.base import Solver
from rnnctl.solvers.osqp_ import OSQPSolver
from rnnctl.solvers.proxqp_ import ProxQPSolver
from rnnctl.solvers.qp_solver import SETTINGS_PRESETS, QPSolver
from rnnctl.solvers.qpsolvers_ import QpsolversBackend
from rnnctl.solvers.rnn import RNN, RNNSettings


def available_solvers() -> list[str]:
    """Names accepted by :func:`make_solver`: rnn, rnn-paper, osqp, proxqp and other qpsolvers backends."""
    others = [s for s in qpsolvers.available_solvers if s not in ("osqp", "proxqp")]
    return ["rnn", "rnn-paper", "osqp", "proxqp", *sorted(others)]


def make_solver(
    name: str, control_dt: float = 1e-3, rnn_settings: RNNSettings | None = None, settings: str = "high"
) -> Solver:
    """A solver by name.

    Args:
        name: ``rnn`` (default RNN), ``rnn-paper`` (the paper's (15)), ``osqp``, ``proxqp``,
            or any installed qpsolvers backend (``daqp``, ``quadprog``, ``clarabel``, …).
        control_dt: Control period in [s] (the RNN advances this much per tick).
        rnn_settings: Settings of the RNN (overrides the variant implied by the name).
        settings: Accuracy preset of QP solvers: ``default`` or ``high``.
    """
    if name == "rnn":
        return RNN(rnn_settings or RNNSettings(), control_dt)
    if name == "rnn-paper":
        return RNN(rnn_settings or RNNSettings.paper(), control_dt)
    if name == "osqp":
        return OSQPSolver(settings)
    if name == "proxqp":
        return ProxQPSolver(settings)
    if name in qpsolvers.available_solvers:
        return QpsolversBackend(name, settings)
    raise SolverError(f"unknown solver {name!r}; expected one of {', '.join(available_solvers())}")


__all__ = [
    "OSQPSolver",
    "ProxQPSolver",
    "QPSolver",
    "QpsolversBackend",
    "RNN",
    "RNNSettings",
    "SETTINGS_PRESETS",
    "Solver",
    "available_solvers",
    "make_solver",
]
